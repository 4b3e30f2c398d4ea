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
CLEAN_ENV := env -u MPLBACKEND
NBVAL  := $(BIN)/pytest --nbval --nbval-current-env --nbval-sanitize-with book/sanitize.cfg -p no:cacheprovider -q
NOTEBOOKS = $(shell git ls-files 'book/*.ipynb' 2>/dev/null || find book -name '*.ipynb' -not -path '*/.ipynb_checkpoints/*')

.PHONY: help setup book test lint unit nbval book-strict lab reproduce bench clean

help:
	@echo "make book       build the HTML book into _build/html (sets up .venv first)"
	@echo "make test       ruff, pytest tests/, strict nbval over book/, -W book build"
	@echo "make lab        JupyterLab on the book's notebooks"
	@echo "make reproduce  regenerate every figure and metrics.json into figures-out/"
	@echo "make bench      the benchmark scripts (speed budgets of the issues)"

$(STAMP): requirements.txt pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	@echo "installing requirements into $(VENV) ..."
	@$(BIN)/python -m pip install -q --disable-pip-version-check --upgrade pip
	@$(BIN)/python -m pip install -q --disable-pip-version-check -r requirements.txt
	@touch $(STAMP)

setup: $(STAMP)

book: $(STAMP)
	@$(CLEAN_ENV) $(BIN)/jupyter-book build . --all -W -n --keep-going
	@echo ""
	@echo "Book built: open _build/html/index.html"

lint: $(STAMP)
	@$(TIMED) "ruff check" $(BIN)/ruff check .

unit: $(STAMP)
	@$(TIMED) "pytest tests/" $(CLEAN_ENV) $(BIN)/pytest tests -q

nbval: $(STAMP)
	@if [ -n "$(strip $(NOTEBOOKS))" ]; then $(TIMED) "nbval (strict) book/" $(CLEAN_ENV) $(NBVAL) $(NOTEBOOKS); \
	 else echo "[stage] nbval: no notebooks under book/ yet"; fi

book-strict: $(STAMP)
	@$(TIMED) "jupyter-book build -W" $(CLEAN_ENV) $(BIN)/jupyter-book build . --all -W -n --keep-going -q

test: $(STAMP)
	@$(TIMED) "ruff check" $(BIN)/ruff check .
	@$(TIMED) "pytest tests/" $(CLEAN_ENV) $(BIN)/pytest tests -q
	@if [ -n "$(strip $(NOTEBOOKS))" ]; then $(TIMED) "nbval (strict) book/" $(CLEAN_ENV) $(NBVAL) $(NOTEBOOKS); \
	 else echo "[stage] nbval: no notebooks under book/ yet"; fi
	@$(TIMED) "jupyter-book build -W" $(CLEAN_ENV) $(BIN)/jupyter-book build . --all -W -n --keep-going -q
	@echo "make test: all stages passed"

lab: $(STAMP)
	@$(CLEAN_ENV) $(BIN)/jupyter lab book

reproduce: $(STAMP)
	@$(BIN)/python -m hddlib reproduce all --out figures-out

bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b; done

clean:
	rm -rf _build figures-out
