"""Radau IIA (order 5): the derived tableau against HNW's closed forms, the decoupled Newton
step against the full 3n system, accuracy on closed-form and reference solutions, L-stability,
and the arm runs against Dormand-Prince."""

import numpy as np
import pytest
from numba import njit
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from flexarm.sim import radau as R
from flexarm.control import joint_inertia, make_controller
from flexarm.arm.examples import load_example
from flexarm.sim.dopri5 import (STATUS_MAX_STEPS, STATUS_NONFINITE, STATUS_OK,
                                 STATUS_STEP_TOO_SMALL)
from flexarm.engine.model import build_model
from flexarm.sim.simulate import Controller, simulate
from flexarm.sim.trajectory import JointTrajectory

S6 = np.sqrt(6.0)


@njit(cache=True)
def linear_rhs(t, x, L, out):
    for i in range(x.size):
        total = 0.0
        for j in range(x.size):
            total += L[i, j] * x[j]
        out[i] = total


@njit(cache=True)
def linear_jacobian(t, x, L, f0, out):
    out[:, :] = L


@njit(cache=True)
def van_der_pol(t, x, mu, out):
    out[0] = x[1]
    out[1] = mu * ((1.0 - x[0] ** 2) * x[1] - x[0])


@njit(cache=True)
def van_der_pol_jacobian(t, x, mu, f0, out):
    out[0, 0], out[0, 1] = 0.0, 1.0
    out[1, 0] = mu * (-2.0 * x[0] * x[1] - 1.0)
    out[1, 1] = mu * (1.0 - x[0] ** 2)


@njit(cache=True)
def blow_up(t, x, args, out):
    out[0] = x[0] * x[0]


@njit(cache=True)
def blow_up_jacobian(t, x, args, f0, out):
    out[0, 0] = 2.0 * x[0]


@njit(cache=True)
def switching(t, x, args, out):
    out[0] = -0.5 if t < 1.0 else -1000.0 * x[0] ** 3


@njit(cache=True)
def switching_jacobian(t, x, args, f0, out):
    out[0, 0] = 0.0 if t < 1.0 else -3000.0 * x[0] ** 2


# each problem gets its driver the way production does (flexarm.sim.closed_loop.integrate_arm_radau):
# a compiled function that names its right-hand side and inlines the one radau5_loop
@njit
def integrate_linear_rhs(args, x0, t, rtol, atol, max_steps, x_out, ws):
    return R.radau5_loop(linear_rhs, linear_jacobian, args, x0, t, rtol, atol, max_steps, np.inf, x_out, ws)


@njit
def integrate_van_der_pol(args, x0, t, rtol, atol, max_steps, x_out, ws):
    return R.radau5_loop(van_der_pol, van_der_pol_jacobian, args, x0, t, rtol, atol, max_steps, np.inf, x_out, ws)


@njit(cache=True)
def jump(t, x, t_jump, out):
    # x = (position, rate): from rest, a constant acceleration of 1e4 switched on after t_jump
    out[0] = x[1]
    out[1] = 1e4 if t > t_jump else 0.0


@njit(cache=True)
def jump_jacobian(t, x, t_jump, f0, out):
    out[:, :] = 0.0
    out[0, 1] = 1.0


@njit
def integrate_jump(args, x0, t, rtol, atol, max_steps, x_out, ws):
    return R.radau5_loop(jump, jump_jacobian, args, x0, t, rtol, atol, max_steps, np.inf, x_out, ws)


@njit
def integrate_switching(args, x0, t, rtol, atol, max_steps, x_out, ws):
    return R.radau5_loop(switching, switching_jacobian, args, x0, t, rtol, atol, max_steps, np.inf, x_out, ws)


@njit
def integrate_blow_up(args, x0, t, rtol, atol, max_steps, x_out, ws):
    return R.radau5_loop(blow_up, blow_up_jacobian, args, x0, t, rtol, atol, max_steps, np.inf, x_out, ws)


