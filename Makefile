# Quick start: `make run` (reproduce the paper into out/paper) and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: run test test-boundscheck lint bench mutation mutation-compiled clean clean-cache

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev,campaign,logs,gym]"
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/quadftc paper --out out/paper

test: $(STAMP)
	$(BIN)/python -m pytest -q

# The compiled core has no bounds checks; this runs the tests with them on
# (separate cache), so an out-of-range write fails a test instead of the heap.
test-boundscheck: $(STAMP)
	NUMBA_BOUNDSCHECK=1 NUMBA_CACHE_DIR=$(CURDIR)/build/numba-boundscheck $(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples tools
	$(BIN)/mypy

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_core.py

# Mutation testing (not in CI; minutes on two cores): mutmut 3 over the plain-Python modules
# of [tool.mutmut] in pyproject.toml; numba modules cannot take its trampolines.
mutation: $(STAMP)
	$(BIN)/python -m pip install --quiet "mutmut>=3.3"
	rm -rf mutants
	# workqueue: GNU OpenMP (the default layer here) kills a forked child, and mutmut forks
	NUMBA_THREADING_LAYER=workqueue $(BIN)/mutmut run --max-children 2
	$(BIN)/mutmut results

# A random sample of one-token mutations in the jitted functions, each against the core's
# tests with a fresh numba cache (minutes per mutant on two cores; SAMPLE=N, SEED=S).
SAMPLE ?= 40
SEED ?= 1
mutation-compiled: $(STAMP)
	$(BIN)/python tools/mutate_compiled.py --sample $(SAMPLE) --seed $(SEED)

# numba caches compiled functions next to the sources. Each cache is stamped with a digest
# of every module the compiled core is built from (quadftc._jit.core_stamp), so an edit
# recompiles by itself; this only frees the disk.
clean-cache:
	find src -name '*.nbi' -delete -o -name '*.nbc' -delete

clean: clean-cache
	rm -rf $(VENV) out build mutants src/*.egg-info
