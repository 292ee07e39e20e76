# Two commands do everything on a fresh machine (Python 3.11):
#   make demo   set up .venv and run the main job
#   make test   set up .venv and run the test suite
# make demo-long: PEACH 20,000 steps, No Context the demo's 10,000 (not yet timed at these defaults).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.peach-installed
DATA_DIR ?= data
JOBS ?= 2
# test processes: most tests start CLI processes whose start-up (imports) dominates, so two
# workers on two cores halve the suite's wall time; TEST_WORKERS=0 runs it in one process
TEST_WORKERS ?= 2

.PHONY: setup demo demo-long data test lint clean

setup: $(STAMP)

# torch is pinned and installed first: an unpinned resolve could pull a multi-GB CUDA build.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check torch==2.13.0
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[dev,real]'
	touch $(STAMP)

data: setup
	$(BIN)/peach-data scene=deforming_block preset=small data_dir=$(DATA_DIR) jobs=$(JOBS)

demo: setup
	$(BIN)/peach-demo data_dir=$(DATA_DIR) jobs=$(JOBS)

demo-long: setup
	$(BIN)/peach-demo long=true data_dir=$(DATA_DIR) jobs=$(JOBS)

test: setup
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

lint: setup
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) .pytest_cache build dist
