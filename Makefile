# Both targets bootstrap their own virtual environment from nothing.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.installed

.PHONY: test lint experiment bench up clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

# lint and import order (ruff, configured in pyproject.toml); `make lint FIX=1` applies ruff's fixes
lint: $(STAMP)
	$(BIN)/ruff check $(if $(FIX),--fix,) .

experiment: $(STAMP)
	$(BIN)/trustlab experiment $(EXPERIMENT_ARGS)

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

up: $(STAMP)
	$(BIN)/trustlab up

clean:
	rm -rf $(VENV) .pytest_cache
