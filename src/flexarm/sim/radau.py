"""Compiled Radau IIA of order 5 for stiff arms (Hairer & Wanner, "Solving ODEs II", IV.8).

Three-stage collocation at the Radau points, L-stable and stiffly accurate: the step of a stiff
closed loop (a PD on a light rotor, many modes) is set by accuracy, not by the fastest pole as
for Dormand-Prince. Each step solves the collocation equations

    Z = h (A (x) I) F(x + Z),        Z = (z_1, z_2, z_3), z_i = X_i - x          (IV.8.2)

by simplified Newton with a Jacobian J kept over several steps. Hairer's transformation
W = (T^-1 (x) I) Z, with T^-1 A^-1 T = diag(gamma, [[alpha, beta], [-beta, alpha]]), splits the
3n x 3n Newton matrix into one real n x n matrix (gamma / h - J) and one complex one
((alpha - i beta) / h - J) (IV.8.14-16). The error estimate is the embedded order-3 solution
filtered through (gamma / h - J)^-1 (IV.8.19-20); dense output is the collocation polynomial.

All tableau constants are derived below from the Radau nodes (collocation integrals, eigen
decomposition of A^-1, embedded weights: :func:`_tableau`) and typed in as the numbers that
derivation gives; ``tests/test_radau.py`` checks them against it and against the closed forms
in HNW.

The step comes in pieces, as :mod:`flexarm.sim.dopri5` does for DP5, so that a driver loop for
one named right-hand side is cached by Numba; :func:`radau5_loop` is the one driver, inlined into each caller.
"""

from __future__ import annotations

import numpy as np
from flexarm.jit import njit

from flexarm.sim.dopri5 import (STATUS_NONFINITE, STATUS_OK, STATUS_STEP_TOO_SMALL, _all_finite,
                                begin_run, first_step, restart, should_stop, step_too_small,
                                tolerance_at)

__all__ = ["radau5_loop", "radau5_in", "radau5_steps", "difference_jacobian", "radau_workspace",
           "radau_begin_step", "radau_stage", "radau_newton",
           "radau_error", "radau_error_probe", "radau_refine_error", "radau_advance",
           "NODES", "NEWTON_CONTINUE", "NEWTON_CONVERGED", "NEWTON_FAILED"]

NEWTON_CONTINUE, NEWTON_CONVERGED, NEWTON_FAILED = 0, 1, 2
NEWTON_MAX_ITERATIONS = 6
MIN_FACTOR, MAX_FACTOR = 0.2, 10.0
# a Newton iteration contracting slower than this (after more than two iterations) asks for a
# fresh Jacobian; HNW advise 0.1 where a Jacobian costs many evaluations (here n)
JACOBIAN_RATE = 0.1


def _collocation_matrix(nodes: np.ndarray) -> np.ndarray:
    """a_ij = integral from 0 to c_i of the Lagrange polynomial l_j of the nodes (IV.5.2)."""
    A = np.empty((nodes.size, nodes.size))
    for j in range(nodes.size):
        others = np.delete(nodes, j)
        basis = np.poly1d(others, r=True) / np.prod(nodes[j] - others)
        integral = basis.integ()
        A[:, j] = integral(nodes) - integral(0.0)
    return A


def _tableau():
    """(NODES, RADAU_A, GAMMA, SIGMA, T_MATRIX, T_INVERSE, ERROR_WEIGHTS, DENSE) from the nodes."""
    s6 = np.sqrt(6.0)
    nodes = np.array([(4.0 - s6) / 10.0, (4.0 + s6) / 10.0, 1.0])
    A = _collocation_matrix(nodes)
    A_inv = np.linalg.inv(A)
    values, vectors = np.linalg.eig(A_inv)
    real = int(np.argmin(np.abs(values.imag)))
    pair = int(np.argmax(values.imag))
    gamma = values[real].real
    T = np.column_stack([vectors[:, real].real, vectors[:, pair].real, vectors[:, pair].imag])
    # with T = [u, Re v, Im v] for A^-1 v = (alpha + i beta) v, the complex block of
    # T^-1 A^-1 T acts on w = W_2 + i W_3 as multiplication by alpha - i beta
    sigma = np.conj(values[pair])
    # embedded order-3 weights b_hat = b + d with b_hat_0 = 1 / gamma on f(x): the conditions
    # sum b_hat c^k = 1 / (k + 1), k = 0..2, less those b already satisfies
    d = np.linalg.solve(np.vstack([np.ones(3), nodes, nodes ** 2]), [-1.0 / gamma, 0.0, 0.0])
    error_weights = gamma * (d @ A_inv)
    # dense output: z(s) = sum_k Q_k s^(k+1) through z(c_i) = z_i
    dense = np.linalg.inv(np.column_stack([nodes, nodes ** 2, nodes ** 3]))
    return nodes, A, gamma, sigma, T, np.linalg.inv(T), error_weights, dense


