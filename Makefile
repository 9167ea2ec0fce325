# Every target builds the virtual environment it needs, so that a fresh clone runs with
#   make reproduce   (set-up, then the main job)
#   make test        (set-up, then the tests)
#   make mutants     (set-up, then the fault-injection check of the tests)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= reports/paper

.PHONY: venv test mutants reproduce bench lint format clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,sweep]"
	touch $(STAMP)

venv: $(STAMP)

# the test files are spread over TEST_JOBS processes (pytest-xdist), a file's tests kept
# together so that its module fixtures are built once
TEST_JOBS ?= 2

test: $(STAMP)
	$(BIN)/python -m pytest -n $(TEST_JOBS) --dist loadfile --durations=15

# fault injection: every curated fault (tests/mutants.py) must make a test fail
mutants: $(STAMP)
	$(BIN)/python -m tests.mutants $(MUTANTS_ARGS)

reproduce: $(STAMP)
	$(BIN)/exms reproduce --out $(OUT)

bench: $(STAMP)
	$(BIN)/python -m benchmarks

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy exms_gym dp_benchmark agents

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache build dist
