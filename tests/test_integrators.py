"""Dormand-Prince 5(4): accuracy against closed-form solutions, convergence order, failure codes."""

import numpy as np
from numba import njit

from flexarm.sim.dopri5 import (STATUS_MAX_STEPS, STATUS_NONFINITE, STATUS_OK,
                                STATUS_STEP_TOO_SMALL, dopri5_loop)


@njit(cache=True)
def oscillator(t, x, args, out):
    omega = args[0]
    out[0] = x[1]
    out[1] = -omega * omega * x[0]


@njit(cache=True)
def kepler(t, x, args, out):
    r3 = (x[0] ** 2 + x[1] ** 2) ** 1.5
    out[0], out[1] = x[2], x[3]
    out[2], out[3] = -x[0] / r3, -x[1] / r3


@njit(cache=True)
def blow_up(t, x, args, out):
    out[0] = x[0] * x[0]  # x = 1 / (1 - t) for x(0) = 1: infinite at t = 1


# each problem gets its driver the way production does (flexarm.sim.closed_loop.integrate_arm):
# a compiled function that names its right-hand side and inlines the one dopri5_loop
@njit
def integrate_oscillator(args, x0, t, rtol, atol, max_steps, x_out, carry):
    return dopri5_loop(oscillator, args, x0, t, rtol, atol, max_steps, np.inf, x_out, carry)


@njit
def integrate_kepler(args, x0, t, rtol, atol, max_steps, x_out, carry):
    return dopri5_loop(kepler, args, x0, t, rtol, atol, max_steps, np.inf, x_out, carry)


@njit
def integrate_blow_up(args, x0, t, rtol, atol, max_steps, x_out, carry):
    return dopri5_loop(blow_up, args, x0, t, rtol, atol, max_steps, np.inf, x_out, carry)


DRIVERS = {oscillator: integrate_oscillator, kepler: integrate_kepler, blow_up: integrate_blow_up}


def run(rhs, args, x0, t, rtol, atol, max_steps=10**6):
    x_out = np.empty((t.size, x0.size))
    status, written, accepted, rejected, reached = DRIVERS[rhs](args, x0, t, rtol, atol, max_steps,
                                                                x_out, np.zeros(1))
    return status, x_out[:written], accepted, reached


def test_oscillator_matches_cosine_at_every_output_time():
    t = np.linspace(0.0, 10.0, 2001)  # outputs far denser than the steps: dense output at work
    status, x, accepted, _ = run(oscillator, (2.0,), np.array([1.0, 0.0]), t, 1e-10, 1e-12)
    assert status == STATUS_OK and x.shape == (t.size, 2)
    assert accepted < 1000
    assert np.max(np.abs(x[:, 0] - np.cos(2 * t))) < 2e-9
    assert np.max(np.abs(x[:, 1] + 2 * np.sin(2 * t))) < 4e-9


def test_step_count_grows_as_the_fifth_root_of_the_tolerance():
    # a method of order p takes steps h ~ tol^(1/(p+1)) with the error estimator of order 4:
    # 100x tighter tolerance -> 100^(1/5) = 2.51x more steps; the error stays below ~100 tol
    t = np.array([0.0, 20.0])
    steps, errors = [], []
    for rtol in (1e-6, 1e-8, 1e-10):
        _, x, accepted, _ = run(kepler, (0,), np.array([1.0, 0.0, 0.0, 1.0]), t, rtol, rtol)
        steps.append(accepted)
        errors.append(np.hypot(x[-1, 0] - np.cos(20.0), x[-1, 1] - np.sin(20.0)))
        assert errors[-1] < 1000 * rtol
    for coarse, fine in zip(steps, steps[1:]):
        assert 100 ** 0.2 * 0.9 < fine / coarse < 100 ** 0.2 * 1.1
    assert errors[0] > errors[1] > errors[2]


def test_nonfinite_solution_stops_with_status_and_keeps_what_it_had():
    t = np.linspace(0.0, 2.0, 20)  # x = 1 / (1 - t) has its pole between t[9] and t[10]
    status, x, _, reached = run(blow_up, (0,), np.array([1.0]), t, 1e-8, 1e-8)
    assert status in (STATUS_NONFINITE, STATUS_STEP_TOO_SMALL)
    assert reached <= 1.0 + 1e-6
    assert x.shape[0] == 10
    np.testing.assert_allclose(x[:, 0], 1.0 / (1.0 - t[:10]), rtol=1e-6)


def test_step_budget_is_reported():
    status, _, _, reached = run(oscillator, (50.0,), np.array([1.0, 0.0]),
                                np.array([0.0, 100.0]), 1e-10, 1e-12, max_steps=50)
    assert status == STATUS_MAX_STEPS and reached < 100.0