# the constants as _tableau() derives them, to the last bit (typed in: the derivation, with
# NumPy's polynomials and eigensolver, cost every process a millisecond at import);
# tests/test_radau.py checks them against _tableau() and against HNW's closed forms
NODES = np.array([0.15505102572168222, 0.6449489742783178, 1.0])
RADAU_A = np.array([[0.19681547722366047, -0.06553542585019842, 0.023770974348220158],
                    [0.39442431473908723, 0.29207341166522827, -0.041548752125997915],
                    [0.37640306270046686, 0.5124858261884213, 0.11111111111111105]])
GAMMA = 3.6378342527444985
SIGMA = complex(2.681082873627748, -3.0504301992474137)
T_MATRIX = np.array([[0.09123239487089362, 0.1284580621783009, -0.027308654751321205],
                     [0.2417179327071067, -0.1856359510309571, 0.34824890439657574],
                     [0.966048182615093, -0.9094035176468617, 0.0]])
T_INVERSE = np.array([[4.325579890063144, 0.3391992518158051, 0.5417705399358741],
                      [4.59501036719606, 0.36032719733585106, -0.5241056860367599],
                      [-0.5529697490581474, 2.828147131551265, -0.6554177471959994]])
ERROR_WEIGHTS = np.array([-10.048809399827414, 1.3821427331607463, -0.33333333333333315])
DENSE = np.array([[10.048809399827414, -1.3821427331607499, 0.3333333333333326],
                  [-25.62959144707664, 10.296258113743308, -2.666666666666665],
                  [15.580782047249224, -8.914115380582558, 3.3333333333333326]])
SIGMA_RE, SIGMA_IM = SIGMA.real, SIGMA.imag


# ---------------------------------------------------------------------------------------------
# small dense LU with partial pivoting, for real and complex matrices
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def lu_factor(a, pivots):
    """In-place LU of a square matrix; False if it is singular."""
    n = a.shape[0]
    for k in range(n):
        p = k
        largest = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > largest:
                largest = abs(a[i, k])
                p = i
        pivots[k] = p
        if not largest > 0.0:   # zero, or NaN from a non-finite Jacobian
            return False
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
        inverse = 1.0 / a[k, k]
        for i in range(k + 1, n):
            a[i, k] *= inverse
            factor = a[i, k]
            if factor != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= factor * a[k, j]
    return True


@njit(cache=True)
def lu_solve(a, pivots, b):
    """Solve in place with the factors of :func:`lu_factor`."""
    n = a.shape[0]
    for k in range(n):
        p = pivots[k]
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(n):
        for j in range(i):
            b[i] -= a[i, j] * b[j]
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, n):
            b[i] -= a[i, j] * b[j]
        b[i] /= a[i, i]


# ---------------------------------------------------------------------------------------------
# the step in pieces. A driver loop owns the right-hand side f and its Jacobian and calls:
#     if need_jacobian: jacobian(t, x, f0 = f(t, x)) into ws[J]
#     radau_begin_step(ws, x, h, ..., need_jacobian)
#     repeat: for s in 0..2: radau_stage(ws, x, s, X); f(t + NODES[s] h, X) into ws[F][s]
#             until radau_newton(...) != NEWTON_CONTINUE
#     error = radau_error(...)        [and once more through radau_error_probe / refine]
#     radau_advance(...); on acceptance f0 = f(t, x) at the new point
# ---------------------------------------------------------------------------------------------
# workspace slots
Z, W, F, F0, JAC, LU_REAL, PIV_REAL, LU_COMPLEX, PIV_COMPLEX, DENSE_Q, SCALE, ERR, RHS_COMPLEX, \
    FLOATS, INTS, X_STATE, X_STAGE, COUNTERS = range(18)
