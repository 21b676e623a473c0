"""Compiled ODE integrators: Dormand-Prince 5(4) with error control and dense output.

The integrator is an ``@njit`` function that takes the right-hand side as a compiled function
``rhs(t, x, args, xdot_out)``, so a whole run stays in machine code: no Python per step.
"""

from __future__ import annotations

import numpy as np
from flexarm import jit
from flexarm.jit import njit, overload

__all__ = ["dopri5_loop", "dopri5_in", "dopri5_steps", "dopri5_carry", "dopri5_workspace",
           "restart", "stage_state", "advance", "first_step", "begin_run",
           "should_stop", "step_too_small", "tolerance_at", "STAGE_C", "STATUS_OK",
           "STATUS_NONFINITE", "STATUS_MAX_STEPS", "STATUS_STEP_TOO_SMALL", "STATUS_STIFF"]

STATUS_OK = 0
STATUS_NONFINITE = 1  # the state or its derivative stopped being finite
STATUS_MAX_STEPS = 2
STATUS_STEP_TOO_SMALL = 3
STATUS_STIFF = 4      # stiffness detected (only when the carry asks for the test)
EPS = 2.220446049250313e-16

# Hairer's stiffness test (HNW I, IV.2 and DOPRI5's "nstiff"): h |lambda| estimated at each
# accepted step; beyond the stability boundary (3.3 on the negative real axis) 15 times
# without 12 calm steps in between, the step is held by stability, not accuracy. (Hairer's
# code resets after 6 calm steps; at the stability bound the step controller swings h |lambda|
# across 3.25 for runs of six or more, and 6 delayed the change by 1-2 s on the spin-up beam
# and Bascetta's prototype at some tolerances: 2.3x the steps; docs/simulation.md.)
STIFF_H_LAMBDA = 3.25
STIFF_STEPS, CALM_STEPS = 15, 12
# the carry between segments: proposed step, test on (1) or off (0), and the test's counters
CARRY_STEP, CARRY_DETECT, CARRY_STIFF, CARRY_CALM = range(4)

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


def tolerance_at(atol, i):
    """atol of state entry i: ``atol`` itself when a number, ``atol[i]`` when an array (nx,)."""


@overload(tolerance_at, inline="always")
def _tolerance_at(atol, i):
    if isinstance(atol, jit.types.Array):
        return lambda atol, i: atol[i]
    return lambda atol, i: atol


def dopri5_carry(detect_stiffness: bool = False) -> np.ndarray:
    """A fresh carry for :func:`dopri5_loop`: no proposed step, the stiffness test on or off."""
    return np.array([0.0, 1.0 if detect_stiffness else 0.0, 0.0, 0.0])


# the workspace of dopri5_in: the carry, the stages k, the state, the stage state, the counters
WS_CARRY, WS_K, WS_X, WS_STAGE, WS_COUNTERS = range(5)


def dopri5_workspace(nx: int, detect_stiffness: bool = False) -> tuple:
    """A fresh workspace for :func:`dopri5_in` (plain NumPy: a run loads no compiled function
    to allocate it): a :func:`dopri5_carry` and the arrays the steps work in."""
    return (dopri5_carry(detect_stiffness), np.zeros((7, nx)), np.zeros(nx), np.zeros(nx),
            np.zeros(3, np.int64))


@njit(cache=True)
def _all_finite(x):
    for i in range(x.size):
        if not np.isfinite(x[i]):
            return False
    return True


# ---------------------------------------------------------------------------------------------
# The step in pieces. A driver loop owns the right-hand side and calls, per step:
#     for s in 1..6: stage_state(k, x, h, s, stage); rhs(t + STAGE_C[s] h, stage, args, k[s])
#     h, t, ... = advance(...)
# so a loop written for one named rhs is cached by Numba (a function passed as an argument is not).
# ---------------------------------------------------------------------------------------------
STAGE_C = np.array([0.0, C2, C3, C4, C5, 1.0, 1.0])


