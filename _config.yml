# Jupyter Book 1 configuration (Sphinx based; builds offline).
title: "hddlib: reproducing three HDD servo-control papers"
author: hddlib developers
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns:
  - .venv/*
  - _build/*
  - "**/.ipynb_checkpoints/*"
  - README.md
  - figures-out/*
  - benchmarks/*
  - tests/*

execute:
  # "off": the book renders the outputs committed in each notebook and never re-executes.
  # Why: the committed outputs are nbval's references. `make test` first re-executes every
  # notebook under strict nbval (every text output must match the committed one) and only then
  # builds the book, so a stale output fails the run before it can reach the rendered book; the
  # committed notebooks also carry the saved widget state the rendered page needs, which a
  # re-execution by the book build would not reproduce reliably. A change in hddlib that alters a
  # result therefore requires re-running `python tools/run_notebook.py` on the notebook.
  execute_notebooks: "off"

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist
    - substitution

bibtex_bibfiles:
  - book/references.bib

latex:
  latex_documents:
    targetname: hddlib-book.tex

html:
  use_issues_button: false
  use_repository_button: false
  home_page_in_navbar: true

sphinx:
  config:
    bibtex_reference_style: author_year
    bibtex_default_style: plain
    html_show_copyright: false
    numfig: true
    nb_merge_streams: true
