# Set-up, build and test from a fresh clone with only Python 3.11 and make present.
# Inside an active virtual environment that environment is used; otherwise a local .venv.

SYSTEM_PYTHON ?= $(shell command -v python3.11 || command -v python3)
ifdef VIRTUAL_ENV
PY := $(VIRTUAL_ENV)/bin/python
else
PY := .venv/bin/python
endif
STAMP := $(dir $(PY)).railcosim-installed

.PHONY: setup fmus test demo bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(SYSTEM_PYTHON) -m venv .venv
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $@

# The native FMUs' C is regenerated from the Python libraries first (a no-op on a clean tree: the
# generated files are committed, and tests/native_c fails when they are stale).
fmus: setup
	$(PY) -m cosim.build --dest fmus
	$(PY) -m fmus.c.codegen
	$(PY) -m cosim.build --flavour native --dest fmus/native

# One BLAS thread in every process of the session, from its start (tests/conftest.py says why).
# TEST_WORKERS pytest-xdist processes (0: in this process alone), each test file on one of them
# (--dist loadfile: a file's module fixtures, the demo's study among them, computed once), the
# longest files first (tests/conftest.py; --no-loadscope-reorder keeps that order). The wall
# time is printed last; pytest's own exit status is make's (5, no test ran, fails).
# The own_process phase collects only the test files that mark a test own_process (collecting
# every file to run three tests was 2.5 s of its 11); with PYTEST_ARGS, what they select.
TEST_WORKERS ?= 2
PYTEST_ARGS ?=
OWN_PROCESS_FILES = $(if $(PYTEST_ARGS),,$(shell grep -rl --include='test_*.py' 'mark\.own_process' tests))
test: fmus
	@start=$$(date +%s); \
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(PY) -m pytest -q -m own_process $(OWN_PROCESS_FILES) $(PYTEST_ARGS); \
	own=$$?; \
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(PY) -m pytest -q -m "not own_process" \
	    $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder) $(PYTEST_ARGS); \
	status=$$?; [ $$status -ne 0 ] || status=$$own; echo "make test: $$(( $$(date +%s) - start )) s wall time, pytest exit status $$status"; \
	exit $$status

# The study (docs/report.md): per vehicle (paper, high_speed) the design rule's gains; the bounded
# input and the German spectrum through the FMUs, passive, real actuator (10 kN, 10 Hz) and ideal,
# each figure with its half-step error estimate; the actuator bandwidth study and the verdict
# over 8 seeds and 4 speeds, in parallel, through the same FMUs. Its wall and CPU time: README.
demo: fmus
	$(PY) -m cosim compare --out report

bench: fmus
	$(PY) -m cosim.bench
	$(PY) -m cosim.bench --studies

# FMI cross-check files (fmi-cross-check repository layout) for the three FMUs.
crosscheck: fmus
	$(PY) -m fmus.crosscheck --dest fmus/crosscheck

clean:
	rm -rf build fmus/*.fmu fmus/*.ssp fmus/native/*.fmu fmus/native/fmi3/*.fmu fmus/native/*.ssp report