# FLOATS: h of the current LU (0: none), previous accepted h, previous error, Newton rate
# theta, previous Newton increment norm, h of the dense polynomial, theta / (1 - theta), the
# step to resume with (0: none), the step before it was clipped to an end
H_LU, H_OLD, ERROR_OLD, RATE, DW_OLD, H_DENSE, CONTRACTION, H_NEXT, H_UNCLIPPED = range(9)
# INTS: Jacobian current (taken at this step's start), dense polynomial usable as a guess,
# Newton iterations of the last step, last step rejected, LU singular, a Jacobian was taken,
# the next step needs a fresh one, the last Newton failure met a non-finite stage derivative;
# totals: Jacobians, factorisations, Newton iterations
JAC_CURRENT, DENSE_VALID, ITERATIONS, REJECTED, SINGULAR, HAVE_JAC, NEED_JAC, NONFINITE_STAGE, \
    N_JAC, N_LU, N_NEWTON = range(11)


def radau_workspace(nx: int) -> tuple:
    """Arrays the pieces share (slots named at module level); plain NumPy, so that a run
    loads no compiled function to allocate them (Numba types the tuple as it would its own)."""
    return (np.zeros((3, nx)), np.zeros((3, nx)), np.zeros((3, nx)), np.zeros(nx),
            np.zeros((nx, nx)), np.zeros((nx, nx)), np.zeros(nx, np.int64),
            np.zeros((nx, nx), np.complex128), np.zeros(nx, np.int64), np.zeros((3, nx)),
            np.zeros(nx), np.zeros(nx), np.zeros(nx, np.complex128),
            np.array([0.0, 0.0, 0.0, 1.0, -1.0, 0.0, 1.0, 0.0, 0.0]), np.zeros(11, np.int64),
            np.zeros(nx), np.zeros(nx), np.zeros(3, np.int64))


@njit(cache=True)
def _factor(ws, h):
    """LU of (gamma / h) I - J and ((alpha - i beta) / h) I - J (IV.8.16)."""
    J, lu_r, lu_c = ws[JAC], ws[LU_REAL], ws[LU_COMPLEX]
    n = J.shape[0]
    shift_c = complex(SIGMA_RE / h, SIGMA_IM / h)
    for i in range(n):
        for j in range(n):
            lu_r[i, j] = -J[i, j]
            lu_c[i, j] = -J[i, j]
        lu_r[i, i] += GAMMA / h
        lu_c[i, i] += shift_c
    ok = lu_factor(lu_r, ws[PIV_REAL]) and lu_factor(lu_c, ws[PIV_COMPLEX])
    ws[INTS][SINGULAR] = 0 if ok else 1
    ws[INTS][N_LU] += 1
    ws[FLOATS][H_LU] = h


@njit(cache=True)
def _dense_value(Q, s, i):
    """z(s) of the collocation polynomial, component i."""
    return s * (Q[0, i] + s * (Q[1, i] + s * Q[2, i]))


@njit(cache=True)
def radau_resume(ws):
    """(h, need_jacobian) to start a segment with: the last segment's proposal (h = 0 when there
    was none) and its Jacobian, which stays good for simplified Newton."""
    return ws[FLOATS][H_NEXT], not ws[INTS][HAVE_JAC] or ws[INTS][NEED_JAC] == 1


@njit(cache=True)
def radau_clip_step(ws, h, remaining):
    """min(h, remaining), remembering h so that the next segment resumes with it."""
    ws[FLOATS][H_UNCLIPPED] = h
    return min(h, remaining)


