# Jupyter Book 1.x configuration. Build with `make book` (or `vexcite book --profile quick`):
# it executes the notebooks with papermill into _build/<profile>/src and renders that tree.
title: "vexcite: Very Exciting, rerun"
author: vexcite developers
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [".venv/*", "_build/*", "src/*", "tests/*", "data/*", "README.md", "benchmarks/*", "tools/*", "**.ipynb_checkpoints", "node_modules/*", "**/.*"]

execute:
  # notebooks are executed by papermill before the build (see src/vexcite/cli/runner.py)
  execute_notebooks: "off"

bibtex_bibfiles:
  - book/references.bib

html:
  use_repository_button: false
  use_issues_button: false
  home_page_in_navbar: true

sphinx:
  config:
    html_static_path: ["book/_static"]
    mathjax_path: "mathjax/tex-mml-chtml.js"
    html_show_copyright: false
    suppress_warnings: ["mystnb.unknown_mime_type"]
    nb_merge_streams: true
