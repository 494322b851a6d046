# Two commands do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml Makefile
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[test]'
	# MAVProxy without its GUI dependencies (opencv, vtk, wx: ~770 MB); headless use needs none of them
	$(PY) -m pip install --quiet --no-deps mavproxy==1.8.75
	touch $@

demo: $(STAMP)
	$(VENV)/bin/gcs run configs/scenarios/tether3.toml --out runs/demo --lockstep

test: $(STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	$(PY) -m benchmarks.bench

clean:
	rm -rf $(VENV) runs .pytest_cache .hypothesis
