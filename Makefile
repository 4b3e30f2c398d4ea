# hddlib: `make book` builds the rendered book, `make test` runs every check.
# Both create .venv and install requirements.txt on a fresh clone; nothing needs installing by hand.
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
TIMED  := $(BIN)/python tools/timed.py
# MPLBACKEND changes figure outputs and breaks nbval's references (facts.md): never pass it on.
# One BLAS thread in the tests and notebook kernels: a multi-threaded BLAS sums in an order that depends
# on the thread count, and the iterative designs carry that rounding to printed digits (nbval's references
# are made the same way, by tools/run_notebook.py).
CLEAN_ENV := env -u MPLBACKEND OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
# Two pytest-xdist workers (the machine has 2 cores); --dist loadfile keeps each notebook's cells, and each
# test file's fixtures, on one worker (one kernel per notebook, in order).
PAR    := -n 2 --dist loadfile
NBVAL  := $(BIN)/pytest --nbval --nbval-current-env --nbval-sanitize-with book/sanitize.cfg -p no:cacheprovider -q $(PAR)
NOTEBOOKS = $(shell git ls-files 'book/*.ipynb' 2>/dev/null || find book -name '*.ipynb' -not -path '*/.ipynb_checkpoints/*')

.PHONY: help setup assets book test test-fast coverage notebooks lint unit doctest nbval book-strict browser lab \
        reproduce bench clean portability

help:
	@echo "make book       build the HTML book into _build/html (sets up .venv first)"
	@echo "make test       ruff, pytest tests/, doctests, strict nbval over book/, -W book build, browser check"
	@echo "make test-fast  ruff and the unit tests not marked slow (under 2 minutes)"
	@echo "make coverage   the unit tests with line coverage of hddlib outside figures/ (HTML in _build/coverage)"
	@echo "make notebooks  re-execute every notebook in place, two at a time (NB=\"book/x/y.ipynb ...\" for some)"
	@echo "make lab        JupyterLab on the book's notebooks"
	@echo "make reproduce  regenerate every figure and metrics.json into figures-out/"
	@echo "make bench      the benchmark scripts (speed budgets of the issues)"
	@echo "make portability KERNEL=Sandybridge   unit tests + strict nbval on another OpenBLAS kernel (by hand)"

# The set-up says what it does: one line per stage with its time, and pip's own lines for what it
# collects, downloads and installs (not its "Requirement already satisfied" for what is there, nor
# its notice that a machine-wide extra index folder is missing: neither is about this project).
PIP := bash -o pipefail -c '"$$0" -m pip install --disable-pip-version-check --progress-bar off "$$@" 2>&1 | sed -u \
	  -e "/^Requirement already satisfied/d" -e "/^WARNING: Location .* is ignored: it is neither a file nor a dir/d"' \
	  $(BIN)/python
$(STAMP): requirements.txt pyproject.toml
	@test -x $(BIN)/python || { echo "==> creating $(VENV) with $$($(PYTHON) --version)"; $(PYTHON) -m venv $(VENV); }
	@$(TIMED) "pip: upgrade pip" $(PIP) -q --upgrade pip
	@$(TIMED) "pip: requirements.txt" $(PIP) -r requirements.txt
	@touch $(STAMP)

setup: $(STAMP)

# The pages load MathJax 3, require.js and the widget manager from the build (issue 12): npm ci from
# the committed package-lock.json, then a copy into book_assets/ (html_static_path in _config.yml).
assets: $(STAMP)
	@$(TIMED) "book assets (npm)" $(BIN)/python tools/book_assets.py

book: $(STAMP) assets
	@$(TIMED) "jupyter-book build" $(CLEAN_ENV) $(BIN)/jupyter-book build . --all -W -n --keep-going
	@echo ""
	@echo "Book built: open _build/html/index.html"

lint: $(STAMP)
	@$(TIMED) "ruff check" $(BIN)/ruff check .

unit: $(STAMP)
	@$(TIMED) "pytest tests/" $(CLEAN_ENV) $(BIN)/pytest tests -q $(PAR)

# The quick tier: lint and the unit tests without those marked @pytest.mark.slow (each over ~10 s).
test-fast: $(STAMP)
	@$(TIMED) "ruff check" $(BIN)/ruff check .
	@$(TIMED) "pytest tests/ -m 'not slow'" $(CLEAN_ENV) $(BIN)/pytest tests -q $(PAR) -m "not slow"

# Line coverage of hddlib outside hddlib/figures/ ([tool.coverage] in pyproject.toml): the chapter
# figures are exercised by the notebooks, and numba's compiled cone kernels count as missed lines.
coverage: $(STAMP)
	@mkdir -p _build
	@$(TIMED) "pytest tests/ (coverage)" $(CLEAN_ENV) COVERAGE_FILE=_build/.coverage $(BIN)/pytest tests -q $(PAR) \
	   --cov --cov-report=term:skip-covered --cov-report=html:_build/coverage

