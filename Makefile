# forcelabel: set-up, tests, benchmarks. Every target creates .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: test bench lint label validate clean-venv

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check forcelabel pipelines tests benchmarks

# The solver against MuJoCo simulations with known forces (prints errors against the targets).
validate: $(STAMP)
	$(PY) -m pipelines.validate $(SCENARIOS)

bench: $(STAMP)
	$(PY) benchmarks/run.py

OUT ?= out
SCENARIOS ?= abcd

# Until the dataset pipeline (#5) lands, `make label` labels one synthetic sample sequence
# (standing, arms swinging) with `forcelabel solve` and exports its body to MuJoCo.
label: $(STAMP)
	$(PY) -m pipelines.synthetic $(OUT)/sample/standing_seq.npz --frames 150 --standing
	$(VENV)/bin/forcelabel solve $(OUT)/sample/standing_seq.npz -o $(OUT)/sample/standing_labels.npz
	$(VENV)/bin/forcelabel mjcf $(OUT)/sample/standing_seq.npz -o $(OUT)/sample/standing_body.xml
	@echo "output: $(OUT)/sample/ (labels: standing_labels.npz; datasets arrive with issue #5)"

clean-venv:
	rm -rf $(VENV)
