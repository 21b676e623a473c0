"""flexarm.control: rigid inverse dynamics, gains, controllers, and Damaren (1998) section 5.

Damaren Figs. 7-8, measured (Table 1 arm, 0 -> (90, 90) deg in T = 5 s, cycloidal, 10 s):

=========================================  ======================  ==========================
                                           rigid inverse dynamics  + mu-tip PD (mu = 0.96)
=========================================  ======================  ==========================
final end-effector error x, y (mm)         +6.93, -14.77           +9e-8, +2e-7
peak error x, y over 10 s (mm)             6.93, 14.77 (at 10 s)   5.26, 9.90
peak error during the move x, y (mm)       1.46, 3.36              5.26, 9.90
joint-rate vibration during the move       0.176, 0.186 rad/s      0.0071, 0.0084 rad/s
joint-rate vibration after T               0.083, 0.113 rad/s      0.0040, 0.0054 rad/s
joint-rate vibration, last 2 s             0.082, 0.113 rad/s      3.7e-9, 3.3e-9 rad/s
=========================================  ======================  ==========================

(vibration = largest deviation of the joint rate from its moving average over one period of the
first free mode, 8.87 Hz). As in the paper: open loop, good end-effector tracking during the
move but a steady-state rate discrepancy that makes the errors grow, and undamped joint
vibration; with mu-tip PD the steady state is much improved, the transient error a little
larger, and the joint vibration suppressed.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from flexarm.control import (CONTROLLER_KINDS, FeedforwardTable, default_times, end_effector_errors,
                             end_effector_line, gain_configuration, joint_inertia, joint_pd_gains,
                             joint_stiffness, make_controller, mode_frequencies, mu_tip_gains,
                             oscillation_amplitude, reference_samples, rigid_closed_loop_poles,
                             rigid_end_effector, rigid_inverse_dynamics, rigid_model, rigid_spec,
                             task_inertia)
from flexarm.engine.dynamics import forward_dynamics, gravity_forces, mass_matrix
from flexarm.errors import ModelError, OptionError
from flexarm.arm.examples import load_example
from flexarm.engine.kinematics import end_effector_jacobians
from flexarm.engine.model import build_model, make_data
from flexarm.linear import modes
from flexarm.sim.simulate import Controller, simulate
from flexarm.arm.spec import ArmSpec
from flexarm.sim.trajectory import JointTrajectory

L_SHAPE = np.array([np.pi / 2, np.pi / 2])


@pytest.fixture(scope="module")
def damaren():
    spec = load_example("damaren1998")
    return spec, build_model(spec)


def cycloidal(T=5.0):
    return JointTrajectory("cycloidal", np.zeros(2), L_SHAPE, T)


# --------------------------------------------------------------------------------------------
# the rigid arm and its inverse dynamics
# --------------------------------------------------------------------------------------------
def test_rigid_model_keeps_bodies_and_matches_the_undeformed_mass_matrix(damaren):
    spec, model = damaren
    rigid = rigid_model(spec)
    assert rigid.nq == rigid.n_links == 2 and rigid.n_modes == (0, 0)
    np.testing.assert_array_equal(rigid.tip_mass, model.tip_mass)
    np.testing.assert_array_equal(rigid.tip_inertia, model.tip_inertia)
    np.testing.assert_array_equal(rigid.rotor_inertia, model.rotor_inertia)
    assert rigid_model(model).motor_model == model.motor_model
    assert rigid_spec(spec).links[0].tip == spec.links[0].tip
    for th in ([0.0, 0.0], [0.4, 1.3], [-2.0, 0.7]):
        q = np.zeros(model.nq)
        q[:2] = th
        M_flex = mass_matrix(model, make_data(model), q)[:2, :2]
        M_rigid = mass_matrix(rigid, make_data(rigid), np.asarray(th, float))
        np.testing.assert_allclose(M_rigid, M_flex, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(joint_inertia(model, th), M_flex, rtol=1e-13)
    # the approximate motor model is carried over
    approx = build_model(spec, motor_model="approximate")
    assert rigid_model(approx).motor_model == "approximate"


@pytest.mark.parametrize("name", ["damaren1998", "morris_madani"])
@pytest.mark.parametrize("profile", ["cycloidal", "quintic", "step"])
def test_rigid_inverse_dynamics_inverts_the_rigid_forward_dynamics(name, profile):
    """At every sample, forward_dynamics(rigid, theta_d, theta_d', tau_ff) == theta_d'' (with
    gravity for the vertical Morris & Madani arm), and at rest tau = the gravity torque."""
    spec = load_example(name)
    rigid = rigid_model(spec)
    traj = JointTrajectory(profile, np.array([0.1, -0.3]), np.array([1.2, 0.9]), 2.0)
    table = rigid_inverse_dynamics(spec, traj, dt=5e-3)
    assert table.torques.shape == (table.times.size, 2)
    th, rate, acc = reference_samples(traj, table.times)
    data = make_data(rigid)
    for k in range(0, table.times.size, 7):
        a = forward_dynamics(rigid, data, th[k], rate[k], table.torques[k])
        np.testing.assert_allclose(a, acc[k], atol=1e-9 * max(1.0, np.abs(acc).max()))
    np.testing.assert_allclose(table.torques[-1], gravity_forces(rigid, data, traj.theta1), atol=1e-12)
    if profile == "step":                                  # sample pairs straddle the jumps
        assert np.any(np.isclose(table.times, 1.0 - 2e-9, atol=1e-12, rtol=0))
        assert np.any(np.isclose(table.times, 2.0 - 2e-9, atol=1e-12, rtol=0))


def test_rigid_inverse_dynamics_reproduces_the_trajectory_on_the_rigid_model(damaren):
    """The rigid model driven open loop by the feedforward alone follows theta_d (the 10 s
    Damaren run): to the integrator's tolerance when the inverse dynamics runs in the loop, and
    to the table's linear-interpolation error, which scales as dt^2 (measured 3.4e-8 rad with
    dt = 0.25 ms, 7.1e-7 rad with the default 1 ms), when sampled."""
    spec, _ = damaren
    rigid = rigid_model(spec)
    traj = cycloidal()
    for feedforward, dt, bound in ((True, None, 1e-9), ("table", 2.5e-4, 1e-6)):
        options = {} if dt is None else {"dt": dt}
        controller = make_controller(rigid, traj, "feedforward", feedforward=feedforward, **options)
        r = simulate(rigid, traj, controller, t_end=10.0, dt_out=0.01, rtol=1e-11, atol=1e-13)
        assert r.status == "ok"
        th, rate, _ = reference_samples(traj, r.t)
        assert np.abs(r.theta - th).max() < bound
        assert np.abs(r.theta_rate - rate).max() < bound
        np.testing.assert_allclose(r.tau, rigid_inverse_dynamics(spec, traj, r.t).torques,
                                   atol=1e-9)


def test_end_effector_line_feedforward_draws_a_straight_line(damaren):
    spec, _ = damaren
    rigid = rigid_model(spec)
    start, end = np.array([0.9, 0.1]), np.array([0.3, 0.6])
    traj = end_effector_line(spec, start, end, 2.0, samples=801)
    table = rigid_inverse_dynamics(rigid, traj, dt=2.5e-4)
    r = simulate(rigid, traj, Controller(feedforward=table.as_tuple()), t_end=2.5, dt_out=0.01,
                 q0=traj.theta0, rtol=1e-11, atol=1e-13)
    p = r.end_effector_xy
    u = (end - start) / np.linalg.norm(end - start)
    off_line = np.abs((p - start) @ np.array([-u[1], u[0]]))
    assert off_line.max() < 1e-5
    np.testing.assert_allclose(p[-1], end, atol=1e-5)
    rho, vel = rigid_end_effector(rigid, traj, [0.0, 2.0])
    np.testing.assert_allclose(rho, [start, end], atol=1e-12)
    np.testing.assert_allclose(vel, 0.0, atol=1e-12)
    with pytest.raises(OptionError, match="two-link"):
        end_effector_line(ArmSpec(links=spec.links[:1]), start, end, 1.0)


def test_feedforward_table_and_default_times():
    traj = JointTrajectory("step", np.zeros(2), np.ones(2), 1.0)
    t = default_times(traj, dt=0.1)
    assert t[0] == 0.0 and t[-1] == 1.0 and np.all(np.diff(t) > 0)
    assert np.sum((t > 0.49) & (t < 0.51)) == 3                 # 0.5 -/+ 1e-9 and 0.5 itself
    tab = FeedforwardTable([0.0, 1.0], [[0.0, 1.0], [2.0, 3.0]])
    np.testing.assert_allclose(tab(0.25), [0.5, 1.5])
    np.testing.assert_allclose(tab([-1.0, 2.0]), [[0.0, 1.0], [2.0, 3.0]])   # held outside
    with pytest.raises(OptionError, match="one torque row per time"):
        FeedforwardTable([0.0, 1.0], [[0.0, 1.0]])
    with pytest.raises(OptionError, match="non-decreasing"):
        FeedforwardTable([1.0, 0.0], [[0.0], [1.0]])


# --------------------------------------------------------------------------------------------
# gains
# --------------------------------------------------------------------------------------------
def test_task_space_gains_give_the_joint_space_design(damaren):
    """K_p = 16 M_rhorho: J^T K_p J = 16 M_thth, the rigid closed loop is critically damped at
    4 rad/s in every direction; the literal M_thth reading gives slow, underdamped poles."""
    _, model = damaren
    g = mu_tip_gains(model, L_SHAPE)
    assert g.kind == "mu-tip" and g.inertia == "task"
    q = np.zeros(model.nq)
    q[:2] = L_SHAPE
    J, _ = end_effector_jacobians(model, q)
    M = joint_inertia(model, L_SHAPE)
    Mrr = task_inertia(model, L_SHAPE)
    np.testing.assert_allclose(Mrr, np.linalg.inv(J).T @ M @ np.linalg.inv(J), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(J.T @ Mrr @ J, M, rtol=1e-12, atol=1e-14)     # eq. 36 identity
    Kp_joint, Kd_joint = joint_stiffness(model, L_SHAPE, g)
    np.testing.assert_allclose(Kp_joint, 16.0 * M, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(Kd_joint, 8.0 * M, rtol=1e-12, atol=1e-13)
    poles = rigid_closed_loop_poles(model, L_SHAPE, g)
    np.testing.assert_allclose(poles, -4.0, atol=1e-6)                      # (s + 4)^4
    literal = mu_tip_gains(model, L_SHAPE, inertia="joint")
    np.testing.assert_allclose(literal.Kp, 16.0 * M)
    p = rigid_closed_loop_poles(model, L_SHAPE, literal)
    assert np.all(p.real < 0) and np.max(p.real) > -0.6 and np.max(np.abs(p.imag)) > 1.0
    Kp, Kd = g                                                              # unpacks
    assert Kp.shape == Kd.shape == (2, 2)


def test_gain_errors(damaren):
    _, model = damaren
    with pytest.raises(ModelError, match="singular"):
        task_inertia(model, [0.3, 0.0])                                     # straight arm
    with pytest.raises(OptionError, match="expected one of task, joint"):
        mu_tip_gains(model, L_SHAPE, inertia="cartesian")
    with pytest.raises(ModelError, match="2 finite joint coordinates"):
        mu_tip_gains(model, [0.1])
    one = build_model(ArmSpec(links=load_example("damaren1998").links[:1]))
    with pytest.raises(ModelError, match="at least two joints"):
        task_inertia(one, [0.2])


def test_joint_pd_gains_poles(damaren):
    _, model = damaren
    g = joint_pd_gains(model, [0.3, 1.0], bandwidth_hz=0.5, zeta=0.7)
    w = 2 * np.pi * 0.5
    np.testing.assert_allclose(g.Kp, w * w * joint_inertia(model, [0.3, 1.0]), rtol=1e-14)
    p = rigid_closed_loop_poles(model, [0.3, 1.0], g)
    np.testing.assert_allclose(np.abs(p), w, rtol=1e-8)
    np.testing.assert_allclose(-p.real / np.abs(p), 0.7, rtol=1e-8)
    d = joint_pd_gains(model, [0.3, 1.0], 0.5, diagonal=True)
    assert d.Kp[0, 1] == 0.0 and d.inertia == "joint-diagonal"


# --------------------------------------------------------------------------------------------
# controllers
# --------------------------------------------------------------------------------------------
def test_make_controller_kinds(damaren):
    _, model = damaren
    traj = cycloidal()
    ff = make_controller(model, traj, "feedforward")
    assert ff.feedback == "none" and ff.feedforward is None
    assert ff.inverse_dynamics.nq == ff.inverse_dynamics.n_links == 2
    table = make_controller(model, traj, "feedforward", feedforward="table", dt=0.01)
    np.testing.assert_allclose(table.feedforward[1],
                               rigid_inverse_dynamics(model, traj, table.feedforward[0]).torques)
    pd = make_controller(model, traj, "joint-pd", bandwidth_hz=0.8)
    assert pd.feedback == "joint-pd" and not pd.gravity_compensation
    np.testing.assert_allclose(pd.Kp, joint_pd_gains(model, L_SHAPE, 0.8).Kp)
    mt = make_controller(model, traj, "mu-tip")
    assert mt.feedback == "mu-tip" and mt.mu == 0.96
    np.testing.assert_allclose(mt.Kp, mu_tip_gains(model, L_SHAPE).Kp)
    assert mt.inverse_dynamics.spec == ff.inverse_dynamics.spec   # the same rigid arm
    custom = make_controller(model, traj, "mu-tip", kp=[10.0, 20.0], kd=np.eye(2), feedforward=False)
    assert custom.feedforward is None and np.asarray(custom.Kp).shape == (2,)
    np.testing.assert_allclose(gain_configuration(traj), L_SHAPE)
    assert set(CONTROLLER_KINDS) == {"none", "torque-table", "feedforward", "joint-pd", "mu-tip"}
    none = make_controller(model, traj, "none")
    assert (none.feedback, none.feedforward, none.inverse_dynamics, none.name) == ("none", None, None, "none")
    held = make_controller(model, traj, "torque-table", torque_table=([0.0, 1.0], [[1.0, 2.0], [3.0, 4.0]]))
    assert held.name == "torque-table" and held.feedforward_kind == "table"
    assert (ff.name, ff.feedforward_kind, pd.name, mt.name) == (
        "feedforward", "rigid-inverse-dynamics", "joint-pd", "mu-tip")
    with pytest.raises(OptionError, match="expected one of none, torque-table, feedforward, joint-pd, mu-tip"):
        make_controller(model, traj, "lqr")
    with pytest.raises(OptionError, match="^mu 2.0: expected a mu in \\[0, 1\\]"):
        make_controller(model, traj, "mu-tip", mu=2.0)


def test_joint_pd_recovers_from_an_initial_error_as_designed(damaren):
    """Rigid arm holding the L shape under feedforward + joint PD (1 Hz, zeta = 1), started
    (0.05, -0.05) rad off: the error decays like the designed (1 + w t) exp(-w t), w = 2 pi rad/s."""
    spec, _ = damaren
    rigid = rigid_model(spec)
    hold = JointTrajectory("hold", L_SHAPE, L_SHAPE, 1.0)
    controller = make_controller(rigid, hold, "joint-pd", bandwidth_hz=1.0, zeta=1.0)
    e0 = np.array([0.05, -0.05])
    r = simulate(rigid, hold, controller, t_end=3.0, dt_out=0.01, q0=L_SHAPE + e0, rtol=1e-10, atol=1e-13)
    assert r.status == "ok"
    w = 2 * np.pi
    design = e0 * ((1 + w * r.t) * np.exp(-w * r.t))[:, None]
    np.testing.assert_allclose(r.theta - L_SHAPE, design, atol=1e-2 * np.abs(e0).max())  # nonlinear: 0.05 rad (measured 2.6e-4 rad)


# --------------------------------------------------------------------------------------------
# Damaren 1998 section 5, Figs. 7-8
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def damaren_runs(damaren):
    _, model = damaren
    traj = cycloidal()
    period = 1.0 / mode_frequencies(model, L_SHAPE)[0][0]
    out = {}
    for kind in ("feedforward", "mu-tip"):
        r = simulate(model, traj, make_controller(model, traj, kind, mu=0.96), t_end=10.0,
                     dt_out=0.002, rtol=1e-9, atol=1e-12)
        assert r.status == "ok"
        e = end_effector_errors(model, traj, r)
        out[kind] = dict(
            final=e[-1], peak=np.abs(e).max(axis=0), peak_move=np.abs(e[r.t <= 5.0]).max(axis=0),
            vib_move=oscillation_amplitude(r.t, r.theta_rate, period, 0.0, 5.0),
            vib_after=oscillation_amplitude(r.t, r.theta_rate, period, 5.0, 10.0),
            vib_last=oscillation_amplitude(r.t, r.theta_rate, period, 8.0, 10.0),
            rate_drift=r.theta_rate[r.t > 6.0].mean(axis=0), result=r, errors=e)
    return model, traj, period, out


def test_damaren_fig7_rigid_inverse_dynamics(damaren_runs):
    """Open loop: the end effector tracks well during the move (|e| < 4 mm) but a steady rate
    discrepancy makes the errors grow after T (final 6.9, -14.8 mm), and the joints vibrate
    undamped (0.08-0.11 rad/s to the end)."""
    _, _, period, runs = damaren_runs
    assert period == pytest.approx(1 / 8.871, rel=1e-3)
    ff = runs["feedforward"]
    assert np.all(ff["peak_move"] < 4e-3)
    np.testing.assert_allclose(ff["final"], [6.93e-3, -14.77e-3], atol=0.1e-3)
    assert np.linalg.norm(ff["final"]) > 3 * np.linalg.norm(ff["peak_move"])      # growth after T
    assert np.all(np.abs(ff["rate_drift"]) > 1e-3)                              # rate discrepancy
    assert np.all(ff["vib_move"] > 0.15) and np.all(ff["vib_last"] > 0.07)
    e = ff["errors"]
    t = ff["result"].t
    assert np.linalg.norm(e[t.searchsorted(9.0)]) > np.linalg.norm(e[t.searchsorted(7.0)])  # growing


def test_damaren_fig8_mu_tip_pd(damaren_runs):
    """With mu-tip PD: final error < 1e-6 x the open-loop one (0.2 nm against 16 mm), transient
    a little larger (peak 5.3, 9.9 mm against 1.5, 3.4 mm during the move), joint-rate vibration
    cut 20x during the move and gone by the end (3.7e-9 against 0.08-0.11 rad/s)."""
    _, _, _, runs = damaren_runs
    ff, mt = runs["feedforward"], runs["mu-tip"]
    assert np.linalg.norm(mt["final"]) < 1e-6 * np.linalg.norm(ff["final"])
    assert np.linalg.norm(mt["final"]) < 1e-8
    assert np.all(mt["peak"] < 12e-3) and np.all(mt["peak"] < ff["peak"])
    assert np.all(mt["peak_move"] > ff["peak_move"])                     # minor increase in transients
    assert np.all(mt["vib_move"] < 0.06 * ff["vib_move"])
    assert np.all(mt["vib_after"] < 0.06 * ff["vib_after"])
    assert np.all(mt["vib_last"] < 1e-6)
    np.testing.assert_allclose(mt["result"].theta[-1], L_SHAPE, atol=1e-8)


def test_oscillation_amplitude_measures_a_sinusoid():
    t = np.arange(0.0, 4.0, 1e-3)
    x = 0.3 * np.sin(2 * np.pi * 5.0 * t) + 0.2 * t
    assert oscillation_amplitude(t, x, 0.2, 0.0, 4.0) == pytest.approx(0.3, rel=2e-3)
    with pytest.raises(OptionError, match="longer than two periods"):
        oscillation_amplitude(t, x, 0.2, 1.0, 1.2)


@pytest.mark.parametrize("profile, target", [("cycloidal", [90.0, 90.0]), ("quintic", [45.0, 45.0])])
def test_default_joint_pd_respects_the_arm(profile, target):
    """Issue 18: Damaren's arm (first joints-locked mode 0.35 Hz at the L shape) under the old
    default 2 Hz joint PD bent link 1 by 43 % on his section 5 cycloid (19 % on a 45 deg
    quintic) and rang 0.40 m (0.23 m) after the move. The default now sits at half the locked
    mode: below the 20 % small-deflection limit (measured 14.5 % and 7.6 %) and a residual
    vibration at most a third of the old one (measured 0.050 and 0.057 m). Radau at rtol 1e-6
    (its error, ~1e-6 m, is far below the margins)."""
    from flexarm.control.plan import plan_run
    from flexarm.sim.summary import SMALL_DEFLECTION_LIMIT, run_summary

    model = build_model(load_example("damaren1998"))
    summaries = []
    for gains in (dict(bandwidth_hz=2.0, zeta=0.7), {}):
        plan = plan_run(model, profile=profile, to=np.radians(target), duration=5.0, t_end=10.0,
                        controller="joint-pd", rtol=1e-6, atol=1e-9, method="radau",
                        dt_out=0.01, **gains)
        result = simulate(model, plan.trajectory, plan.controller, **plan.settings)
        summaries.append(run_summary(model, result))
    old, new = summaries
    assert max(new["max_link_deflection_ratio"]) < SMALL_DEFLECTION_LIMIT
    assert new["residual_tip_deflection_m"] < old["residual_tip_deflection_m"] / 3
    locked = modes(model, np.radians(target), joints="locked").frequencies_hz[0]
    assert new["gains"]["bandwidth_hz"] == pytest.approx(locked / 2, rel=1e-12)


def test_default_joint_pd_bandwidth_is_capped_and_rigid_arms_get_the_cap(damaren):
    from flexarm.control.gains import MAX_DEFAULT_BANDWIDTH_HZ, default_joint_pd_gains

    stiff = build_model(load_example("bascetta_prototype"))   # locked mode ~5 Hz: capped
    assert default_joint_pd_gains(stiff, [0.0, 0.0]).bandwidth_hz == MAX_DEFAULT_BANDWIDTH_HZ
    from flexarm.control import rigid_model

    rigid = rigid_model(build_model(load_example("damaren1998")))
    g = default_joint_pd_gains(rigid, [0.3, 1.0])
    assert g.bandwidth_hz == MAX_DEFAULT_BANDWIDTH_HZ and "no flexible modes" in g.rule
    # given values win over the rule
    assert default_joint_pd_gains(stiff, [0.0, 0.0], 0.3, 1.0).record()["zeta"] == 1.0


def test_default_mu_is_damarens_on_his_arm_and_stabilises_the_mast_arm():
    """The default mu (the fastest-decaying linearised mu-tip loop) is Damaren's own 0.96 on his
    Table 1 arm. On the mast-mounted arm (payload 0.3 kg against 0.45 kg of links) the
    linearised loop at 0.96 grows, and the nonlinear run confirms it (it diverges, the links
    passing twice their length); the default mu settles the same move on the target."""
    from dataclasses import replace

    from flexarm.control import default_mu
    from flexarm.control.plan import plan_run
    from flexarm.engine.kinematics import tip_positions

    damaren = build_model(load_example("damaren1998"))
    L_shape = np.radians([90.0, 90.0])
    assert default_mu(damaren, L_shape, *mu_tip_gains(damaren, L_shape))[0] == 0.96
    # without gravity, so that a P law has no droop: the mu-tip point and the joints must reach
    # the target exactly (to the integrator's accuracy; 1e-4 rad after 4 s of settling at the
    # slowest closed-loop rate, about 0.5 1/s, leaves a factor > 10 of margin)
    mast = build_model(replace(load_example("mast_arm"), gravity=(0.0, 0.0)))
    target = np.radians([30.0, 30.0])
    runs = {}
    for mu in (0.96, None):
        plan = plan_run(mast, to=target, controller="mu-tip", mu=mu, duration=1.0, t_end=8.0)
        runs[mu] = (plan.controller, simulate(mast, plan.trajectory, plan.controller, **plan.settings))
    assert runs[0.96][1].status.startswith("diverged")
    law, run = runs[None]
    assert run.status == "ok" and 0.0 <= law.mu < 0.96
    assert np.max(np.abs(run.theta[-1] - target)) < 1e-4
    rho_d = tip_positions(mast, np.concatenate([target, np.zeros(mast.nq - 2)]), deflected=False)[-1]
    assert np.linalg.norm(run.end_effector_xy[-1] - rho_d) < 1e-4


def test_morris_default_mu_tip_gains_beat_gravity_and_admit_a_stable_mu():
    """Morris & Madani's vertical arm at theta_d = (30, 30) deg: the free arm falls away at
    sigma = 4.64 1/s (its linearised open loop's real pole), faster than Damaren's gain rate of
    4 rad/s, so at those gains every mu grows, collocated mu = 0 included (+1.03 1/s): it is not
    the passivity bound (without gravity the 4 rad/s loop is stable at mu = 0.9, -2.3 1/s, and
    only mu = 0.96 grows). The default rate is raised to 2 sigma and then default_mu finds a
    stable loop (measured -3.03 1/s at mu = 0.9); Damaren's arm (no gravity) keeps 4 and 8."""
    from dataclasses import replace

    from flexarm.control import default_mu, divergence_rate, mu_tip_closed_loop_growth

    morris = build_model(load_example("morris_madani"))
    theta = np.radians([30.0, 30.0])
    sigma = divergence_rate(morris, theta)
    assert 4.0 < sigma < 5.0
    damaren_rates = mu_tip_gains(morris, theta, 4.0, 8.0)
    assert all(mu_tip_closed_loop_growth(morris, theta, *damaren_rates, mu) > 0.5 for mu in (0.96, 0.5, 0.0))
    weightless = build_model(replace(load_example("morris_madani"), gravity=(0.0, 0.0)))
    assert mu_tip_closed_loop_growth(weightless, theta, *mu_tip_gains(weightless, theta, 4.0, 8.0), 0.9) < -1.0
    gains = mu_tip_gains(morris, theta)
    rate = np.sqrt(np.linalg.eigvals(np.linalg.solve(damaren_rates.Kp, gains.Kp)).real)
    np.testing.assert_allclose(rate, 2.0 * sigma / 4.0, rtol=1e-12)     # Kp = (2 sigma)^2 M
    np.testing.assert_allclose(gains.Kd, damaren_rates.Kd * 2.0 * sigma / 8.0 * 2.0, rtol=1e-12)
    mu, rule = default_mu(morris, theta, *gains)
    assert mu_tip_closed_loop_growth(morris, theta, *gains, mu) < -1.0 and "raise them" not in rule
    damaren = build_model(load_example("damaren1998"))
    L_shape = np.radians([90.0, 90.0])
    np.testing.assert_allclose(mu_tip_gains(damaren, L_shape).Kp, mu_tip_gains(damaren, L_shape, 4.0, 8.0).Kp, rtol=0)


def test_planning_a_mu_tip_run_loads_no_scipy():
    # mu-tip's default gains linearise the arm (its divergence rate) with NumPy's solve: a
    # warm mu-tip run loaded scipy.linalg (0.12 s) for that alone (Numba, where it is loaded,
    # imports the scipy package for its version, not scipy.linalg)
    probe = ("import sys, numpy as np\n"
             "from flexarm.arm.examples import load_example\n"
             "from flexarm.control.plan import plan_run\n"
             "from flexarm.engine.model import build_model\n"
             "model = build_model(load_example('damaren1998'))\n"
             "plan_run(model, to=np.radians([90.0, 90.0]), duration=5.0, controller='mu-tip')\n"
             "print('scipy.linalg' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"
