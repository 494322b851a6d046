# Two commands do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
KERNELS := $(VENV)/.kernels

.PHONY: demo test bench schema clean

$(STAMP): pyproject.toml Makefile
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[test]'
	# MAVProxy without its GUI dependencies (opencv, vtk, wx: ~770 MB); headless use needs none of them
	$(PY) -m pip install --quiet --no-deps mavproxy==1.8.75
	touch $@

# The SITL's physics kernels compiled into numba's cache ahead of the first run (~50 s on 2
# cores; again after a change to them), and the companion's estimator kernels built ahead of
# time into one extension module (~10 s; a flight then imports no numba). A run whose cache is
# cold compiles its kernels at its start instead, and says so. `sitl compile` itself finds
# which kernels a changed source reaches (a change no kernel reaches: ~2 s).
$(KERNELS): $(STAMP) $(wildcard sitl/*.py sitl/*/*.py) $(wildcard flightstack/estimation/eskf_*.py)
	$(PY) -m sitl compile
	$(PY) -m flightstack compile
	touch $@

# The project's own modules byte-compiled (a no-op when up to date): every flight starts four
# or five Python processes, and where PYTHONDONTWRITEBYTECODE is set (as on the machines this
# project is developed on) each would compile every module it imports again (~0.05 s a process)
BYTECODE := $(PY) -m compileall -q sitl flightstack gcs benchmarks

demo: $(KERNELS)
	$(BYTECODE)
	$(VENV)/bin/gcs run configs/scenarios/tether3.toml --out runs/demo --lockstep

# The architecture contracts (pyproject.toml, [tool.importlinter]), then the suite; tests that
# share one flight are in one xdist_group, so that it is flown once. Three workers on two cores:
# one of them runs the real-PX4 group (tests/conformance), which mostly waits on real-time
# flights (9 min against 12.9 with two workers, measured on this 2-core machine).
test: $(KERNELS)
	$(BYTECODE)
	$(VENV)/bin/lint-imports
	$(PY) -m pytest -n 3 --dist loadgroup --durations=40

bench: $(KERNELS)
	$(BYTECODE)
	$(PY) -m benchmarks.bench

# The configuration schemas each process publishes, and the reference generated from them
# (tests/unit/test_config_schema.py fails when they are stale).
schema: $(STAMP)
	$(VENV)/bin/sitl schema > configs/schema/sitl.schema.json
	$(VENV)/bin/flightstack schema > configs/schema/flightstack.schema.json
	$(VENV)/bin/gcs config-docs --out docs/configuration.md

clean:
	rm -rf $(VENV) runs .pytest_cache .hypothesis
