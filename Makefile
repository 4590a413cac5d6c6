# Two entry points (see README): `make demo` and `make test`. Both create .venv and install on first use.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python

.PHONY: install demo test bench clean

# MAVProxy (interop tests) without its declared map/3D dependencies (vtk, opencv: about 1 GB), which its
# console and forwarding never import; what they do import is in the test extra of pyproject.toml.
MAVPROXY := mavproxy==1.8.75

$(VENV)/.installed: pyproject.toml Makefile
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	$(PY) -m pip install -q --no-deps '$(MAVPROXY)'
	$(PY) -m sweeplab.warm_jit    # compile the numba kernels once (sweeplab/warm_jit.py)
	touch $@

install: $(VENV)/.installed

demo: install
	$(VENV)/bin/gcs-estimator experiment paper --out results/demo

# The suite on two xdist workers, then the few wall-clock-timing tests alone (tests/conftest.py SERIAL); both
# phases always run, and make fails if either did.
test: install
	rc=0; $(PY) -m pytest -q -n 2 --dist worksteal -m "not serial" || rc=$$?; \
	$(PY) -m pytest -q -m serial || rc=$$?; exit $$rc

bench: install
	for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) results .pytest_cache
