# Hooks run the tools of the project's own virtual environment (`make venv` builds it), so
# that they need no network and check with the same versions as `make lint`.
#   .venv/bin/pip install pre-commit && .venv/bin/pre-commit install
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --fix
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy
        entry: .venv/bin/mypy exms_gym dp_benchmark agents
        language: system
        types_or: [python, pyi]
        pass_filenames: false
