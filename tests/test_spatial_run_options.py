"""What `simulate` does on planar arms, on spatial arms (issue 12): prescribed joints, a Python
callback, SciPy's BDF, input shapers, the 6-D (pose) mu-tip, a Cartesian target and 3-D
snapshots, each against something independent of the spatial loop (the planar simulator on a
planar arm written as a spatial file, the energy balance, closed forms)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flexarm.arm.examples import load_example
from flexarm.control import make_controller
from flexarm.engine.model import build_model
from flexarm.engine.spatial_model import build_spatial_model
from flexarm.sim.simulate import simulate
from flexarm.sim.trajectory import JointTrajectory

TARGET = np.radians([45.0, 30.0, -30.0])


def _planar_and_spatial(name: str, gravity=None):
    spec = load_example(name)
    spec = spec if gravity is None else replace(spec, gravity=gravity)
    return build_model(spec), build_spatial_model(spec)


def _damped_waist(ratio: float = 0.02):
    spec = load_example("spatial_waist")
    links = tuple(replace(link, damping_ratio=ratio) if link.modes else link for link in spec.links)
    return build_spatial_model(replace(spec, links=links))


def _compare(planar_model, spatial_model, trajectory, planar_law, spatial_law, **options):
    """Tip and torque differences of the same run on the two simulators, and how far it moved."""
    planar = simulate(planar_model, trajectory, planar_law, **options)
    spatial = simulate(spatial_model, trajectory, spatial_law, **options)
    assert planar.status == spatial.status == "ok"
    assert np.max(np.abs(spatial.tip_xy[:, :, 2])) < 1e-12          # it stays in its plane
    moved = np.max(np.abs(planar.end_effector_xy - planar.end_effector_xy[0]))
    tips = np.max(np.abs(spatial.tip_xy[:, :, :2] - planar.tip_xy))
    torques = np.max(np.abs(spatial.tau - planar.tau)) / np.max(np.abs(planar.tau))
    return tips, torques, moved


# ---------------------------------------------------------------------------------------------
# 1. prescribed joints
# ---------------------------------------------------------------------------------------------
def test_prescribed_joints_on_a_planar_arm_as_spatial_give_the_planar_run():
    """Bascetta's prototype with gravity in its plane: joint 1 prescribed along a quintic, joint
    2 under joint PD (the planar gains) with the rigid feedforward. The spatial loop (mass matrix
    and bias forces of the spatial engine, the free rows solved) and the planar one integrate the
    same ODE at rtol 1e-10 with the same method: tips may differ by the integration error
    (~1e-9 m; asserted 1e-8 m), the reported torques (the driven joint's constraint torque
    included) by as much relative to their size (asserted 1e-6)."""
    planar_model, spatial_model = _planar_and_spatial("bascetta_prototype", (0.0, -9.81))
    trajectory = JointTrajectory("quintic", np.zeros(2), np.radians([60.0, -45.0]), 1.0)
    planar_law = make_controller(planar_model, trajectory, "joint-pd")
    spatial_law = make_controller(spatial_model, trajectory, "joint-pd", kp=planar_law.Kp,
                                  kd=planar_law.Kd)
    tips, torques, moved = _compare(planar_model, spatial_model, trajectory, planar_law,
                                    spatial_law, prescribed=[0], t_end=1.5, dt_out=0.01,
                                    rtol=1e-10, method="dopri5")
    assert moved > 0.3 and tips < 1e-8 and torques < 1e-6


def test_prescribed_joints_on_the_spatial_arm_follow_the_reference_and_do_its_work():
    """spatial_waist (2 % damping, gravity), every joint prescribed on a 0.5 s quintic to
    (45, 30, -30) deg, no controller: the joints follow the reference exactly (the integrator
    integrates the reference acceleration: 1e-9 rad), and the constraint torques the run reports
    do the work the energy balance needs: the trapezoidal integral of tau . theta' over the output
    rows (dt 0.5 ms) equals E(t) - E(0) + D(t) from the engine's energies. The trapezoid's error
    is ~dt^2/12 x the power's second derivative x T, ~1e-5 of the energy moved (measured 6.5e-6,
    asserted 1e-4); a torque missing gravity, the rotors or the elastic reaction misses by
    percents."""
    model = _damped_waist()
    trajectory = JointTrajectory("quintic", np.zeros(3), TARGET, 0.5)
    run = simulate(model, trajectory, prescribed=[0, 1, 2], t_end=0.7, dt_out=5e-4, rtol=1e-8)
    assert run.status == "ok"
    reference = np.array([trajectory(t)[0] for t in run.t])
    assert np.max(np.abs(run.theta - reference)) < 1e-9
    power = np.sum(run.tau * run.v[:, :3], axis=1)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(run.t))])
    balance = run.total_energy - run.total_energy[0] + run.dissipated
    scale = np.max(np.abs(balance))
    assert scale > 1.0 and run.dissipated[-1] > 0.0
    assert np.max(np.abs(work - balance)) < 1e-4 * scale
    assert run.audit().max_percent / 100 < 1e-9       # the integrated W closes it (2.5e-11)


# ---------------------------------------------------------------------------------------------
# 2. a Python callback, SciPy's BDF
# ---------------------------------------------------------------------------------------------
def test_a_python_callback_on_a_planar_arm_as_spatial_gives_the_planar_run():
    """Bascetta's prototype (horizontal): a Python joint PD (the default planar gains) at 200 Hz with zero-order hold (the torque held
    between ticks), nothing else. Same ticks, same held torques, same ODE in between: tips within
    1e-8 m (rtol 1e-10), torques within 1e-6 relative."""
    planar_model, spatial_model = _planar_and_spatial("bascetta_prototype")
    trajectory = JointTrajectory("quintic", np.zeros(2), np.radians([40.0, 30.0]), 1.0)
    gains = make_controller(planar_model, trajectory, "joint-pd")

    def callback(t, q, v):
        theta_d, rate_d, _ = trajectory(t)
        return gains.Kp @ (theta_d - q[:2]) + gains.Kd @ (rate_d - v[:2])

    tips, torques, moved = _compare(planar_model, spatial_model, trajectory, None, None,
                                    callback=callback, control_rate=200.0, t_end=1.2,
                                    dt_out=0.01, rtol=1e-10, method="dopri5")
    assert moved > 0.2 and tips < 1e-8 and torques < 1e-6


def test_bdf_on_a_spatial_arm_follows_the_compiled_runs():
    """SciPy's BDF over the spatial loop: Damaren's arm as a spatial file under joint PD, against
    the planar simulator's tight Dormand-Prince run (rtol 1e-11) of the same arm. BDF at rtol
    1e-8 keeps the global error to ~1e-7 of the motion: measured 7.4e-8 m, asserted 1e-6 m."""
    planar_model, spatial_model = _planar_and_spatial("damaren1998")
    trajectory = JointTrajectory("quintic", np.zeros(2), np.radians([45.0, 45.0]), 1.0)
    planar_law = make_controller(planar_model, trajectory, "joint-pd")
    spatial_law = make_controller(spatial_model, trajectory, "joint-pd", kp=planar_law.Kp,
                                  kd=planar_law.Kd)
    options = dict(t_end=1.2, dt_out=0.02)
    tight = simulate(planar_model, trajectory, planar_law, rtol=1e-11, method="dopri5", **options)
    bdf = simulate(spatial_model, trajectory, spatial_law, rtol=1e-8, method="bdf", **options)
    assert bdf.status == "ok" and bdf.meta["method"] == "bdf"
    assert np.max(np.abs(tight.end_effector_xy - tight.end_effector_xy[0])) > 0.3
    assert np.max(np.abs(bdf.tip_xy[:, :, :2] - tight.tip_xy)) < 1e-6


# ---------------------------------------------------------------------------------------------
# 6. mu-tip on the 6-D pose
# ---------------------------------------------------------------------------------------------
def _pose_law(model, mu, trajectory, **options):
    return make_controller(model, trajectory, "mu-tip", mu=mu, task="pose", feedforward=False,
                           **options)


def test_pose_mu_tip_with_mu_zero_is_joint_rate_feedback():
    """With mu = 0 the pose output is the rigid arm's: at theta = theta_d (reference held) the
    torque is ``-J^T K_d J theta'`` whatever the links do, J (6, n) the rigid tip's velocity and
    angular velocity per joint rate. J here comes from the independent Lagrangian reference
    (forward-mode jets of its own kinematics), the torque from the compiled loop's z_j x r rows:
    they agree to round-off (measured 2.4e-16, asserted 1e-12 relative); an error in the
    rotation rows, their order or their sign breaks it."""
    from flexarm.sim.spatial_loop import spatial_loop_args, spatial_torques_along
    from reference.spatial_lagrange import SpatialLagrangianArm

    model = build_spatial_model(load_example("spatial_waist"))
    trajectory = JointTrajectory("quintic", TARGET, TARGET, 1.0)
    law = _pose_law(model, 0.0, trajectory)
    assert law.Kp.shape == (6, 6)
    rng = np.random.default_rng(3)
    q = np.concatenate([TARGET, 1e-3 * rng.standard_normal(model.nq - 3)])
    v = rng.standard_normal(model.nq)
    x = np.concatenate([q, v, [0.0, 0.0]])[None, :]
    torque = np.zeros((1, 3))
    spatial_torques_along(np.zeros(1), x, spatial_loop_args(model, law, trajectory), torque)
    J = SpatialLagrangianArm(model.spec).end_effector_jacobian(np.concatenate([TARGET, np.zeros(model.nq - 3)]))
    J = np.vstack([J[3:, :3], J[:3, :3]])
    expected = -J.T @ law.Kd @ J @ v[:3]
    assert np.max(np.abs(torque[0] - expected)) < 1e-12 * np.max(np.abs(expected))


def _no_gravity_waist():
    spec = load_example("spatial_waist")
    links = tuple(replace(link, damping_ratio=0.02) if link.modes else link for link in spec.links)
    return build_spatial_model(replace(spec, links=links, gravity=(0.0, 0.0, 0.0)))


def test_the_pose_loop_linearises_to_the_closed_loop_model_and_is_stable():
    """spatial_waist without gravity (2 % damping), held at (45, 30, -30) deg by the pose mu-tip
    (default gains, no feedforward). (a) Central differences of the compiled right-hand side
    about the rest point equal spatial_mu_tip_closed_loop's A, assembled from the engine's mass
    matrix, stiffness and task Jacobians (C_mu = [J, mu J_e] with the rotation rows): each
    block within 1e-9 of its largest entry (measured 2e-13: central differences at 1e-7 of the
    state scale, truncation ~1e-14 relative; the rotation error log(R R_d^T) must linearise to
    J_w dtheta + mu J_ew dq_e). (b) With mu = 0 the output is collocated, so the loop is a
    passive plant under a PD: every pole in the left half-plane (largest real part -1.41 1/s);
    the default mu's loop too (mu = 0.7 is not: +6.5 1/s, this arm's tip is far from a node of
    its modes, J_alpha > 1)."""
    from flexarm.control.spatial import default_spatial_mu, spatial_mu_tip_closed_loop
    from flexarm.sim.spatial_loop import spatial_loop_args, spatial_rhs

    model = _no_gravity_waist()
    nq = model.nq
    trajectory = JointTrajectory("quintic", TARGET, TARGET, 1.0)
    for mu in (0.0, 0.7):
        law = _pose_law(model, mu, trajectory)
        args = spatial_loop_args(model, law, trajectory)
        x0 = np.concatenate([TARGET, np.zeros(2 * nq - 3 + 2)])
        scale = np.concatenate([np.ones(3), np.full(nq - 3, 0.4), np.ones(3), np.full(nq - 3, 0.4)])
        A = np.zeros((2 * nq, 2 * nq))
        for k in range(2 * nq):
            h = 1e-7 * scale[k]
            f = [np.zeros(2 * nq + 2), np.zeros(2 * nq + 2)]
            for sign, out in zip((1.0, -1.0), f):
                x = x0.copy()
                x[k] += sign * h
                spatial_rhs(2.0, x, args, out)
            A[:, k] = (f[0][:2 * nq] - f[1][:2 * nq]) / (2 * h)
        linear = spatial_mu_tip_closed_loop(model, TARGET, law.Kp, law.Kd, mu)
        for rows in (slice(0, nq), slice(nq, 2 * nq)):
            for cols in (slice(0, nq), slice(nq, 2 * nq)):
                block = linear[rows, cols]
                assert np.max(np.abs(A[rows, cols] - block)) <= 1e-9 * max(np.max(np.abs(block)), 1.0)
        if mu == 0.0:
            assert np.max(np.linalg.eigvals(linear).real) < 0.0
    law = _pose_law(model, None, trajectory)
    mu, rule = default_spatial_mu(model, TARGET, law.Kp, law.Kd)
    assert "stable" not in rule and np.max(
        np.linalg.eigvals(spatial_mu_tip_closed_loop(model, TARGET, law.Kp, law.Kd, mu)).real) < 0.0


def test_a_pose_mu_tip_run_converges_on_the_spatial_arm():
    """spatial_waist under gravity (2 % damping), pose mu-tip with its default mu (0 here: the
    fastest-decaying linearised loop; the loop is unstable from mu = 0.2 up), default gains and
    the rigid feedforward (holding the flexible arm), 1 s quintic to (45, 30, -30) deg, 4 s:
    the arm comes to rest (joint rates below 1e-4 rad/s) in a static equilibrium, checked by
    statics independent of the run: the links in the static sag at the final joint angles
    (:func:`spatial_static_equilibrium`, 1e-7 m at the tips; measured 6e-9 m with mu = 0) and
    the torque the loop reports equal to the flexible arm's holding torque there (1e-4
    relative; measured 4e-6, what the ring-down leaves after 3 s); the joints near the
    target (the mu output sees part of the sag, so the PD settles a little off it); the energy
    audit closes to 1e-7 of the energy moved."""
    from flexarm.control.plan import plan_run
    from flexarm.control.spatial import spatial_holding_torques, spatial_static_equilibrium
    from flexarm.sim.spatial_simulate import spatial_tip_deflections

    model = _damped_waist()
    plan = plan_run(model, to=TARGET, duration=1.0, t_end=4.0, controller="mu-tip", task="pose",
                    dt_out=0.01)
    assert plan.controller.Kp.shape == (6, 6)
    run = simulate(model, plan.trajectory, plan.controller, **plan.settings)
    assert run.status == "ok"
    theta = run.theta[-1]
    assert np.max(np.abs(run.v[-1, :3])) < 1e-4
    sag = spatial_tip_deflections(model, spatial_static_equilibrium(model, theta))
    assert np.max(np.abs(run.tip_xy[-1] - run.tip_rigid_xy[-1] - sag)) < 1e-7
    holding = spatial_holding_torques(model, theta)[0]
    assert np.max(np.abs(run.tau[-1] - holding)) < 1e-4 * np.max(np.abs(holding))
    assert np.max(np.abs(theta - TARGET)) < np.radians(2.0)
    assert np.linalg.norm(run.tip_xy[-1, -1] - run.tip_xy[0, -1]) > 0.2
    assert run.audit().max_percent / 100 < 1e-7


def test_a_pose_mu_tip_run_diverges_where_its_linearised_loop_is_unstable():
    """The same arm and move with mu = 0.5: the linearised pose loop has a pole at +4.2 1/s
    (spatial_mu_tip_closed_loop_growth), and the nonlinear run leaves the model's range within
    the 4 s (the non-collocated output Damaren's mu < 1 is there to avoid)."""
    from flexarm.control.plan import plan_run
    from flexarm.control.spatial import spatial_mu_tip_closed_loop_growth

    model = _damped_waist()
    plan = plan_run(model, to=TARGET, duration=1.0, t_end=4.0, controller="mu-tip", task="pose",
                    mu=0.5, dt_out=0.01)
    growth = spatial_mu_tip_closed_loop_growth(model, TARGET, plan.controller.Kp,
                                               plan.controller.Kd, 0.5)
    assert growth > 1.0
    run = simulate(model, plan.trajectory, plan.controller, **plan.settings)
    assert run.status.startswith("diverged")


# ---------------------------------------------------------------------------------------------
# 4. a Cartesian target; 5. 3-D snapshots
# ---------------------------------------------------------------------------------------------
def test_to_xyz_moves_the_joints_to_where_the_rigid_tip_is_at_the_point():
    """plan_run(to_xyz=point): the target joint angles put the rigid end effector at the point
    to 1e-9 m (measured 1.6e-16 m), measured by the independent Lagrangian reference's
    kinematics (the point is that reference's tip at (60, 40, -70) deg; from zero the solver
    finds the other elbow, (60, -30, 70) deg)."""
    from flexarm.control.plan import plan_run
    from reference.spatial_lagrange import SpatialLagrangianArm

    model = build_spatial_model(load_example("spatial_waist"))
    reference = SpatialLagrangianArm(model.spec)
    zeros = np.zeros(model.nq - 3)
    point = reference.end_effector(np.concatenate([np.radians([60.0, 40.0, -70.0]), zeros]))[0]
    plan = plan_run(model, to_xyz=point, duration=1.0, controller="joint-pd")
    reached = reference.end_effector(np.concatenate([plan.trajectory.theta1, zeros]))[0]
    assert np.linalg.norm(reached - point) < 1e-9
    assert np.allclose(plan.trajectory.theta0, 0.0)


def test_to_xyz_errors_name_the_parameter_and_the_flag(capsys):
    import pytest

    from flexarm.cli.main import main
    from flexarm.control.plan import plan_run
    from flexarm.errors import OptionError

    model = build_spatial_model(load_example("spatial_waist"))
    with pytest.raises(OptionError, match="to_xyz"):
        plan_run(model, to_xyz=(5.0, 5.0, 5.0))
    with pytest.raises(OptionError, match="to_xyz"):
        plan_run(model, to_xy=(0.3, 0.3))
    with pytest.raises(OptionError, match="to_xyz"):
        plan_run(build_model(load_example("damaren1998")), to_xyz=(0.3, 0.3, 0.0))
    assert main(["simulate", "spatial_waist", "--to-xyz", "5,5,5"]) == 2
    assert "--to-xyz" in capsys.readouterr().err
    assert main(["simulate", "spatial_waist", "--to-xyz", "1,2"]) == 2
    assert main(["simulate", "spatial_waist", "--controller", "joint-pd", "--task", "pose"]) == 2
    assert "--task" in capsys.readouterr().err


def test_spatial_snapshots_draw_the_run_in_3d(tmp_path):
    """--snapshots on a spatial arm: a PNG of the deformed arm at 8 instants. The drawn centre
    lines (stations of the position pass) end at the run's link tips (along_the_run's), 1e-12."""
    from flexarm.cli.main import main
    from flexarm.sim.plot import _instants
    from flexarm.sim.spatial_plot import plot_spatial_snapshots

    png = tmp_path / "snap.png"
    assert main(["simulate", "spatial_waist", "--to", "20,10,-10deg", "--duration", "0.2",
                 "--t-end", "0.2", "--dt", "0.01", "--snapshots", str(png)]) == 0
    assert png.stat().st_size > 1000
    model = build_spatial_model(load_example("spatial_waist"))
    trajectory = JointTrajectory("quintic", np.zeros(3), np.radians([20.0, 10.0, -10.0]), 0.2)
    run = simulate(model, trajectory, make_controller(model, trajectory, "joint-pd"), t_end=0.2,
                   dt_out=0.01)
    fig = plot_spatial_snapshots(model, run)
    lines = [line for line in fig.axes[0].get_lines() if line.get_label() != "end-effector path"]
    ends = np.array([np.array(line.get_data_3d())[:, -1] for line in lines]).reshape(-1, 3, 3)
    assert np.max(np.abs(ends - run.tip_xy[_instants(run, 8)])) < 1e-12


# ---------------------------------------------------------------------------------------------
# 3. input shapers
# ---------------------------------------------------------------------------------------------
def test_a_shaper_from_the_spatial_modes_cuts_the_residual_vibration():
    """spatial_waist under gravity, rigid feedforward alone (the arm torque-driven, so its free
    modes are the ones that ring), 0.5 s quintic to (45, 30, -30) deg: shaping the reference
    with the first free mode at the target (6.316 Hz, from the spatial linearisation) leaves
    the tips far less vibration about their rest after the move (unshaped 8.7 mm, ZV 0.77 mm,
    ZVD 0.71 mm: what is left is the higher modes the one-mode shaper does not see). Asserted:
    unshaped above 5 mm, both shaped below 15 % of it."""
    from flexarm.control.plan import plan_run
    from flexarm.control.shaping import mode_frequencies
    from flexarm.sim.summary import residual_deflection

    model = build_spatial_model(load_example("spatial_waist"))
    frequencies = mode_frequencies(model, TARGET)[0]
    assert 6.0 < frequencies[0] < 6.6
    residual = {}
    for shaper in (None, "zv", "zvd"):
        plan = plan_run(model, to=TARGET, duration=0.5, t_end=1.5, controller="feedforward",
                        shaper=shaper, dt_out=2e-3)
        run = simulate(model, plan.trajectory, plan.controller, **plan.settings)
        assert run.status == "ok"
        residual[shaper] = residual_deflection(run, plan.rest)
    assert residual[None] > 5e-3
    assert residual["zv"] < 0.15 * residual[None] and residual["zvd"] < 0.15 * residual[None]
