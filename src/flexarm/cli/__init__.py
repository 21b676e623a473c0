"""The ``flexarm`` command: one module per command, the text helpers, and the one table that maps
library parameters to command-line flags (:mod:`flexarm.cli.flags`)."""

from flexarm.cli.main import main, run

__all__ = ["main", "run"]
