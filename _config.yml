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
  - node_modules/*
  - book_assets/*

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
  # Merge `config:` into Jupyter Book's own Sphinx settings instead of replacing whole entries, so
  # the `html:` options above survive `html_theme_options` below.
  recursive_update: true
  # Exercises with hidden solutions and numbered theorems (issue 13). Jupyter Book 1 already loads
  # sphinx_togglebutton (the dropdowns); listing it again would include its script twice.
  extra_extensions:
    - sphinx_exercise
    - sphinx_proof
    - sphinx.ext.autodoc
    - sphinx.ext.napoleon
  local_extensions:
    book_html: book/_ext
    # {eval} with the results stored by tools/run_notebook.py (JupyterLab renders the same)
    myst_lab: tools
    # numpydoc sections that render: a warning (an error under -W) for a malformed section of a
    # docstring, or markup printed raw on an API page (tools/docstring_check.py)
    docstring_check: tools
    # theorems numbered as the papers number them, exercises and definitions within their chapter,
    # solution titles that open the solution (tools/book_numbering.py)
    book_numbering: tools
  config:
    # Offline pages (issue 12): every script comes from the build. `make book` installs MathJax 3,
    # require.js and the ipywidgets 8 HTML manager from the npm registry (package-lock.json) and
    # copies them into book_assets/, whose content Sphinx copies into _build/html/_static/. The
    # folder is not named `_static`: Jupyter Book 1 would inject each of its scripts into every page.
    html_static_path:
      - book_assets
    mathjax_path: mathjax/tex-mml-chtml.js
    nb_ipywidgets_js:
      requirejs/require.js: {}
      hdd-widgets-offline.js: {}   # book/_ext/static: module path + MathJax 3 bridge
      html-manager/embed-amd.js: {}
    html_theme_options:
      # No second search bar across the top of every page (pydata-sphinx-theme default).
      navbar_persistent: []
    bibtex_reference_style: author_year
    # API reference (book/api/): numpy-style docstrings through napoleon. Parameter and return
    # types are shown as text (napoleon_use_param/rtype false), not as cross-references, because
    # they are prose ("ndarray, shape (n_freq,)", "float, optional") rather than class names.
    autodoc_member_order: bysource
    autodoc_typehints: none
    napoleon_numpy_docstring: true
    napoleon_google_docstring: false
    napoleon_use_param: false
    napoleon_use_rtype: false
    nitpick_ignore_regex:
      # third-party types named in docstrings (no intersphinx: the build is offline)
      - [py:class, "(numpy|np|scipy|control|ct|cvxpy|cp|matplotlib|mpl|clarabel|ipywidgets|PIL|collections)(\\..*)?"]
      - [py:class, "(ndarray|array_like|LTI|StateSpace|TransferFunction|FrequencyResponseData|Figure|Axes|Generator)"]
      - [py:(exc|class), "(pyo3_runtime|cvxpy)\\..*"]
      # prose that napoleon reads as a type ("float, shape (n,)", "nm 1σ", "0 = rigid body"):
      # not a name at all (spaces or symbols), a lowercase word, or a private name
      - [py:class, ".*[^\\w.].*"]
      - [py:class, "[a-z][a-z0-9_]*\\.?|\\.+|_\\w+|(dB|Hz|kHz|nm|V)\\.?"]
      # module constants without a doc comment (autodoc documents none of them)
      - [py:data, "(hddlib\\.[\\w.]+\\.)?[A-Z][A-Z0-9_]*"]
      # a Raises entry whose first line is prose, not an exception name
      - [py:exc, "(?!.*(Error|Exception|Warning)$).*"]
    # the list labelled like the text cites (book/_ext/book_html.py)
    bibtex_default_style: authoryear
    html_show_copyright: false
    numfig: true
    nb_merge_streams: true
