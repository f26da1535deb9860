# Two commands do all the set-up: `make demo` and `make test`.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test lint bench clean notebooks docs lab figures

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) on PATH (or make PYTHON=...)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/insthermal demo

lint: $(STAMP)
	$(BIN)/ruff check insthermal sim tests benchmarks tools

# the tests (one line per file, with its progress), in the notebooks' fast mode (INSTHERMAL_FAST=1): about 8 min
# on 2 cores; the 15 slowest are listed at the end (the suite is kept well under 10 min: that list says where the
# time goes). The notebooks run top to bottom once, in tests/test_docs.py's build of the site (myst-nb executes
# them and fails the build on any error: nb_execution_raise_on_error); they ran a second time under nbmake until
# that cost 35 s of CI's budget for nothing more
test: $(STAMP) lint
	INSTHERMAL_FAST=1 $(BIN)/python -m pytest tests --durations=15

notebooks: $(STAMP)
	$(BIN)/python tools/make_notebooks.py

# the documentation site into docs/_build/html, warnings as errors, the notebooks executed (full length)
docs: $(STAMP)
	$(BIN)/sphinx-build -W --keep-going -b html docs docs/_build/html

# JupyterLab on the notebooks (installs the 'notebooks' extra first)
lab: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[notebooks]'
	$(BIN)/jupyter lab notebooks

# the README's figures (docs/img/*.png), regenerated from seeded runs
figures: $(STAMP)
	$(BIN)/python tools/make_readme_figures.py

# the benchmarks (pyins, the same-run baseline of bench_vs_pyins.py, from the 'bench' extra)
bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[bench]'
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) insthermal-out .pytest_cache docs/_build
