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
	$(PY) -m pip install --quiet torch==2.13.0
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check forcelabel pipelines tests benchmarks

# The solver against MuJoCo simulations with known forces, under capture-like perturbations
# (one table of errors against the targets; exit 1 when one is missed). SCENARIOS empty: the
# default scenarios; PERTURB: comma-separated names or all; VALIDATE_OUT: keep the runs there.
validate: $(STAMP)
	$(PY) -m pipelines.validate $(SCENARIOS) --perturb $(PERTURB) --jobs $(JOBS) $(if $(VALIDATE_OUT),--out $(VALIDATE_OUT))

bench: $(STAMP)
	$(PY) benchmarks/run.py

OUT ?= out
SCENARIOS ?=
PERTURB ?= all
VALIDATE_OUT ?=

DATASET ?= sample
DATA_ROOT ?=
JOBS ?= 2

# Label a dataset into $(OUT)/$(DATASET) (dataset.h5, shards/, manifest.json; resumable: run
# it again to finish or update). DATASET: sample, omomo, trumans or module:function.
label: $(STAMP)
	$(VENV)/bin/forcelabel label --dataset $(DATASET) $(if $(DATA_ROOT),--data-root $(DATA_ROOT)) --out $(OUT)/$(DATASET) --jobs $(JOBS)

clean-venv:
	rm -rf $(VENV)