DRIVERS = {linear_rhs: integrate_linear_rhs, van_der_pol: integrate_van_der_pol,
           switching: integrate_switching, blow_up: integrate_blow_up, jump: integrate_jump}


def run(rhs, jacobian, args, x0, t, rtol, atol, max_steps=10**6):
    x0 = np.asarray(x0, float)
    x_out = np.empty((t.size, x0.size))
    status, written, accepted, rejected, reached = DRIVERS[rhs](
        args, x0, t, rtol, atol, max_steps, x_out, R.radau_workspace(x0.size))
    return status, x_out[:written], accepted, reached


# --------------------------------------------------------------------------------------------
# the tableau, typed in the module, against its derivation there and against the closed forms
# (HNW IV.5, Table 5.6; IV.8)
# --------------------------------------------------------------------------------------------
def test_typed_tableau_is_what_the_derivation_gives():
    # _tableau() derives every constant from the nodes (polynomial integrals, the eigen
    # decomposition of A^-1); the module types them in so that no process pays for it. The
    # numbers were printed from the derivation: they agree to a few units in the last place
    # (1e-14 relative leaves room for another LAPACK); an eigenvector is only defined up to a
    # scale, so T is compared after matching each column's sign, and T^-1 must be T's inverse
    names = ("NODES", "RADAU_A", "GAMMA", "SIGMA", "T_MATRIX", "T_INVERSE", "ERROR_WEIGHTS", "DENSE")
    derived = dict(zip(names, R._tableau()))
    signs = np.sign(np.sum(R.T_MATRIX * derived["T_MATRIX"], axis=0))
    derived["T_MATRIX"] = derived["T_MATRIX"] * signs
    derived["T_INVERSE"] = derived["T_INVERSE"] * signs[:, None]
    for name in names:
        np.testing.assert_allclose(getattr(R, name), derived[name], rtol=1e-14, atol=1e-15,
                                   err_msg=name)
    np.testing.assert_allclose(R.T_INVERSE @ R.T_MATRIX, np.eye(3), atol=1e-14)


def test_collocation_matrix_is_radau_iia():
    closed = np.array([
        [(88 - 7 * S6) / 360, (296 - 169 * S6) / 1800, (-2 + 3 * S6) / 225],
        [(296 + 169 * S6) / 1800, (88 + 7 * S6) / 360, (-2 - 3 * S6) / 225],
        [(16 - S6) / 36, (16 + S6) / 36, 1 / 9]])
    np.testing.assert_allclose(R.RADAU_A, closed, rtol=0, atol=1e-14)
    np.testing.assert_allclose(R.NODES, [(4 - S6) / 10, (4 + S6) / 10, 1.0], atol=1e-15)


def test_eigenvalues_error_weights_and_dense_output_match_hairer():
    # A^-1 has the real eigenvalue 3 + 3^(2/3) - 3^(1/3) and the pair alpha +- i beta (IV.8.10)
    assert R.GAMMA == pytest.approx(3 + 3 ** (2 / 3) - 3 ** (1 / 3), rel=1e-14)
    assert R.SIGMA_RE == pytest.approx(3 + 0.5 * (3 ** (1 / 3) - 3 ** (2 / 3)), rel=1e-14)
    assert abs(R.SIGMA_IM) == pytest.approx(0.5 * (3 ** (5 / 6) + 3 ** (7 / 6)), rel=1e-14)
    block = R.T_INVERSE @ np.linalg.inv(R.RADAU_A) @ R.T_MATRIX
    expected = np.array([[R.GAMMA, 0, 0], [0, R.SIGMA_RE, -R.SIGMA_IM], [0, R.SIGMA_IM, R.SIGMA_RE]])
    np.testing.assert_allclose(block, expected, atol=1e-12)
    # the embedded error weights of RADAU5: (-13 - 7 sqrt6, -13 + 7 sqrt6, -1) / 3
    np.testing.assert_allclose(R.ERROR_WEIGHTS, np.array([-13 - 7 * S6, -13 + 7 * S6, -1]) / 3,
                               rtol=1e-13)
    # the collocation polynomial's coefficients (CONTR5)
    P = np.array([[13 / 3 + 7 * S6 / 3, -23 / 3 - 22 * S6 / 3, 10 / 3 + 5 * S6],
                  [13 / 3 - 7 * S6 / 3, -23 / 3 + 22 * S6 / 3, 10 / 3 - 5 * S6],
                  [1 / 3, -8 / 3, 10 / 3]])
    np.testing.assert_allclose(R.DENSE.T, P, rtol=1e-12)


