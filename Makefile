# The README's two commands: `make demo` and `make test`. Each bootstraps .venv.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast lint bench clean lcmtypes

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/cdpr-drake demo --out results/demo

test: lint
	$(PY) -m pytest -q -n 2 --dist loadfile

# The quick part for a maintainer: no test marked slow, subprocess, browser or notebook (pyproject.toml).
test-fast: lint
	$(PY) -m pytest -q -n 2 --dist loadfile -m "not (slow or subprocess or browser or notebook)"

lint: $(STAMP)
	$(VENV)/bin/ruff check cdpr_drake tests benchmarks
	$(VENV)/bin/ruff format --check cdpr_drake tests benchmarks
	$(VENV)/bin/mypy

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(PY) $$f || exit 1; done

# The LCM message types (cdpr_drake/lcmtypes/*.lcm) to Python; the generated files are checked in.
lcmtypes: $(STAMP)
	cd cdpr_drake && ../$(VENV)/bin/lcm-gen --python --ppath . lcmtypes/*.lcm

clean:
	rm -rf $(VENV) results
