# The checks .ci/run makes, before each commit: `pre-commit install` once.
# Local hooks use the tools of the project's own environment (pip install -e ".[dev]"),
# so the versions are the ones CI uses and no hook repository has to be fetched.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check
        language: system
        types: [python]
      - id: mypy
        name: mypy segsets/
        entry: mypy
        language: system
        pass_filenames: false
        files: ^segsets/
