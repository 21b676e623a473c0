"""Joints driven exactly along their reference: the free coordinates' accelerations from the
rows of ``M a + h = tau`` that they own, and the torque the driven joints need from theirs
(docs/simulation.md, prescribed joints). Engine-independent: it reads the mass matrix and the
bias forces the caller's engine computed."""

from __future__ import annotations

from flexarm.engine.cholesky import cholesky_solve
from flexarm.jit import njit

__all__ = ["solve_with_prescribed"]


@njit(cache=True, inline="always")
def solve_with_prescribed(M, bias, prescribed, ref_accel, tau, out, free, reduced_rhs,
                          reduced_mass):
    """Accelerations ``out`` (nq,): the joints j with ``prescribed[j]`` on ``ref_accel[j]``, the
    free coordinates f from ``M_ff a_f = tau_f - h_f - M_fp a_p``; then ``tau[j] = M_j a + h_j``
    for the driven joints. ``free`` (nq,) int64, ``reduced_rhs`` (nq,), ``reduced_mass``
    (nq * nq,) are scratch. Returns 0 or the Cholesky failure code of M_ff."""
    nq = M.shape[0]
    nf = 0
    for i in range(nq):
        if not (i < prescribed.size and prescribed[i]):
            free[nf] = i
            nf += 1
    for a in range(nf):
        i = free[a]
        total = -bias[i] + (tau[i] if i < tau.size else 0.0)
        for j in range(prescribed.size):
            if prescribed[j]:
                total -= M[i, j] * ref_accel[j]
        reduced_rhs[a] = total
        for b in range(nf):
            reduced_mass[a * nf + b] = M[i, free[b]]
    status = cholesky_solve(reduced_mass, nf, reduced_rhs)
    for j in range(prescribed.size):
        if prescribed[j]:
            out[j] = ref_accel[j]
    for a in range(nf):
        out[free[a]] = reduced_rhs[a]
    for j in range(prescribed.size):
        if prescribed[j]:
            total = bias[j]
            for k in range(nq):
                total += M[j, k] * out[k]
            tau[j] = total
    return status