def test_decoupled_newton_step_solves_the_full_collocation_system():
    """One simplified-Newton iteration from Z = 0 through the real and complex n x n systems
    equals the solve of (I - h A (x) J) dZ = h (A (x) I) F (IV.8.4) with the 3n x 3n matrix."""
    rng = np.random.default_rng(3)
    n, h = 5, 0.07
    J = rng.normal(size=(n, n)) * 4
    F = rng.normal(size=(3, n))
    ws = R.radau_workspace(n)
    ws[R.JAC][:] = J
    R.radau_begin_step(ws, np.ones(n), h, 1e-6, 1e-6, True)
    ws[R.F][:] = F
    R.radau_newton(ws, h, 1e300)
    full = np.eye(3 * n) - h * np.kron(R.RADAU_A, J)
    dZ = np.linalg.solve(full, h * np.kron(R.RADAU_A, np.eye(n)) @ F.reshape(-1))
    np.testing.assert_allclose(ws[R.Z].reshape(-1), dZ, rtol=1e-11, atol=1e-13)


def test_lu_factor_and_solve_with_pivoting():
    rng = np.random.default_rng(5)
    for dtype in (float, complex):
        a = rng.normal(size=(7, 7)).astype(dtype)
        a[0, 0] = 0.0  # forces a row exchange
        b = rng.normal(size=7).astype(dtype)
        lu, piv, x = a.copy(), np.zeros(7, np.int64), b.copy()
        assert R.lu_factor(lu, piv)
        R.lu_solve(lu, piv, x)
        np.testing.assert_allclose(a @ x, b, atol=1e-12)
    assert not R.lu_factor(np.zeros((3, 3)), np.zeros(3, np.int64))


# --------------------------------------------------------------------------------------------
# accuracy and stiffness
# --------------------------------------------------------------------------------------------
STIFF = np.array([[-1e3, 0.0, 0.0], [0.0, -0.5, 20.0], [0.0, -20.0, -0.5]])


@pytest.mark.parametrize("rtol", [1e-4, 1e-6, 1e-8, 1e-10])
def test_stiff_linear_system_against_the_matrix_exponential(rtol):
    # a -1000 /s decay beside a lightly damped 20 rad/s oscillator, every output on the dense
    # polynomial: the global error stays within 1.5 rtol (measured 0.2 to 0.7 rtol)
    t = np.linspace(0.0, 5.0, 51)
    x0 = np.array([1.0, 1.0, 0.0])
    status, x, _, _ = run(linear_rhs, linear_jacobian, STIFF, x0, t, rtol, rtol)
    exact = np.array([expm(STIFF * tk) @ x0 for tk in t])
    assert status == STATUS_OK
    assert np.abs(x - exact).max() < 1.5 * rtol


def test_step_count_does_not_grow_with_stiffness():
    # L-stability: a decay 1000x faster costs no more steps (explicit DP5 would need ~|lambda|)
    t = np.array([0.0, 5.0])
    counts = []
    for fast in (-1e3, -1e6):
        L = STIFF.copy()
        L[0, 0] = fast
        counts.append(run(linear_rhs, linear_jacobian, L, np.array([1.0, 1.0, 0.0]), t, 1e-6,
                          1e-6)[2])
    assert counts[1] <= 1.1 * counts[0]
    assert counts[1] < 1000