@njit(cache=True)
def stage_state(k, x, h, s, out):
    """State at which stage s (1..6) is evaluated; s = 6 is the 5th-order solution x(t + h).

    k : (7, nx) stage derivatives (row 0 = f(t, x), rows 1..s-1 filled)."""
    for i in range(x.size):
        if s == 1:
            inc = A21 * k[0, i]
        elif s == 2:
            inc = A31 * k[0, i] + A32 * k[1, i]
        elif s == 3:
            inc = A41 * k[0, i] + A42 * k[1, i] + A43 * k[2, i]
        elif s == 4:
            inc = A51 * k[0, i] + A52 * k[1, i] + A53 * k[2, i] + A54 * k[3, i]
        elif s == 5:
            inc = A61 * k[0, i] + A62 * k[1, i] + A63 * k[2, i] + A64 * k[3, i] + A65 * k[4, i]
        else:
            inc = B1 * k[0, i] + B3 * k[2, i] + B4 * k[3, i] + B5 * k[4, i] + B6 * k[5, i]
        out[i] = x[i] + h * inc


@njit(cache=True)
def _step_error(k, x, x_new, h, rtol, atol):
    total = 0.0
    for i in range(x.size):
        err = h * (E1 * k[0, i] + E3 * k[2, i] + E4 * k[3, i] + E5 * k[4, i] + E6 * k[5, i]
                   + E7 * k[6, i])
        scale = tolerance_at(atol, i) + rtol * max(abs(x[i]), abs(x_new[i]))
        total += (err / scale) ** 2
    return np.sqrt(total / x.size)


@njit(cache=True)
def _h_lambda(k, h):
    """h |lambda| ~ h |f(x_new) - f(x_6)| / |x_new - x_6|, from the two stages at t + h (the
    6th and the FSAL 7th; HNW's DOPRI5), before the step is accepted."""
    num = 0.0
    den = 0.0
    for i in range(k.shape[1]):
        num += (k[6, i] - k[5, i]) ** 2
        d = h * ((B1 - A61) * k[0, i] - A62 * k[1, i] + (B3 - A63) * k[2, i]
                 + (B4 - A64) * k[3, i] + (B5 - A65) * k[4, i] + B6 * k[5, i])
        den += d * d
    return h * np.sqrt(num / den) if den > 0.0 else 0.0


@njit(cache=True)
def _stiffness_verdict(carry, h_lambda):
    """Count an accepted step in Hairer's test; True once the arm is judged stiff."""
    if h_lambda > STIFF_H_LAMBDA:
        carry[CARRY_CALM] = 0.0
        carry[CARRY_STIFF] += 1.0
        return carry[CARRY_STIFF] >= STIFF_STEPS
    carry[CARRY_CALM] += 1.0
    if carry[CARRY_CALM] >= CALM_STEPS:
        carry[CARRY_STIFF] = 0.0
    return False


@njit(cache=True)
def _dense_coefficients(k, x, x_new, h):
    """Shampine's 4th-order interpolant (HNW II.6, CONTD5) of the step just accepted: its
    coefficients r2..r5 of every entry into k[1:5] (those stages are spent once the step is
    taken; a step's rows then cost a few products each, :func:`_dense_row`)."""
    for i in range(x.size):
        r2 = x_new[i] - x[i]
        r3 = h * k[0, i] - r2
        r4 = r2 - h * k[6, i] - r3
        r5 = h * (D1 * k[0, i] + D3 * k[2, i] + D4 * k[3, i] + D5 * k[4, i] + D6 * k[5, i]
                  + D7 * k[6, i])
        k[1, i], k[2, i], k[3, i], k[4, i] = r2, r3, r4, r5


@njit(cache=True)
def _dense_row(k, x, theta, x_out, row):
    """The interpolant at t + theta h, from :func:`_dense_coefficients`, into x_out[row] (by
    index: a view of the row would cost a reference count per row)."""
    for i in range(x.size):
        x_out[row, i] = x[i] + theta * (k[1, i] + (1.0 - theta) * (k[2, i] + theta * (
            k[3, i] + (1.0 - theta) * k[4, i])))


