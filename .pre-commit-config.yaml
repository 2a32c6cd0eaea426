# The checks .ci/run makes before the tests, run on every commit: `pip install pre-commit && pre-commit install`.
repos:
  - repo: local
    hooks:
      - id: ruff-format
        name: ruff format
        entry: ruff format --check
        language: system
        types: [python]
      - id: ruff-check
        name: ruff check
        entry: ruff check
        language: system
        types: [python]
      - id: mypy
        name: mypy (fesmj/)
        entry: mypy fesmj
        language: system
        pass_filenames: false
        types: [python]
