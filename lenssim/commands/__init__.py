"""The command line, one module per ``lenssim`` sub-command (:mod:`lenssim.cli` builds the parser
from them). Nothing outside this package and :mod:`lenssim.cli` imports it (an import-linter
contract in ``pyproject.toml``, run by ``.ci/run``).

The command modules import the rest of lenssim inside their command functions, not at their
tops: ``lenssim --help`` imports every command module to build its parser (0.12 s so; 0.6 s with
each command's imports at the top), and a command imports only what it runs.
"""
