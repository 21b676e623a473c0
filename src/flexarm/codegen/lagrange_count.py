"""Plain Euler-Lagrange expansion of the same model, for operation counts only.

The energies of :func:`flexarm.codegen.symbolic.energy` are written out as single expressions (no
intermediate names), the Lagrange equations ``d/dt dT/dv - dT/dq + dV/dq + D v = tau`` are
differentiated symbolically, expanded and counted as written (no common subexpressions): the
cost of the classical symbolic Euler-Lagrange model that Bascetta et al. compare FLEXROB with.
"""

from __future__ import annotations

import symengine as se

from flexarm.engine.model import Model
from flexarm.codegen.symbolic import _Builder, energy, link_numbers
from flexarm.codegen.program import Ops, count_ops, number

__all__ = ["lagrange_equations", "lagrange_ops"]


def lagrange_equations(model: Model) -> tuple[list, _Builder]:
    """tau(q, v, a) by symbolic Euler-Lagrange, each entry expanded (nq expressions)."""
    b = _Builder(model, inline=True)
    prog, geo = b.start()
    T, Ve, Vg = energy(prog, b.links, geo, b.q, b.v, model.gravity, b.complete)
    V = Ve + Vg
    damping = [se.Integer(0)] * model.nq
    for L in link_numbers(model):
        for j in range(L.n):
            damping[L.offset + j] = number(L.damping[j]) * b.v[L.offset + j]
    out = []
    for i in range(model.nq):
        p = T.diff(b.v[i])
        ddt = se.Add(*[p.diff(b.q[j]) * b.v[j] + p.diff(b.v[j]) * b.a[j] for j in range(model.nq)])
        out.append(se.expand(ddt - T.diff(b.q[i]) + V.diff(b.q[i]) + damping[i]))
    return out, b


def lagrange_ops(model: Model) -> Ops:
    """Operation count of the expanded Euler-Lagrange inverse dynamics (no sharing)."""
    ops = Ops()
    for e in lagrange_equations(model)[0]:
        ops += count_ops(e)
    return ops
