# The everyday commands. `make ci` runs the steps of the README's test command (`.ci/run`) as named targets:
# what the tests need, then lint, types and the whole suite. While editing: `make fast`; before a commit: `make check`.
VENV ?= .venv
BIN := $(VENV)/bin
# the tests' subprocesses call the venv's ptm and dvc
export PATH := $(abspath $(BIN)):$(PATH)

.PHONY: ci system setup lint format typecheck suite fast check test repro report docs

ci: system setup lint typecheck suite  ## what CI runs, in this order

system:  ## Debian's chromium and postgresql when missing (the browser and tracking-server tests)
	(command -v chromium >/dev/null && (command -v initdb || ls /usr/lib/postgresql/*/bin/initdb) >/dev/null 2>&1) || (apt-get update -qq && apt-get install -y -qq chromium postgresql >/dev/null)

setup:  ## the virtual environment with the package and its test tools
	test -x $(BIN)/python || python3 -m venv $(VENV)
	$(BIN)/pip install -q -e '.[test]'

lint:  ## ruff's lint rules and its formatting, checked
	$(BIN)/ruff check ptm tests tools && $(BIN)/ruff format --check ptm tests tools

format:  ## apply ruff's fixes and formatting
	$(BIN)/ruff check --fix ptm tests tools && $(BIN)/ruff format ptm tests tools

typecheck:  ## mypy on the package (pyproject.toml says which files and how strict)
	$(BIN)/mypy

suite:  ## the whole suite on two workers, as CI runs it
	$(BIN)/pytest -q -n 2 --dist loadfile --no-loadscope-reorder

fast:  ## the minute-long loop: every test that needs no trained network, pipeline run, browser or server
	$(BIN)/pytest -q -m "not slow and not browser"

check: lint typecheck fast

test: ci

repro:  ## the main job: the pipeline on params.yaml's profile
	$(BIN)/dvc repro

report:  ## the report from the MLflow store alone (reports/report.md, reports/report.html)
	$(BIN)/ptm report

docs:  ## docs/cli.md generated again from the parser (a test fails while it is stale)
	$(BIN)/python -m ptm.cli.reference docs/cli.md
