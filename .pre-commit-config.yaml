# The checks .ci/run makes before the tests, run on each commit: `pip install -e '.[dev]'`, then
# `pre-commit install`. Local hooks use the tools of the active environment (the versions
# pinned in pyproject.toml's dev extra), so nothing is downloaded.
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
        name: mypy (the package, as configured in pyproject.toml)
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
