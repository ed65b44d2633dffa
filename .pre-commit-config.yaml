# `pre-commit install` once; then each commit runs what `make lint typecheck` runs, on the tools in .venv.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy ptm
        entry: .venv/bin/mypy ptm
        language: system
        types: [python]
        pass_filenames: false