def test_van_der_pol_mu_1000_against_scipy_radau():
    """Stiff limit cycle: against SciPy's independent Radau at rtol = atol = 1e-12."""
    t = np.array([0.0, 1.0, 2.0])
    ref = solve_ivp(lambda s, x: [x[1], 1e3 * ((1 - x[0] ** 2) * x[1] - x[0])], (0, 2), [2.0, 0.0],
                    method="Radau", rtol=1e-12, atol=1e-12, t_eval=t).y.T
    for rtol, bound in ((1e-6, 3e-6), (1e-8, 2e-8)):   # measured 1.1e-6, 4.6e-9
        status, x, accepted, _ = run(van_der_pol, van_der_pol_jacobian, 1e3, [2.0, 0.0], t, rtol,
                                     rtol)
        assert status == STATUS_OK and accepted < 2000
        assert np.abs(x - ref).max() < bound


def test_a_jump_in_the_right_hand_side_does_not_collapse_the_step():
    """x' = -1/2, then -1000 x^3 from t = 1 (exact: 1 - t/2, then (4 + 2000 (t - 1))^-1/2): a
    jump in f inside a step, after steps whose error is ~1e-18 (Radau is exact on the line)."""
    t = np.linspace(0.0, 2.0, 21)
    exact = np.where(t < 1.0, 1.0 - 0.5 * t, 1.0 / np.sqrt(4.0 + 2000.0 * np.maximum(t - 1.0, 0)))
    for rtol in (1e-6, 1e-8):
        status, x, accepted, reached = run(switching, switching_jacobian, 0, [1.0], t, rtol,
                                           rtol * 1e-3)
        assert status == STATUS_OK and reached == 2.0 and accepted < 500
        assert np.abs(x[:, 0] - exact).max() < 20 * rtol


@pytest.mark.parametrize("t_jump", [0.0, 1e-3])
def test_a_jump_at_or_just_after_the_first_instant_from_rest(t_jump):
    """x'' = 1e4 H(t - t_jump) from x = x' = 0 (exact: 5e3 (t - t_jump)^2 after the jump).

    f at the step's start is the value before the jump, the stages the value after it: the
    error estimate (IV.8.20, which weighs f(t, x) by 1 / gamma) is ~ h 1e4 / gamma, and with x = 0
    only atol = 1e-12 bounds it, so the step must shrink to ~1e-16 s before it can grow. With a
    floor of 1e-14 s for t < 1 s the run stopped at the jump, at t = 0 (the bang-bang step
    profile on the Damaren arm, issue 18); the floor is now the resolution of t (RADAU5's)."""
    t = np.linspace(0.0, 1.0, 11)
    exact = 5e3 * np.maximum(t - t_jump, 0.0) ** 2
    for rtol in (1e-4, 1e-9):
        status, x, accepted, reached = run(jump, jump_jacobian, t_jump, [0.0, 0.0], t, rtol,
                                           1e-12)
        assert status == STATUS_OK and reached == 1.0 and accepted < 200   # measured 13 to 51
        # the solution is a parabola after the jump, which Radau IIA (order 5) integrates
        # exactly; what is left is the crossing of the jump, within the tolerance of one step
        assert np.abs(x[:, 0] - exact).max() < 1e-6 * exact.max()


def test_step_budget_is_reported():
    status, _, accepted, reached = run(van_der_pol, van_der_pol_jacobian, 1e3, [2.0, 0.0],
                                       np.array([0.0, 2.0]), 1e-8, 1e-8, max_steps=40)
    assert status == STATUS_MAX_STEPS and accepted <= 40 and reached < 2.0


def test_blow_up_stops_with_a_status_and_keeps_what_it_had():
    t = np.linspace(0.0, 2.0, 20)  # x = 1 / (1 - t): the pole between t[9] and t[10]
    status, x, _, reached = run(blow_up, blow_up_jacobian, 0, [1.0], t, 1e-8, 1e-8)
    assert status in (STATUS_NONFINITE, STATUS_STEP_TOO_SMALL)
    assert reached <= 1.0 + 1e-6 and x.shape[0] == 10
    np.testing.assert_allclose(x[:, 0], 1.0 / (1.0 - t[:10]), rtol=1e-6)