@njit(cache=True)
def radau_begin_step(ws, x, h, rtol, atol, new_jacobian):
    """Factor the Newton matrices if h or J changed; starting Z from the last step's polynomial
    (extrapolated to this step's nodes) or zero; W = T^-1 Z."""
    fl, it = ws[FLOATS], ws[INTS]
    if new_jacobian:
        it[JAC_CURRENT] = 1
        it[HAVE_JAC] = 1
        it[N_JAC] += 1
        fl[H_LU] = 0.0
    if fl[H_LU] != h:
        _factor(ws, h)
    Zs, Ws, Q, scale = ws[Z], ws[W], ws[DENSE_Q], ws[SCALE]
    n = x.size
    for i in range(n):
        scale[i] = tolerance_at(atol, i) + rtol * abs(x[i])
        for s in range(3):
            if it[DENSE_VALID]:
                end = _dense_value(Q, 1.0, i)
                Zs[s, i] = _dense_value(Q, 1.0 + NODES[s] * h / fl[H_DENSE], i) - end
            else:
                Zs[s, i] = 0.0
        for r in range(3):
            Ws[r, i] = T_INVERSE[r, 0] * Zs[0, i] + T_INVERSE[r, 1] * Zs[1, i] \
                + T_INVERSE[r, 2] * Zs[2, i]
    # the first iteration judges convergence by the last step's contraction (HNW's faccon)
    fl[CONTRACTION] = max(fl[CONTRACTION], 2.220446049250313e-16) ** 0.8
    fl[DW_OLD] = -1.0
    it[ITERATIONS] = 0


@njit(cache=True)
def radau_stage(ws, x, s, out):
    """The state x + z_s at which stage s (0..2) is evaluated."""
    Zs = ws[Z]
    for i in range(x.size):
        out[i] = x[i] + Zs[s, i]


@njit(cache=True)
def radau_newton(ws, h, tolerance):
    """One simplified-Newton iteration from the stage derivatives in ws[F] (IV.8.15).

    Returns NEWTON_CONVERGED, NEWTON_CONTINUE or NEWTON_FAILED (diverging, too slow, a
    singular matrix, or a non-finite stage derivative)."""
    fl, it = ws[FLOATS], ws[INTS]
    Fs, Ws, Zs, scale, rhs_c = ws[F], ws[W], ws[Z], ws[SCALE], ws[RHS_COMPLEX]
    n = scale.size
    it[NONFINITE_STAGE] = 0
    if it[SINGULAR]:
        return NEWTON_FAILED
    if not (_all_finite(Fs[0]) and _all_finite(Fs[1]) and _all_finite(Fs[2])):
        it[NONFINITE_STAGE] = 1
        return NEWTON_FAILED
    k = it[ITERATIONS]
    it[ITERATIONS] = k + 1
    it[N_NEWTON] += 1
    # right-hand sides -Lambda W / h + T^-1 F of the real and the complex system
    dw = ws[ERR]   # the error slot is free until the step has converged
    sig = complex(SIGMA_RE, SIGMA_IM)
    for i in range(n):
        g0 = T_INVERSE[0, 0] * Fs[0, i] + T_INVERSE[0, 1] * Fs[1, i] + T_INVERSE[0, 2] * Fs[2, i]
        g1 = T_INVERSE[1, 0] * Fs[0, i] + T_INVERSE[1, 1] * Fs[1, i] + T_INVERSE[1, 2] * Fs[2, i]
        g2 = T_INVERSE[2, 0] * Fs[0, i] + T_INVERSE[2, 1] * Fs[1, i] + T_INVERSE[2, 2] * Fs[2, i]
        dw[i] = g0 - GAMMA * Ws[0, i] / h
        rhs_c[i] = complex(g1, g2) - sig * complex(Ws[1, i], Ws[2, i]) / h
    lu_solve(ws[LU_REAL], ws[PIV_REAL], dw)
    lu_solve(ws[LU_COMPLEX], ws[PIV_COMPLEX], rhs_c)
    norm = 0.0
    for i in range(n):
        norm += (dw[i] / scale[i]) ** 2 + (rhs_c[i].real / scale[i]) ** 2 \
            + (rhs_c[i].imag / scale[i]) ** 2
    norm = np.sqrt(norm / (3 * n))
    if k > 0:
        rate = norm / fl[DW_OLD] if fl[DW_OLD] > 0.0 else 0.0
        fl[RATE] = rate
        if rate >= 0.99:
            return NEWTON_FAILED
        fl[CONTRACTION] = rate / (1.0 - rate)
        # too slow to converge within the iterations left
        if fl[CONTRACTION] * norm * rate ** (NEWTON_MAX_ITERATIONS - 1 - k) > tolerance:
            return NEWTON_FAILED
    for i in range(n):
        Ws[0, i] += dw[i]
        Ws[1, i] += rhs_c[i].real
        Ws[2, i] += rhs_c[i].imag
        for s in range(3):
            Zs[s, i] = T_MATRIX[s, 0] * Ws[0, i] + T_MATRIX[s, 1] * Ws[1, i] \
                + T_MATRIX[s, 2] * Ws[2, i]
    if fl[CONTRACTION] * norm <= tolerance:
        return NEWTON_CONVERGED
    fl[DW_OLD] = norm
    if k + 1 >= NEWTON_MAX_ITERATIONS:
        return NEWTON_FAILED
    return NEWTON_CONTINUE


