"""Forward dynamics: ``a = M^-1 ([tau; 0] - bias(q, v))`` by a Cholesky factorisation of the
mass matrix in the head of ``work`` (docs/dynamics.md section 7).

    forward_dynamics_kernel(ilink, flink, modal, glob, work, q, v, tau, out)   -> int status
"""

from __future__ import annotations

import numpy as np

from flexarm.engine.mass_matrix import mass_pass
from flexarm.engine.positions import position_pass
from flexarm.engine.rnea import rnea_pass, root_acceleration

from flexarm.jit import njit
from flexarm.engine.layout import MASS_MATRIX_HEAD

PIVOT_RTOL = 1e-11
"""A Cholesky pivot <= PIVOT_RTOL x its diagonal entry of M counts as zero (M not positive definite)."""


@njit(cache=True)
def cholesky_solve(A, nq, b):
    """In place: A (flat nq x nq, lower triangle used) -> L; b -> A^{-1} b. Returns 0 or 1 + the
    index of the first pivot that is not positive (<= PIVOT_RTOL x the diagonal entry)."""
    for j in range(nq):
        d = A[j * nq + j]
        dj = d
        for k in range(j):
            d -= A[j * nq + k] * A[j * nq + k]
        if not d > PIVOT_RTOL * dj:
            return j + 1
        d = np.sqrt(d)
        A[j * nq + j] = d
        inv = 1.0 / d
        for i in range(j + 1, nq):
            t = A[i * nq + j]
            for k in range(j):
                t -= A[i * nq + k] * A[j * nq + k]
            A[i * nq + j] = t * inv
    for i in range(nq):
        t = b[i]
        for k in range(i):
            t -= A[i * nq + k] * b[k]
        b[i] = t / A[i * nq + i]
    for i in range(nq - 1, -1, -1):
        t = b[i]
        for k in range(i + 1, nq):
            t -= A[k * nq + i] * b[k]
        b[i] = t / A[i * nq + i]
    return 0


@njit(cache=True)
def forward_dynamics_kernel(ilink, flink, modal, glob, work, q, v, tau, out):
    """out = M^{-1} ([tau; 0] - bias(q, v)) with gravity, stiffness and damping.

    ``tau`` is (n_links,) joint torques, or (nq,) a full generalised force (then the elastic
    entries act on the elastic coordinates: ``forward_dynamics(rnea(a)) = a``).

    Returns 0 on success, else 1 + the index of the coordinate whose Cholesky pivot failed
    (M not positive definite); ``out`` is then undefined.
    """
    nq = q.size
    a0x, a0y = root_acceleration(glob, work, True)   # the base state at the head of work
    position_pass(ilink, flink, modal, glob, q, work)
    rnea_pass(ilink, flink, modal, glob, work, q, v, v, False, a0x, a0y, True, out)
    for i in range(nq):
        out[i] = -out[i]
    for i in range(min(tau.size, nq)):
        out[i] += tau[i]
    mass_pass(ilink, flink, modal, glob, work, work, MASS_MATRIX_HEAD, nq)
    return cholesky_solve(work[MASS_MATRIX_HEAD:], nq, out)