# Re-execute notebooks in place (outputs, widget state and nbval's references) with
# tools/run_notebook.py, two at a time; review the diff before committing it.
NB ?= $(NOTEBOOKS)
notebooks: $(STAMP)
	@printf '%s\n' $(NB) | xargs -P 2 -I{} env -u MPLBACKEND $(BIN)/python tools/timed.py "run {}" \
	   $(BIN)/python tools/run_notebook.py {}

# The Examples sections of the library's docstrings, run as doctests.
doctest: $(STAMP)
	@$(TIMED) "doctest hddlib" $(CLEAN_ENV) $(BIN)/pytest --doctest-modules hddlib -q -p no:cacheprovider

nbval: $(STAMP)
	@if [ -n "$(strip $(NOTEBOOKS))" ]; then $(TIMED) "nbval (strict) book/" $(CLEAN_ENV) $(NBVAL) $(NOTEBOOKS); \
	 else echo "[stage] nbval: no notebooks under book/ yet"; fi

book-strict: $(STAMP) assets
	@$(TIMED) "jupyter-book build -W" $(CLEAN_ENV) $(BIN)/jupyter-book build . --all -W -n --keep-going -q

# Every page of the built book in headless Chromium, offline (tools/browser_check.py): math typeset,
# sliders move the precomputed frames, no external request, no overflow; screenshots in
# _build/screenshots/. Without a browser: a failure under CI=true, otherwise install instructions.
browser: $(STAMP)
	@$(TIMED) "browser check" $(CLEAN_ENV) $(BIN)/python tools/browser_check.py

test: $(STAMP)
	@$(TIMED) "ruff check" $(BIN)/ruff check .
	@$(TIMED) "pytest tests/" $(CLEAN_ENV) $(BIN)/pytest tests -q $(PAR)
	@$(TIMED) "doctest hddlib" $(CLEAN_ENV) $(BIN)/pytest --doctest-modules hddlib -q -p no:cacheprovider
	@if [ -n "$(strip $(NOTEBOOKS))" ]; then $(TIMED) "nbval (strict) book/" $(CLEAN_ENV) $(NBVAL) $(NOTEBOOKS); \
	 else echo "[stage] nbval: no notebooks under book/ yet"; fi
	@$(TIMED) "book assets (npm)" $(BIN)/python tools/book_assets.py
	@$(TIMED) "jupyter-book build -W" $(CLEAN_ENV) $(BIN)/jupyter-book build . --all -W -n --keep-going -q
	@$(TIMED) "browser check" $(CLEAN_ENV) $(BIN)/python tools/browser_check.py
	@$(TIMED) "JupyterLab check" $(CLEAN_ENV) $(BIN)/python tools/lab_check.py
	@echo "make test: all stages passed"

# JupyterLab refuses to start as root without --allow-root (containers and CI machines run as root).
# Kernels over CurveZMQ-encrypted TCP, as in tools/kernels.py (no plain-TCP warning at each start).
lab: $(STAMP)
	@$(CLEAN_ENV) $(BIN)/jupyter lab book --KernelManager.transport_encryption=auto \
	  $(if $(filter 0,$(shell id -u)),--allow-root)

# Every notebook in JupyterLab in headless Chromium, offline (tools/lab_check.py): no raw MyST in the
# rendered markdown, and one chapter's cells run with a live slider computing a value between frames.
lab-check: $(STAMP)
	@$(TIMED) "JupyterLab check" $(CLEAN_ENV) $(BIN)/python tools/lab_check.py

reproduce: $(STAMP)
	@$(BIN)/python -m hddlib reproduce all --out figures-out

bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b; done

# By hand only (never called by `make test` or .ci/run, which keep the machine's own settings): the unit
# tests and the strict notebook comparison with OpenBLAS forced onto another kernel family, and numba
# compiled for a baseline CPU, to check that every printed digit is the same on other machines.
# KERNEL: an OpenBLAS family this CPU can run (Sandybridge, Haswell, Nehalem, Prescott; SkylakeX needs
# AVX-512; OPENBLAS_VERBOSE=2 prints the one in use). About 8 minutes on 2 cores.
KERNEL ?= Sandybridge
PORT_ENV := $(CLEAN_ENV) OPENBLAS_CORETYPE=$(KERNEL) NUMBA_CPU_NAME=generic
portability: $(STAMP)
	@OPENBLAS_CORETYPE=$(KERNEL) OPENBLAS_VERBOSE=2 $(BIN)/python -c "import numpy" 2>&1 | grep -i core || true
	@$(TIMED) "pytest tests/ ($(KERNEL))" $(PORT_ENV) $(BIN)/pytest tests -q $(PAR) --deselect tests/test_browser_check.py
	@$(TIMED) "nbval (strict, $(KERNEL))" $(PORT_ENV) $(NBVAL) $(NOTEBOOKS)

clean:
	rm -rf _build figures-out book_assets
