"""Compiled ODE integrators: Dormand-Prince 5(4) with error control and dense output.

The integrator is an ``@njit`` function that takes the right-hand side as a compiled function
``rhs(t, x, args, xdot_out)``, so a whole run stays in machine code: no Python per step.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["dopri5", "STATUS_OK", "STATUS_NONFINITE", "STATUS_MAX_STEPS", "STATUS_STEP_TOO_SMALL"]

STATUS_OK = 0
STATUS_NONFINITE = 1  # the state or its derivative stopped being finite
STATUS_MAX_STEPS = 2
STATUS_STEP_TOO_SMALL = 3

# Dormand & Prince (1980) tableau; FSAL: the 7th stage is f at the new point.
C2, C3, C4, C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0,
                           -5103.0 / 18656.0)
B1, B3, B4, B5, B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
# error weights: 5th-order minus embedded 4th-order solution
E1, E3, E4, E5, E6, E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
                          22.0 / 525.0, -1.0 / 40.0)
# Shampine's continuous extension of order 4 (Hairer, Norsett & Wanner, "Solving ODEs I", II.6)
D1, D3, D4, D5, D6, D7 = (-12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0,
                          -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0,
                          -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0)


@njit(cache=True)
def _error_norm(err, x0, x1, rtol, atol):
    """RMS of the local error scaled by atol + rtol * max(|x0|, |x1|)."""
    total = 0.0
    for i in range(err.size):
        scale = atol + rtol * max(abs(x0[i]), abs(x1[i]))
        total += (err[i] / scale) ** 2
    return np.sqrt(total / err.size)


@njit(cache=True)
def _initial_step(rhs, args, t0, x0, f0, rtol, atol, t_span, work, f1):
    """Hairer's starting step: h0 from |x0| / |f0|, refined by one Euler probe (HNW II.4)."""
    d0 = _error_norm(x0, x0, x0, rtol, atol)
    d1 = _error_norm(f0, x0, x0, rtol, atol)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t_span)
    for i in range(x0.size):
        work[i] = x0[i] + h0 * f0[i]
    rhs(t0 + h0, work, args, f1)
    for i in range(x0.size):
        work[i] = f1[i] - f0[i]
    d2 = _error_norm(work, x0, x0, rtol, atol) / h0
    if max(d1, d2) <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    return min(100.0 * h0, h1, t_span)


@njit(cache=True)
def _all_finite(x):
    for i in range(x.size):
        if not np.isfinite(x[i]):
            return False
    return True


@njit(cache=True)
def dopri5(rhs, args, x0, t_out, rtol, atol, max_steps, h_max, x_out):
    """Integrate ``x' = rhs(t, x)`` from ``t_out[0]`` and write the state at every ``t_out``.

    Parameters
    ----------
    rhs : compiled function ``rhs(t, x, args, xdot_out)``
    args : tuple passed through to ``rhs``
    x0 : (nx,) state at ``t_out[0]``
    t_out : (nt,) increasing output times
    rtol, atol : relative and absolute tolerances (error per step, RMS norm)
    max_steps : step budget (accepted + rejected)
    h_max : largest step allowed (``inf`` for none)
    x_out : (nt, nx) written in place

    Returns
    -------
    status : STATUS_* code
    n_written : number of rows of ``x_out`` that hold the solution
    n_accepted, n_rejected : step counts
    t_reached : time of the last accepted step
    """
    nx = x0.size
    nt = t_out.size
    k1 = np.empty(nx); k2 = np.empty(nx); k3 = np.empty(nx); k4 = np.empty(nx)
    k5 = np.empty(nx); k6 = np.empty(nx); k7 = np.empty(nx)
    x = x0.copy(); x_new = np.empty(nx); stage = np.empty(nx); err = np.empty(nx)
    t = t_out[0]
    t_end = t_out[nt - 1]
    x_out[0, :] = x0
    n_written = 1
    n_accepted = 0
    n_rejected = 0
    if nt == 1 or t_end <= t:
        return STATUS_OK, n_written, 0, 0, t
    rhs(t, x, args, k1)
    if not _all_finite(k1):
        return STATUS_NONFINITE, n_written, 0, 0, t
    h = min(_initial_step(rhs, args, t, x, k1, rtol, atol, t_end - t, stage, k2), h_max)
    while t < t_end:
        if n_accepted + n_rejected >= max_steps:
            return STATUS_MAX_STEPS, n_written, n_accepted, n_rejected, t
        if h < 1e-14 * max(1.0, abs(t)):
            return STATUS_STEP_TOO_SMALL, n_written, n_accepted, n_rejected, t
        h = min(h, t_end - t)
        # the six new stages
        for i in range(nx):
            stage[i] = x[i] + h * A21 * k1[i]
        rhs(t + C2 * h, stage, args, k2)
        for i in range(nx):
            stage[i] = x[i] + h * (A31 * k1[i] + A32 * k2[i])
        rhs(t + C3 * h, stage, args, k3)
        for i in range(nx):
            stage[i] = x[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i])
        rhs(t + C4 * h, stage, args, k4)
        for i in range(nx):
            stage[i] = x[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i])
        rhs(t + C5 * h, stage, args, k5)
        for i in range(nx):
            stage[i] = x[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i]
                                   + A65 * k5[i])
        rhs(t + h, stage, args, k6)
        for i in range(nx):
            x_new[i] = x[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i]
                                   + B6 * k6[i])
        rhs(t + h, x_new, args, k7)
        for i in range(nx):
            err[i] = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i]
                          + E7 * k7[i])
        error = _error_norm(err, x, x_new, rtol, atol)
        if not np.isfinite(error):
            # a non-finite trial: retry smaller, give up once the step is hopeless
            n_rejected += 1
            h *= 0.25
            if not (_all_finite(x_new) or h > 1e-12 * max(1.0, abs(t))):
                return STATUS_NONFINITE, n_written, n_accepted, n_rejected, t
            continue
        if error > 1.0:
            n_rejected += 1
            h *= max(0.2, 0.9 * error ** -0.2)
            continue
        # accepted: dense output for every requested time inside (t, t + h]
        t_new = t + h
        while n_written < nt and t_out[n_written] <= t_new:
            theta = (t_out[n_written] - t) / h
            for i in range(nx):
                r2 = x_new[i] - x[i]
                r3 = h * k1[i] - r2
                r4 = r2 - h * k7[i] - r3
                r5 = h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i]
                          + D7 * k7[i])
                x_out[n_written, i] = x[i] + theta * (r2 + (1.0 - theta) * (
                    r3 + theta * (r4 + (1.0 - theta) * r5)))
            n_written += 1
        t = t_new
        x[:] = x_new
        k1[:] = k7
        n_accepted += 1
        if not _all_finite(k1):
            return STATUS_NONFINITE, n_written, n_accepted, n_rejected, t
        h = min(h * min(5.0, 0.9 * max(error, 1e-10) ** -0.2), h_max)
    return STATUS_OK, n_written, n_accepted, n_rejected, t
