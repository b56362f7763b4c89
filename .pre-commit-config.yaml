# The checks .ci/run makes, before each commit (`pre-commit install`, once; the tools come from
# .venv, set up by `bash .ci/setup.sh --test`, so the hooks need no network).
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check (pyproject.toml [tool.ruff])
        entry: .venv/bin/ruff check
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check (pyproject.toml [tool.ruff.format])
        entry: .venv/bin/ruff format --check
        language: system
        types: [python]
      - id: lint-imports
        name: import contracts (pyproject.toml [tool.importlinter])
        entry: .venv/bin/lint-imports
        language: system
        pass_filenames: false
        types: [python]
      - id: mkdocs
        name: documentation site (mkdocs build --strict)
        entry: env NO_MKDOCS_2_WARNING=1 .venv/bin/mkdocs build --strict --quiet --site-dir .lenssim-tmp-site
        language: system
        pass_filenames: false
        files: ^(docs/|mkdocs\.yml|README\.md|lenssim/)