@njit(cache=True)
def first_step(f, x, rtol, atol, t_span, h_max):
    """Starting step from |x| / |f|, f = x' at the start (HNW II.4, without the extra probe
    evaluation)."""
    d0 = 0.0
    d1 = 0.0
    for i in range(x.size):
        scale = tolerance_at(atol, i) + rtol * abs(x[i])
        d0 += (x[i] / scale) ** 2
        d1 += (f[i] / scale) ** 2
    d0 = np.sqrt(d0 / x.size)
    d1 = np.sqrt(d1 / x.size)
    h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    return min(h, t_span, h_max)


@njit(cache=True)
def advance(k, x, x_new, h, t, t_out, x_out, counters, rtol, atol, h_max):
    """Accept or reject the step just computed; on acceptance write dense output (k[1:5] then
    hold the interpolant's coefficients), move x to x_new and k[6] to k[0]. counters =
    [written, accepted, rejected].

    Returns (status, t, h): status STATUS_OK to go on, else why the run must stop."""
    error = _step_error(k, x, x_new, h, rtol, atol)
    if not np.isfinite(error):
        counters[2] += 1
        if step_too_small(h * 0.25, t):
            return STATUS_NONFINITE, t, h
        return STATUS_OK, t, h * 0.25
    if error > 1.0:
        counters[2] += 1
        return STATUS_OK, t, h * max(0.2, 0.9 * error ** -0.2)
    t_new = t + h
    nt = t_out.size
    if counters[0] < nt and t_out[counters[0]] <= t_new:
        _dense_coefficients(k, x, x_new, h)
    while counters[0] < nt and t_out[counters[0]] <= t_new:
        _dense_row(k, x, (t_out[counters[0]] - t) / h, x_out, counters[0])
        counters[0] += 1
    for i in range(x.size):   # element loops: a slice assignment compiles Numba's shape check
        x[i] = x_new[i]       # and its formatted error message
        k[0, i] = k[6, i]
    counters[1] += 1
    if not _all_finite(x) or not _all_finite(k[0]):
        return STATUS_NONFINITE, t_new, h
    return STATUS_OK, t_new, min(h * min(5.0, 0.9 * max(error, 1e-10) ** -0.2), h_max)


@njit(cache=True)
def begin_run(x0, t_out, x_out):
    """What every driver loop starts from: (x, stage, counters, t), with the first output row
    written. counters = [written, accepted, rejected]."""
    x, counters = np.empty(x0.size), np.empty(3, dtype=np.int64)
    t = restart(x0, t_out, x_out, x, counters)
    return x, np.empty(x0.size), counters, t


@njit(cache=True)
def restart(x0, t_out, x_out, x, counters):
    """:func:`begin_run` in given arrays: x = x0, the first output row, counters = [1, 0, 0];
    returns t_out[0]."""
    for i in range(x0.size):
        x_out[0, i] = x0[i]
        x[i] = x0[i]
    counters[0], counters[1], counters[2] = 1, 0, 0
    return t_out[0]


@njit(cache=True)
def step_too_small(h, t):
    """True when a step of h can no longer be told from t in floating point: 0.1 h <= eps |t|,
    the test of Hairer's DOPRI5 and RADAU5 (or h is zero).

    No absolute floor: where a run starts on a jump in f at x = 0 (a bang-bang reference at
    t = 0) only atol bounds the error estimate, ~ h |jump|, and the step must be allowed to
    shrink to ~ atol / |jump| (1e-15 s on the Damaren arm) before it grows again."""
    return not 0.1 * h > EPS * abs(t)


@njit(cache=True)
def should_stop(h, t, counters, max_steps):
    """STATUS_MAX_STEPS or STATUS_STEP_TOO_SMALL when the loop must give up, else STATUS_OK."""
    if counters[1] + counters[2] >= max_steps:
        return STATUS_MAX_STEPS
    if step_too_small(h, t):
        return STATUS_STEP_TOO_SMALL
    return STATUS_OK


