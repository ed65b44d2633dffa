# The everyday commands. `make setup` once, then `make fast` while editing and `make check` before a commit.
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: setup fast test lint format typecheck check repro report docs

setup:  ## the virtual environment with the package and its test tools
	python3 -m venv $(VENV) && $(BIN)/pip install -q -e '.[test]'

fast:  ## the sub-minute loop: every test that needs no trained network, pipeline run, browser or server
	$(BIN)/pytest -q -m "not slow and not browser"

test:  ## the whole suite, as CI runs it (after lint and typecheck)
	.ci/run

lint:  ## ruff's lint rules and its formatting, checked
	$(BIN)/ruff check ptm tests tools && $(BIN)/ruff format --check ptm tests tools

format:  ## apply ruff's fixes and formatting
	$(BIN)/ruff check --fix ptm tests tools && $(BIN)/ruff format ptm tests tools

typecheck:  ## mypy on the package (pyproject.toml says how strict)
	$(BIN)/mypy ptm

check: lint typecheck fast

repro:  ## the main job: the pipeline on params.yaml's profile
	$(BIN)/dvc repro

report:  ## the report from the MLflow store alone (reports/report.md, reports/report.html)
	$(BIN)/ptm report

docs:  ## docs/cli.md generated again from the parser (a test fails while it is stale)
	$(BIN)/python -m ptm.cli.reference docs/cli.md
