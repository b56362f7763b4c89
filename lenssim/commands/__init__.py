"""The command line, one module per ``lenssim`` sub-command (:mod:`lenssim.cli` builds the parser
from them). Nothing outside this package and :mod:`lenssim.cli` imports it (an import-linter
contract in ``pyproject.toml``, run by ``.ci/run``)."""
