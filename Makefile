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

OUT ?= out

# Until the solver (#4) and the dataset pipeline (#5) land, `make label` runs what exists on a
# synthetic sample: validation, body, kinematics and inverse dynamics, and the MJCF export.
label: $(STAMP)
	$(PY) -m pipelines.synthetic $(OUT)/sample/synthetic_seq.npz --frames 300
	$(VENV)/bin/forcelabel check $(OUT)/sample/synthetic_seq.npz
	$(VENV)/bin/forcelabel mjcf $(OUT)/sample/synthetic_seq.npz -o $(OUT)/sample/synthetic_body.xml
	@echo "output: $(OUT)/sample/  (force labels themselves arrive with the solver, issue #4)"

clean-venv:
	rm -rf $(VENV)