@njit(inline="always")
def dopri5_loop(rhs, args, x0, t_out, rtol, atol, max_steps, h_max, x_out, carry):
    """Integrate ``x' = rhs(t, x)`` from ``t_out[0]`` and write the state at every ``t_out``.

    The one Dormand-Prince driver. It is inlined into each caller (``inline="always"``), so that
    a caller that names its right-hand side, such as :func:`flexarm.sim.closed_loop.integrate_arm`,
    is compiled and cached on disk as one function (Numba does not cache a function that takes
    another as an argument). ``rhs`` is called from one place only (the start is stage 0), so
    that an inlined right-hand side is compiled once.

    Parameters
    ----------
    rhs : compiled function ``rhs(t, x, args, xdot_out)``
    args : passed through to ``rhs``
    x0 : (nx,) state at ``t_out[0]``
    t_out : (nt,) increasing output times
    rtol : relative tolerance; atol : absolute tolerance, a number or (nx,) per entry (error
        per step, RMS norm)
    max_steps : step budget (accepted + rejected)
    h_max : largest step allowed (``inf`` for none)
    x_out : (nt, nx) written in place
    carry : (1,) the step proposed at the end of the previous segment (0 for a fresh start),
        updated, so that a restart where nothing jumps does not start again from a tiny step;
        or (4,) from :func:`dopri5_carry`, which adds Hairer's stiffness test: the run stops
        with STATUS_STIFF after the accepted step that decides it

    Returns
    -------
    status : STATUS_* code
    n_written : number of rows of ``x_out`` that hold the solution
    n_accepted, n_rejected : step counts
    t_reached : time of the last accepted step
    """
    x, stage, counters, t = begin_run(x0, t_out, x_out)
    return dopri5_steps(rhs, args, t_out, rtol, atol, max_steps, h_max, x_out, carry,
                        np.empty((7, x0.size)), x, stage, counters, t)


@njit(inline="always")
def dopri5_in(rhs, args, x0, t_out, rtol, atol, max_steps, h_max, x_out, ws):
    """:func:`dopri5_loop` in the arrays of a :func:`dopri5_workspace` ``ws`` (its carry
    the loop's): it allocates nothing, so that a caller compiled without reference counting
    (:func:`flexarm.jit.njit_borrowing`) runs it without an atomic count per array view."""
    t = restart(x0, t_out, x_out, ws[WS_X], ws[WS_COUNTERS])
    return dopri5_steps(rhs, args, t_out, rtol, atol, max_steps, h_max, x_out, ws[WS_CARRY],
                        ws[WS_K], ws[WS_X], ws[WS_STAGE], ws[WS_COUNTERS], t)


@njit(inline="always")
def dopri5_steps(rhs, args, t_out, rtol, atol, max_steps, h_max, x_out, carry, k, x, stage,
                 counters, t):
    """The steps of :func:`dopri5_loop` and :func:`dopri5_in`, from (t, x) in the arrays
    given."""
    t_end = t_out[-1]
    detect = carry.size > CARRY_DETECT and carry[CARRY_DETECT] > 0.0
    status = STATUS_OK
    h = 0.0
    unclipped = 0.0
    s = 0
    while True:
        if s > 0:
            stage_state(k, x, h, s, stage)
        rhs(t + STAGE_C[s] * h, x if s == 0 else stage, args, k[s])
        if s == 0:   # the start: f(t0, x0) and the first step
            if not _all_finite(k[0]):
                return STATUS_NONFINITE, 1, 0, 0, t
            h = min(carry[0], h_max) if carry[0] > 0.0 else first_step(k[0], x, rtol, atol,
                                                                       t_end - t, h_max)
        elif s < 6:
            s += 1
            continue
        else:        # all stages in: accept or reject
            taken = h
            h_lambda = _h_lambda(k, h) if detect else 0.0
            accepted = counters[1]
            status, t, h = advance(k, x, stage, h, t, t_out, x_out, counters, rtol, atol, h_max)
            # a final step clipped to the end whose error asked for no smaller step hands on
            # the step it was clipped from, if larger
            carry[0] = max(h, unclipped) if t >= t_end and unclipped > taken and h >= taken else h
            if (detect and status == STATUS_OK and counters[1] > accepted
                    and _stiffness_verdict(carry, h_lambda)):
                status = STATUS_STIFF
        if status != STATUS_OK or not t < t_end:
            break
        status = should_stop(h, t, counters, max_steps)
        if status != STATUS_OK:
            break
        unclipped, h = h, min(h, t_end - t)
        s = 1
    return status, counters[0], counters[1], counters[2], t
