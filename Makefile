# forcelabel: set-up, tests, benchmarks. Every target creates .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: test bench lint label clean-venv

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check forcelabel pipelines tests benchmarks

bench: $(STAMP)
	$(PY) benchmarks/run.py

label: $(STAMP)
	@echo "make label: dataset labelling arrives with the pipeline issue (#5); today see README 'What works today'."
	@exit 2

clean-venv:
	rm -rf $(VENV)
