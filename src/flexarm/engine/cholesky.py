"""In-place Cholesky factorisation and triangular solves on flat row-major blocks, shared by the
mass-matrix route of forward dynamics, the articulated-body recursion and the closed loop.

    cholesky_factor(A, at, n)                  -> int status
    forward_substitute(A, at, n, b, bo, stride) -> None    b <- L^-1 b
    back_substitute(A, at, n, b, bo, stride)    -> None    b <- L^-T b
    cholesky_solve(A, nq, b)                   -> int status
"""

from __future__ import annotations

import numpy as np

from flexarm.jit import njit

PIVOT_RTOL = 1e-11
"""A Cholesky pivot <= PIVOT_RTOL x its diagonal entry counts as zero (not positive definite)."""


@njit(cache=True)
def cholesky_factor(A, at, n):
    """In place: the n x n block A[at + r*n + c] (lower triangle used) -> its Cholesky factor L.
    Returns 0, or 1 + the index of the first pivot that is not positive (<= PIVOT_RTOL x the
    diagonal entry)."""
    for j in range(n):
        row_j = at + j * n
        d = A[row_j + j]
        dj = d
        for k in range(j):
            d -= A[row_j + k] * A[row_j + k]
        if not d > PIVOT_RTOL * dj:
            return j + 1
        d = np.sqrt(d)
        A[row_j + j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            row_i = at + i * n
            t = A[row_i + j]
            for k in range(j):
                t -= A[row_i + k] * A[row_j + k]
            A[row_i + j] = t * inv
    return 0


@njit(cache=True)
def forward_substitute(A, at, n, b, bo, stride):
    """b[bo + i*stride] <- L^-1 b for the factor L in A[at:] (:func:`cholesky_factor`)."""
    for i in range(n):
        t = b[bo + i * stride]
        for k in range(i):
            t -= A[at + i * n + k] * b[bo + k * stride]
        b[bo + i * stride] = t / A[at + i * n + i]


@njit(cache=True)
def back_substitute(A, at, n, b, bo, stride):
    """b[bo + i*stride] <- L^-T b for the factor L in A[at:] (:func:`cholesky_factor`)."""
    for i in range(n - 1, -1, -1):
        t = b[bo + i * stride]
        for k in range(i + 1, n):
            t -= A[at + k * n + i] * b[bo + k * stride]
        b[bo + i * stride] = t / A[at + i * n + i]


@njit(cache=True)
def cholesky_solve(A, nq, b):
    """In place: A (flat nq x nq, lower triangle used) -> L; b -> A^{-1} b. Returns 0 or 1 + the
    index of the first pivot that is not positive (<= PIVOT_RTOL x the diagonal entry)."""
    status = cholesky_factor(A, 0, nq)
    if status != 0:
        return status
    forward_substitute(A, 0, nq, b, 0, 1)
    back_substitute(A, 0, nq, b, 0, 1)
    return 0
