"""The ``flexarm`` command: one module per command, the text helpers, and the one table that maps
library parameters to command-line flags (:mod:`flexarm.cli.flags`)."""

import os

# One BLAS thread unless the user asks for more (before NumPy loads): flexarm's matrices are
# small, and OpenBLAS's idle threads spin for about 0.1 s of CPU in every process.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from flexarm.cli.main import main, run  # noqa: E402

__all__ = ["main", "run"]