@njit(cache=True)
def _filtered_error(ws, f, h):
    """err = ((gamma / h) I - J)^-1 (f + sum_i e_i z_i / h) into ws[ERR] (IV.8.20)."""
    Zs, err = ws[Z], ws[ERR]
    for i in range(err.size):
        err[i] = f[i] + (ERROR_WEIGHTS[0] * Zs[0, i] + ERROR_WEIGHTS[1] * Zs[1, i]
                         + ERROR_WEIGHTS[2] * Zs[2, i]) / h
    lu_solve(ws[LU_REAL], ws[PIV_REAL], err)


@njit(cache=True)
def _error_norm(ws, x, rtol, atol):
    Zs, err = ws[Z], ws[ERR]
    total = 0.0
    for i in range(x.size):
        scale = tolerance_at(atol, i) + rtol * max(abs(x[i]), abs(x[i] + Zs[2, i]))
        total += (err[i] / scale) ** 2
    return np.sqrt(total / x.size)


@njit(cache=True)
def radau_error(ws, x, h, rtol, atol):
    """Scaled RMS norm of the filtered error estimate of the converged step."""
    _filtered_error(ws, ws[F0], h)
    return _error_norm(ws, x, rtol, atol)


@njit(cache=True)
def radau_error_probe(ws, x, out):
    """x + err, where a rejected or first step evaluates f once more (IV.8.21)."""
    err = ws[ERR]
    for i in range(x.size):
        out[i] = x[i] + err[i]


@njit(cache=True)
def radau_refine_error(ws, x, f_probe, h, rtol, atol):
    """The error estimate again with f(x + err) in place of f(x) (IV.8.21)."""
    _filtered_error(ws, f_probe, h)
    return _error_norm(ws, x, rtol, atol)


@njit(cache=True)
def _step_factor(ws, h, error):
    """Gustafsson's predictive controller (IV.8.25), with the Newton-aware safety factor."""
    fl, it = ws[FLOATS], ws[INTS]
    safety = 0.9 * (2 * NEWTON_MAX_ITERATIONS + 1) / (2 * NEWTON_MAX_ITERATIONS
                                                       + it[ITERATIONS])
    if error == 0.0:
        return MAX_FACTOR
    multiplier = 1.0
    if fl[H_OLD] > 0.0 and fl[ERROR_OLD] > 0.0:
        multiplier = h / fl[H_OLD] * (fl[ERROR_OLD] / error) ** 0.25
    return safety * min(1.0, multiplier) * error ** -0.25


