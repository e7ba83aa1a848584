# bondcal: `make demo` and `make test` work on a fresh machine (Python 3.11 needed).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv demo acceptance test test-fast lint bench serve clean

# Runtime dependencies at the versions of docker/requirements.lock: the tests run on what
# the image ships.
$(STAMP): pyproject.toml docker/requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c docker/requirements.lock -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/bondcal demo --output demo-output

# The DEM campaign's acceptance test, on what `make demo` wrote (not part of `make test`).
acceptance: $(STAMP)
	$(BIN)/python -m pytest tests/acceptance --demo-output demo-output

lint: $(STAMP)
	$(BIN)/ruff check .

# The whole suite but the acceptance tests, one test module per worker process, as many
# workers as cores; more pytest options in PYTEST_FLAGS (make test PYTEST_FLAGS=--durations=0).
PARALLEL := -n auto --dist loadfile
PYTEST_FLAGS ?=

test: $(STAMP) lint
	$(BIN)/python -m pytest $(PARALLEL) --durations=30 $(PYTEST_FLAGS)

# All but the tests marked slow, of one area if given: make test-fast AREA=tests/doe
test-fast: $(STAMP)
	$(BIN)/python -m pytest $(PARALLEL) -m "not slow" --durations=10 $(PYTEST_FLAGS) $(AREA)

bench: $(STAMP)
	$(BIN)/python -m benchmarks.run
	$(BIN)/python -m benchmarks.service
	$(BIN)/python -m benchmarks.cluster
	$(BIN)/python -m benchmarks.discrepancy
	$(BIN)/python -m benchmarks.discrepancy_false_alarms
	$(BIN)/python -m benchmarks.dem

serve: $(STAMP)
	$(BIN)/bondcal serve

clean:
	rm -rf $(VENV) demo-output .pytest_cache
