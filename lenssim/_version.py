"""lenssim's version (pyproject.toml's ``version``), importable from any layer without the package's API."""

__version__ = "0.1.0"