@njit(cache=True)
def radau_advance(ws, newton, error, x, h, t, t_out, x_out, counters, h_max):
    """Accept or reject the step; on acceptance write dense output and move x.

    counters = [written, accepted, rejected]. Returns (status, t, h, need_jacobian, accepted):
    after a Newton failure the step is retried with a fresh Jacobian, or with half the step if
    the Jacobian was already fresh."""
    fl, it = ws[FLOATS], ws[INTS]
    if newton != NEWTON_CONVERGED or not np.isfinite(error):
        counters[2] += 1
        it[DENSE_VALID] = 0
        it[REJECTED] = 1
        if not it[JAC_CURRENT]:
            return STATUS_OK, t, h, True, False
        if step_too_small(h * 0.5, t):
            nonfinite = it[NONFINITE_STAGE] or not np.isfinite(error)
            return STATUS_NONFINITE if nonfinite else STATUS_STEP_TOO_SMALL, t, h, False, False
        return STATUS_OK, t, h * 0.5, False, False
    if error > 1.0:
        counters[2] += 1
        it[REJECTED] = 1
        return STATUS_OK, t, h * max(MIN_FACTOR, _step_factor(ws, h, error)), False, False
    # accepted: dense polynomial, output rows, new state
    Zs, Q = ws[Z], ws[DENSE_Q]
    for k in range(3):
        for i in range(x.size):
            Q[k, i] = DENSE[k, 0] * Zs[0, i] + DENSE[k, 1] * Zs[1, i] + DENSE[k, 2] * Zs[2, i]
    t_new = t + h
    nt = t_out.size
    while counters[0] < nt and t_out[counters[0]] <= t_new:
        s = (t_out[counters[0]] - t) / h
        for i in range(x.size):   # by index: a view of the row would count a reference
            x_out[counters[0], i] = x[i] + _dense_value(Q, s, i)
        counters[0] += 1
    for i in range(x.size):
        x[i] += Zs[2, i]
    counters[1] += 1
    fl[H_DENSE] = h
    it[DENSE_VALID] = 1
    need_jacobian = it[ITERATIONS] > 2 and fl[RATE] > JACOBIAN_RATE
    factor = min(MAX_FACTOR, max(MIN_FACTOR, _step_factor(ws, h, error)))
    if it[REJECTED]:
        factor = min(factor, 1.0)   # no growth right after a rejection (HNW's RADAU5)
    fl[H_OLD] = h
    # floored as RADAU5's ERRACC: a near-zero error (just before a jump in f) must not make
    # the predictive controller cut the next accepted step by orders of magnitude
    fl[ERROR_OLD] = max(error, 1e-2)
    it[REJECTED] = 0
    it[JAC_CURRENT] = 0
    if not _all_finite(x):
        return STATUS_NONFINITE, t_new, h, False, True
    if not need_jacobian and 1.0 <= factor < 1.2:
        factor = 1.0   # keep h and the factorisation
    h_new = min(h * factor, h_max)
    # a step clipped to the end of the span whose error asked for no smaller step hands on the
    # step it was clipped from, if larger
    clipped = fl[H_UNCLIPPED] > h
    fl[H_NEXT] = max(h_new, min(fl[H_UNCLIPPED], h_max)) if clipped and h_new >= h else h_new
    it[NEED_JAC] = 1 if need_jacobian else 0
    return STATUS_OK, t_new, h_new, need_jacobian, True


@njit(cache=True)
def newton_tolerance(rtol):
    """Stopping tolerance of the Newton iteration, relative to the error scale."""
    return max(10.0 * 2.220446049250313e-16 / rtol, min(0.03, rtol ** 0.5))


@njit(inline="always")
def difference_jacobian(rhs, t, x, args, f0, jac):
    """Forward-difference Jacobian d(rhs)/dx (nx, nx) at (t, x), given f0 = rhs(t, x), for a
    state x = (q, v, W, D): the last two columns (the work and dissipation integrals, which
    nothing depends on) are zero without an evaluation. Inlined into a named caller.

    It allocates nothing (the Radau steps run without reference counting): each x_j is moved
    in place and put back exactly, and d(rhs)/dx_j is evaluated into row j of ``jac``, which is
    transposed at the end."""
    nx = x.size
    for j in range(nx - 2):
        x_j = x[j]
        step = 1.5e-8 * max(1.0, abs(x_j))
        x[j] = x_j + step
        rhs(t, x, args, jac[j])
        x[j] = x_j
        for i in range(nx):
            jac[j, i] = (jac[j, i] - f0[i]) / step
    for i in range(nx):
        jac[nx - 2, i] = 0.0
        jac[nx - 1, i] = 0.0
    for i in range(nx):       # row j held column j
        for j in range(i + 1, nx):
            jac[i, j], jac[j, i] = jac[j, i], jac[i, j]


# what the driver's one right-hand-side evaluation is for
EVAL_F0, EVAL_STAGE, EVAL_PROBE = 0, 1, 2