# --------------------------------------------------------------------------------------------
# the arm: simulate(method='radau')
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def damaren_l_shape():
    model = build_model(load_example("damaren1998"))
    target = np.radians([90.0, 90.0])
    trajectory = JointTrajectory("cycloidal", np.zeros(2), target, 5.0)
    return model, trajectory, joint_inertia(model, target)


def test_stiff_joint_pd_run_agrees_with_dopri5(damaren_l_shape):
    """Damaren's L shape under joint PD (closed-loop poles down to -6900 /s): the compiled
    Radau run matches a tight DP5 run (tip: 7.8e-9 m at rtol 1e-6, 4.6e-12 m at 1e-9), in a
    seventeenth of DP5's steps at rtol = 1e-6 (1210 against 20520)."""
    model, trajectory, inertia = damaren_l_shape
    controller = Controller("joint-pd", Kp=16 * inertia, Kd=8 * inertia)
    options = dict(t_end=10.0, dt_out=0.01)
    reference = simulate(model, trajectory, controller, rtol=1e-11, atol=1e-14,
                         method="dopri5", **options)
    explicit = simulate(model, trajectory, controller, rtol=1e-6, atol=1e-9, method="dopri5",
                        **options)
    for rtol, bound in ((1e-6, 3e-8), (1e-9, 2e-11)):
        run_ = simulate(model, trajectory, controller, rtol=rtol, atol=rtol * 1e-3,
                        method="radau", **options)
        assert run_.status == "ok" and run_.meta["method"] == "radau"
        assert np.abs(run_.tip_xy - reference.tip_xy).max() < bound
        assert np.abs(run_.tau - reference.tau).max() < 10 * bound   # N m; measured 8x tip
    coarse = simulate(model, trajectory, controller, rtol=1e-6, atol=1e-9, method="radau",
                      **options)
    assert coarse.meta["steps"] * 10 < explicit.meta["steps"]


def test_a_torque_step_does_not_collapse_the_step(damaren_l_shape):
    """Joint PD holding the arm, a feedforward torque stepping (5, -3) N m within 1 ns at 0.3 s:
    before the error after a near-zero one was floored and the step factor bounded below (as in
    RADAU5), the predictive controller cut the step to ~1e-15 at the jump and the run stopped
    (found in review). Now it runs, and matches DP5 (2e-10 m)."""
    model, _, inertia = damaren_l_shape
    hold = JointTrajectory("hold", np.zeros(2), np.zeros(2), 1.0)
    table = (np.array([0.0, 0.3, 0.3 + 1e-9, 2.0]),
             np.array([[0.0, 0.0], [0.0, 0.0], [5.0, -3.0], [5.0, -3.0]]))
    controller = Controller("joint-pd", Kp=16 * inertia, Kd=8 * inertia, feedforward=table)
    options = dict(t_end=1.0, dt_out=0.01, rtol=1e-6, atol=1e-9)
    implicit = simulate(model, hold, controller, method="radau", **options)
    explicit = simulate(model, hold, controller, **options)
    assert implicit.status == "ok"
    assert np.abs(implicit.tip_xy - explicit.tip_xy).max() < 2e-9


