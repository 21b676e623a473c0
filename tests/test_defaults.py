"""The default integrator settings (issue 14): method 'auto', rtol 3e-6, atol from the state's
sizes. The defaults must be right, not only fast: on Damaren's L-shape manoeuvre under the
command line's default joint PD and under mu-tip, the end effector stays within 1e-5 m of a
tight run of the other integrator (Dormand-Prince at rtol 1e-11; its own error against a tight
Radau run is below 1e-13 m, benchmarks/bench_defaults.py)."""

import numpy as np
import pytest

from flexarm.arm.examples import load_example
from flexarm.control.plan import plan_run
from flexarm.engine.model import build_model
from flexarm.jit import njit
from flexarm.sim.dopri5 import STATUS_OK, STATUS_STIFF, dopri5_carry, dopri5_loop
from flexarm.sim.simulate import default_atol, simulate, state_scales


@pytest.fixture(scope="module")
def damaren():
    return build_model(load_example("damaren1998"))


def _l_shape(model, controller):
    return plan_run(model, profile="cycloidal", to=np.radians([90.0, 90.0]), duration=5.0,
                    t_end=10.0, controller=controller)


@pytest.mark.parametrize("controller", ["joint-pd", "mu-tip"])
def test_default_run_is_within_10_um_of_a_tight_run(damaren, controller):
    plan = _l_shape(damaren, controller)
    run = simulate(damaren, plan.trajectory, plan.controller, **plan.settings)
    tight = simulate(damaren, plan.trajectory, plan.controller,
                     **dict(plan.settings, method="dopri5", rtol=1e-11, atol=1e-13))
    assert run.status == "ok" and run.meta["method"] == "auto"
    # the bound; measured 4.2e-7 m (joint PD) and 3.0e-9 m (mu-tip) at rtol 3e-6
    assert np.abs(run.tip_xy[:, -1] - tight.tip_xy[:, -1]).max() < 1e-5
    # both loops have fast closed-loop poles (the PD on the rotor: ~ -6900 /s; mu-tip's less):
    # Hairer's test hands them to Radau, which then takes far fewer steps than DP5 at rtol 1e-11
    methods = [method for _, method in run.meta["method_changes"]]
    assert methods == ["dopri5", "radau"]
    assert run.meta["steps"] < tight.meta["steps"] / 5


def test_the_default_rtol_keeps_the_worst_bundled_case_within_a_third_of_10_um():
    # the rule that chose DEFAULT_RTOL (docs/simulation.md): every bundled case within a third
    # of the 1e-5 m target; the gantry's slide and flexible beam are the worst of them
    # (measured 2.5e-6 m at rtol 3e-6; 6.9e-6 m at 1e-5, which the rule therefore refuses)
    gantry = build_model(load_example("gantry_beam"))
    plan = plan_run(gantry, start=np.zeros(1), to=np.array([0.2]), duration=1.0, t_end=2.0)
    run = simulate(gantry, plan.trajectory, plan.controller, **plan.settings)
    tight = simulate(gantry, plan.trajectory, plan.controller,
                     **dict(plan.settings, method="dopri5", rtol=1e-11, atol=1e-13))
    assert run.meta["rtol"] == 3e-6 and run.status == "ok"
    assert np.abs(run.tip_xy[:, -1] - tight.tip_xy[:, -1]).max() < 1e-5 / 3


@njit(cache=True)
def _stiff_linear(t, x, args, out):
    out[0] = -args[0] * x[0]          # a fast decay beside a slow oscillator
    out[1] = x[2]
    out[2] = -x[1]


@njit
def _integrate(args, x0, t, rtol, atol, max_steps, x_out, carry):
    return dopri5_loop(_stiff_linear, args, x0, t, rtol, atol, max_steps, np.inf, x_out, carry)


def test_stiffness_test_fires_on_a_fast_pole_and_not_without_one():
    """Hairer's test: DP5 on x' = -lambda x held by its stability bound |h lambda| <= 3.3 reports
    stiffness (lambda = 1e5 /s against a 1 rad/s oscillator); with lambda = 1 it never does."""
    t = np.linspace(0.0, 10.0, 101)
    for rate, stiff in ((1e5, True), (1.0, False)):
        x_out = np.empty((t.size, 3))
        status, written, accepted, _, reached = _integrate(
            (rate,), np.array([1.0, 1.0, 0.0]), t, 1e-6, 1e-9, 10 ** 6, x_out, dopri5_carry(True))
        assert (status == STATUS_STIFF) == stiff and (status == STATUS_OK) != stiff
        if stiff:   # decided within the first few dozen accepted steps
            assert accepted < 200 and reached < 0.01
        # without the test (carry of one entry) the same run goes to the end
        x_plain = np.empty((t.size, 3))
        status, *_ = _integrate((rate,), np.array([1.0, 1.0, 0.0]), t, 1e-6, 1e-9, 10 ** 7,
                                x_plain, np.zeros(1))
        assert status == STATUS_OK
        np.testing.assert_allclose(x_plain[-1, 1:], [np.cos(10.0), -np.sin(10.0)], atol=1e-5)


def test_default_atol_is_rtol_times_one_radian_or_one_link_length(damaren):
    scales = state_scales(damaren)
    nq = damaren.nq
    # joints in rad (scale 1), elastic coordinates in m (Damaren's links are 0.5 m long)
    np.testing.assert_array_equal(scales[: damaren.n_links], 1.0)
    np.testing.assert_array_equal(scales[damaren.n_links: nq], 0.5)
    np.testing.assert_array_equal(scales[nq: 2 * nq], scales[:nq])
    np.testing.assert_allclose(default_atol(damaren, 1e-6), 1e-6 * scales)
    gantry = build_model(load_example("gantry_beam"))   # a slide: its coordinate in m
    assert state_scales(gantry)[0] == pytest.approx(gantry.spec.links[0].length)
