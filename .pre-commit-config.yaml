# `pre-commit install` (with pre-commit installed beside the project) runs these before each
# commit. Every hook is the project's own tool from `make setup`'s .venv, at the version the dev
# extra pins, so that a hook passes exactly when `make lint` and `make typecheck` do, and nothing
# is downloaded.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types_or: [python, pyi]
      # mypy checks the packages named in pyproject.toml's [tool.mypy] as a whole (a file alone
      # misses what its callers pass), so it runs once, without the staged files' names.
      - id: mypy
        name: mypy
        entry: .venv/bin/mypy
        language: system
        types: [python]
        pass_filenames: false
