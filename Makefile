# studykit — the two commands a fresh machine needs: `make demo` and `make test`.
# Both create .venv, install the pinned dependencies (constraints.txt) and the system
# libraries they need (apt-get as root, or stop with the exact command to run).

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
PYTEST_ARGS ?=

.PHONY: help venv sysdeps test test-all test-analysis-alone bench demo report clean-venv lock

help:
	@echo "make test      install into .venv and run the fast test suite"
	@echo "make demo      run the example study end to end (notebooks -> reports/index.html)"
	@echo "make bench     run the benchmarks, writing reports/bench/*.csv"
	@echo "make test-all  also run the tests marked slow"
	@echo "make test-analysis-alone  install studykit[analysis] alone into a fresh venv and run its tests"

sysdeps:
	@bash .ci/sysdeps.sh

$(STAMP): pyproject.toml constraints.txt .ci/sysdeps.sh
	@bash .ci/sysdeps.sh
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip setuptools wheel
	# torch first and exactly: a CPU build of 2.13.0 lies on this machine's disk, while an
	# open range would fetch a multi-GB CUDA build.
	$(PY) -m pip install -q -c constraints.txt "torch==2.13.0"
	$(PY) -m pip install -q -c constraints.txt -e ".[all,test]"
	@touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -m "not slow" -q $(PYTEST_ARGS)

test-all: $(STAMP)
	$(PY) -m pytest -q $(PYTEST_ARGS)

# The analysis promises to work with pandas, SciPy and matplotlib alone: install only that
# extra (plus the test tools) into a throw-away venv and run its tests there.
ANALYSIS_VENV := .venv-analysis
test-analysis-alone:
	rm -rf $(ANALYSIS_VENV)
	$(PYTHON) -m venv $(ANALYSIS_VENV)
	$(ANALYSIS_VENV)/bin/python -m pip install -q --upgrade pip
	$(ANALYSIS_VENV)/bin/python -m pip install -q -c constraints.txt ".[analysis]" pytest hypothesis pingouin statsmodels
	$(ANALYSIS_VENV)/bin/python -c "import importlib.util as u, sys; bad = [m for m in ('casadi', 'open3d', 'torch', 'cv2', 'fastapi', 'pymavlink', 'dask') if u.find_spec(m)]; sys.exit(f'analysis-only venv has {bad}' if bad else 0)"
	rm -rf build
	cd tests && ../$(ANALYSIS_VENV)/bin/python -m pytest -q -p no:cacheprovider --rootdir=. -c /dev/null analysis

bench: $(STAMP)
	$(PY) -m benchmarks

demo: $(STAMP)
	$(PY) -m studykit.pipeline.demo

# Regenerate the pins from the current venv (run after changing dependencies).
lock: $(STAMP)
	$(PY) -m pip freeze --exclude-editable | grep -v '^studykit' > constraints.txt

clean-venv:
	rm -rf $(VENV)