@pytest.mark.parametrize("kind", ["feedforward", "joint-pd", "mu-tip"])
def test_the_step_profile_starts_under_radau(kind):
    """The bang-bang step profile from rest: the reference acceleration jumps at t = 0, where
    the run starts at x = 0, and again at T/2 and T, where simulate restarts. Before issue 18's
    fix Radau stopped at t = 0 ('the step size collapsed') with every controller that carries
    the rigid inverse dynamics. Now it runs and matches DP5 at rtol 1e-8 (end effector within
    2e-7 m on the whole run). The open-loop run moves 5 deg, the closed loops 20 deg: at 20 deg
    the open loop bends link 2 past twice its length, which the divergence check stops."""
    from flexarm.control.plan import plan_run

    model = build_model(load_example("damaren1998"))
    runs = []
    for method in ("radau", "dopri5"):
        angle = 5.0 if kind == "feedforward" else 20.0
        plan = plan_run(model, profile="step", to=np.radians([angle, angle]), duration=0.5,
                        t_end=0.6, controller=kind, rtol=1e-8, atol=1e-11, method=method,
                        dt_out=1e-3)
        runs.append(simulate(model, plan.trajectory, plan.controller, **plan.settings))
    assert [r.status for r in runs] == ["ok", "ok"]
    # measured 1.8e-10 m (joint PD), 3.7e-8 (mu-tip), 6.5e-8 (open loop, where nothing pulls an
    # error back): both at rtol 1e-8 on a ~1 m reach, so 2e-7 m is three times the largest
    assert np.abs(runs[0].end_effector_xy - runs[1].end_effector_xy).max() < 2e-7


def test_radau_energy_audit_of_a_mu_tip_run(damaren_l_shape):
    """E(t) - E(0) = W - D integrated with the motion: at rtol 1e-9 the audit closes to 4e-14 of
    the peak energy (RMS), as with DP5: the work and dissipation integrals ride in the state."""
    model, trajectory, _ = damaren_l_shape
    controller = make_controller(model, trajectory, "mu-tip", mu=0.96)
    run_ = simulate(model, trajectory, controller, t_end=10.0, dt_out=0.01, rtol=1e-9, atol=1e-12,
                    method="radau")
    energy = run_.kinetic + run_.elastic + run_.gravitational
    balance = (energy - energy[0]) - (run_.work - run_.dissipated)
    assert np.sqrt(np.mean(balance ** 2)) / np.abs(energy).max() < 1e-12


def test_bdf_path_still_runs(damaren_l_shape):
    model, trajectory, inertia = damaren_l_shape
    controller = Controller("joint-pd", Kp=16 * inertia, Kd=8 * inertia)
    run_ = simulate(model, trajectory, controller, t_end=1.0, dt_out=0.01, rtol=1e-6, atol=1e-9,
                    method="bdf")
    tight = simulate(model, trajectory, controller, t_end=1.0, dt_out=0.01, rtol=1e-10,
                     atol=1e-13, method="radau")
    # SciPy's BDF (order <= 5, variable order) at rtol 1e-6: tip within 2.9e-7 m of Radau at 1e-10
    assert run_.status == "ok" and np.abs(run_.tip_xy - tight.tip_xy).max() < 1e-6


def test_prescribed_spin_up_and_divergence_with_radau():
    """The spin-up beam (a prescribed joint) by Radau: the same 0.58 m peak as DP5 (tips within
    3e-11 m); the linear model without stiffening still stops at its overflow (t ~ 85 s) with a
    message, keeping the finite rows."""
    from test_simulate import SPIN_UP_BEAM

    from flexarm.arm.spec import loads_arm

    spec = loads_arm(SPIN_UP_BEAM)
    spin = JointTrajectory("spinup", np.zeros(1), np.array([6.0]), 15.0)
    options = dict(t_end=20.0, dt_out=0.05, prescribed=[0], rtol=1e-9, atol=1e-12)
    explicit = simulate(build_model(spec), spin, method="dopri5", **options)
    implicit = simulate(build_model(spec), spin, method="radau", **options)
    assert implicit.status == "ok"
    assert np.abs(implicit.tip_xy - explicit.tip_xy).max() < 1e-9
    assert implicit.audit().rms_percent < 1e-9
    soft = build_model(spec, geometric_stiffening=False)
    run_ = simulate(soft, spin, t_end=300.0, dt_out=0.5, prescribed=[0], method="radau",
                    max_deflection=None)   # no deflection limit: the overflow itself stops it
    assert run_.status.startswith("stopped at t = ") and "q1." in run_.status
    assert 20.0 < run_.t[-1] < 300.0 and np.all(np.isfinite(run_.q))
