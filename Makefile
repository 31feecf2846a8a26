# bilatune: `make run` serves the API, `make test` runs the whole suite; both set themselves up.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
HOST ?= 127.0.0.1
PORT ?= 8000
# mypy does not follow setuptools' editable finder: it reads the package through a link
# named `bilatune` to the repository root (the root is the package, see pyproject.toml).
MYPY_PATH := $(VENV)/mypy-path
# The subpackages, read from pyproject.toml's package list (the one list of them).
PACKAGES = $(shell $(BIN)/python tools/subpackages.py)

.PHONY: run test lint typecheck pytest bench openapi clean

# The C jets (solver/_jets_c.c) are built by the install: a changed source builds again.
$(STAMP): pyproject.toml solver/_jets_c.c
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/python -m bilatune serve --host $(HOST) --port $(PORT)

test: $(STAMP) lint typecheck pytest

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(STAMP)
	mkdir -p $(MYPY_PATH) && ln -sfn "$(CURDIR)" $(MYPY_PATH)/bilatune
	MYPYPATH=$(MYPY_PATH) $(BIN)/mypy -m bilatune -m bilatune.__main__ $(addprefix -p bilatune.,$(PACKAGES))

pytest: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python bench/run.py

openapi: $(STAMP)
	$(BIN)/python -m bilatune.app.openapi openapi.json

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache build *.egg-info solver/_jets_c*.so