@njit(inline="always")
def radau5_loop(rhs, jacobian, args, x0, t_out, rtol, atol, max_steps, h_max, x_out, ws):
    """Integrate ``x' = rhs(t, x)`` from ``t_out[0]`` and write the state at every ``t_out``.

    The one Radau IIA driver, inlined into each caller like
    :func:`flexarm.sim.dopri5.dopri5_loop` (same arguments and returns; steps counted as
    accepted + rejected), for a compiled ``rhs(t, x, args, out)`` and
    ``jacobian(t, x, args, f0, out)`` (f0 = rhs at (t, x)). ``ws`` is the workspace of
    :func:`radau_workspace`: fresh for a new run, or the previous segment's, whose step,
    Jacobian and last collocation polynomial go on into this one.

    ``rhs`` is called from one place (what it evaluates, f at the step's start, a stage or the
    error probe, is in ``what``), so that an inlined right-hand side is compiled once.
    """
    x, stage, counters, t = begin_run(x0, t_out, x_out)
    return radau5_steps(rhs, jacobian, args, t_out, rtol, atol, max_steps, h_max, x_out, ws, x,
                        stage, counters, t)


@njit(inline="always")
def radau5_in(rhs, jacobian, args, x0, t_out, rtol, atol, max_steps, h_max, x_out, ws):
    """:func:`radau5_loop` in the workspace's own state arrays: it allocates nothing (see
    :func:`flexarm.sim.dopri5.dopri5_in`)."""
    t = restart(x0, t_out, x_out, ws[X_STATE], ws[COUNTERS])
    return radau5_steps(rhs, jacobian, args, t_out, rtol, atol, max_steps, h_max, x_out, ws,
                        ws[X_STATE], ws[X_STAGE], ws[COUNTERS], t)


@njit(inline="always")
def radau5_steps(rhs, jacobian, args, t_out, rtol, atol, max_steps, h_max, x_out, ws, x, stage,
                 counters, t):
    """The steps of :func:`radau5_loop` and :func:`radau5_in`, from (t, x) in the arrays
    given."""
    t_end = t_out[-1]
    f0, stage_f = ws[F0], ws[F]
    status = STATUS_OK
    h, need_jacobian = radau_resume(ws)
    tolerance = newton_tolerance(rtol)
    what, s, started, begin = EVAL_F0, 0, False, False
    while True:
        if begin:    # a new step (or the retry of a rejected one) from (t, x)
            begin = False
            if not t < t_end:
                break
            status = should_stop(h, t, counters, max_steps)
            if status != STATUS_OK:
                break
            h = radau_clip_step(ws, h, t_end - t)
            if need_jacobian:
                jacobian(t, x, args, f0, ws[JAC])
            radau_begin_step(ws, x, h, rtol, atol, need_jacobian)
            what, s = EVAL_STAGE, 0
        if what == EVAL_STAGE:
            radau_stage(ws, x, s, stage)
        rhs(t + NODES[s] * h if what == EVAL_STAGE else t, x if what == EVAL_F0 else stage, args,
            f0 if what == EVAL_F0 else stage_f[s])
        if what == EVAL_F0:       # f at the start of the run or of an accepted step's end
            if not _all_finite(f0):
                if not started:
                    return STATUS_NONFINITE, 1, 0, 0, t
                status = STATUS_NONFINITE
                break
            if not started:
                started = True
                h = min(h, h_max) if h > 0.0 else first_step(f0, x, rtol, atol, t_end - t, h_max)
            begin = True
            continue
        if what == EVAL_STAGE:
            if s < 2:
                s += 1
                continue
            s = 0
            newton = radau_newton(ws, h, tolerance)
            if newton == NEWTON_CONTINUE:
                continue
            error = np.inf
            if newton == NEWTON_CONVERGED:
                error = radau_error(ws, x, h, rtol, atol)
                if error > 1.0 and (counters[1] == 0 or ws[INTS][REJECTED]):
                    radau_error_probe(ws, x, stage)   # f(x + err) at s = 0's slot, then refine
                    what = EVAL_PROBE
                    continue
        else:                     # EVAL_PROBE
            newton = NEWTON_CONVERGED
            error = radau_refine_error(ws, x, stage_f[0], h, rtol, atol)
        status, t, h, need_jacobian, accepted = radau_advance(
            ws, newton, error, x, h, t, t_out, x_out, counters, h_max)
        if status != STATUS_OK:
            break
        what = EVAL_F0
        begin = not accepted
    return status, counters[0], counters[1], counters[2], t
