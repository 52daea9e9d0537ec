# vexcite: two commands do all set-up themselves on a fresh machine (Python 3.11, pip, node/npm).
#   make book   - build the book on the default profile (quick): _build/quick/html/index.html
#   make test   - run the whole test suite (smoke notebooks, book build, headless Chromium checks)
PY      ?= python3.11
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
PROFILE ?= quick

.PHONY: book test venv mathjax chromium bench clean

$(STAMP): pyproject.toml
	@command -v $(PY) >/dev/null 2>&1 || { echo "need $(PY) on PATH"; exit 1; }
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[book,test]'
	touch $(STAMP)

venv: $(STAMP)

mathjax: $(STAMP)
	$(BIN)/python -c "from vexcite.cli import ensure_mathjax; ensure_mathjax()"

# headless Chromium for the book tests (Debian package; needs root)
chromium:
	@command -v chromium >/dev/null 2>&1 || { \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	  || { echo "could not install chromium (apt-get, as root)"; exit 1; }; }

book: $(STAMP) mathjax
	$(BIN)/vexcite book --profile $(PROFILE)

test: $(STAMP) mathjax chromium
	$(BIN)/python -m pytest

bench: $(STAMP)
	for b in benchmarks/*.py; do echo "== $$b"; $(BIN)/python $$b; done

clean:
	rm -rf _build
