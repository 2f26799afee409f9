# Local hooks only: nothing is fetched from outside. The same checks as `make lint` (which CI
# runs), from the project's own virtual environment (make install):
#   .venv/bin/pre-commit install          # then every commit runs them
#   .venv/bin/pre-commit run --all-files
repos:
  - repo: local
    hooks:
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/python -m ruff format --check
        language: system
        types: [python]
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/python -m ruff check
        language: system
        types: [python]
      - id: mypy
        name: mypy (the files of pyproject.toml's [tool.mypy])
        entry: .venv/bin/python -m mypy
        language: system
        types: [python]
        pass_filenames: false
