"""Generated models (FLEXROB style, Bascetta et al.): the arm's dynamics derived over symbols by
the recursive Newton-Euler formulation, simplified, counted and emitted as C (docs/codegen.md).

Needs the optional extra ``flexarm[codegen]`` (SymEngine) to derive; :func:`load` of an already
generated C directory needs only a C compiler.
"""

from __future__ import annotations

__all__ = ["derive", "FUNCTIONS"]


def __getattr__(name):
    if name in ("derive", "FUNCTIONS"):
        from . import derive as _d
        return getattr(_d, name)
    raise AttributeError(name)
