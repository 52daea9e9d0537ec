"""The package's layers (README, "Layout"): import-linter's contracts in pyproject.toml hold, and a
contract does fail on the kind of import it forbids."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

importlinter_cli = pytest.importorskip("importlinter.cli", reason="import-linter is a test dependency (.[test])")

ROOT = Path(__file__).resolve().parents[1]


def test_every_contract_of_the_package_is_kept(monkeypatch):
    monkeypatch.chdir(ROOT)
    assert importlinter_cli.lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True,
                                         no_logo=True) == 0


def test_a_contract_fails_on_an_import_that_points_up(tmp_path, monkeypatch):
    # the same contracts on a copy of the package in which the simulator imports the MPC
    src = tmp_path / "src"
    shutil.copytree(ROOT / "src" / "vexcite", src / "vexcite", ignore=shutil.ignore_patterns("__pycache__", "data"))
    sim = src / "vexcite" / "sim" / "checks.py"
    sim.write_text(sim.read_text() + "\nfrom vexcite.mpc import loop  # noqa: E402,F401 - pointing up\n")
    config = tmp_path / "pyproject.toml"
    config.write_text((ROOT / "pyproject.toml").read_text())
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(src))
    for name in [m for m in sys.modules if m == "vexcite" or m.startswith("vexcite.")]:
        monkeypatch.delitem(sys.modules, name)  # the copy is the package found now (restored afterwards)
    assert importlinter_cli.lint_imports(config_filename=str(config), no_cache=True, no_logo=True) == 1
