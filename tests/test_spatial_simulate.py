"""`simulate` on spatial arms (issue 12): the compiled spatial closed loop against the planar
simulator, the energy audit, statics and the deflection criterion of issue 18."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from flexarm.arm.examples import load_example
from flexarm.arm.spec import BaseMotion
from flexarm.cli.main import main
from flexarm.control import make_controller
from flexarm.control.plan import plan_run
from flexarm.control.spatial import spatial_holding_torques, spatial_static_equilibrium
from flexarm.engine.model import build_model
from flexarm.engine.spatial_dynamics import (make_spatial_data, spatial_tip_jacobian,
                                             spatial_tip_pose)
from flexarm.engine.spatial_model import build_spatial_model
from flexarm.errors import OptionError
from flexarm.sim.simulate import simulate
from flexarm.sim.spatial_loop import rigid_tip
from flexarm.sim.summary import SMALL_DEFLECTION_LIMIT, link_deflection_ratios
from flexarm.sim.trajectory import JointTrajectory
from spatial_arms import random_spatial_arm, random_state

TARGET = np.radians([45.0, 30.0, -30.0])


def _damped_waist(ratio: float = 0.02):
    """The bundled spatial arm with modal damping on its flexible links (so D is exercised)."""
    spec = load_example("spatial_waist")
    links = tuple(replace(link, damping_ratio=ratio) if link.modes else link for link in spec.links)
    return build_spatial_model(replace(spec, links=links))


@pytest.mark.parametrize("prismatic, base", [((), None), ((1,), None), ((0, 2), (1, 1, 1)),
                                             ((), (2, 1, 0))])
def test_the_rigid_tip_and_its_jacobian_are_the_engines(prismatic, base):
    """rigid_tip's analytic columns (revolute: z_j x (p - p_j) and z_j; prismatic: z_j and 0)
    against the engine's tip pose and its velocity-pass Jacobian (two independent
    constructions), at q_e = 0 on random 3-joint arms with slides and a flexible base (packed
    last: the end effector is the chain's last row, not the last packed one)."""
    model = build_spatial_model(random_spatial_arm(3, (2, 1, 1), seed=4, prismatic=prismatic,
                                                   base=base))
    data = make_spatial_data(model)
    q = np.zeros(model.nq)
    q[:3] = [0.4, -0.7, 1.1]
    position, J = np.zeros(3), np.zeros((6, 3))
    rigid_tip(model.arrays, data.work, q, 3, position, J)
    engine = spatial_tip_jacobian(model, data, q)
    assert np.max(np.abs(position - spatial_tip_pose(model, data, q)[0])) < 1e-14
    assert np.max(np.abs(J[:3] - engine[3:, :3])) < 1e-13
    assert np.max(np.abs(J[3:] - engine[:3, :3])) < 1e-13


def test_energy_audit_closes_under_joint_pd_on_the_spatial_arm():
    """spatial_waist (damped links, gravity), default joint PD with the rigid feedforward on a
    0.5 s quintic to (45, 30, -30) deg: E(t) - E(0) = W - D, W and D integrated with the state.
    The audit error is an integration error, of the order of rtol (1e-6 per step) times the
    energy exchanged; asserted below rtol / 10 of the peak (measured 2.5e-10, undamped)."""
    model = _damped_waist()
    plan = plan_run(model, to=TARGET, duration=0.5, t_end=0.5, controller="joint-pd")
    result = simulate(model, plan.trajectory, plan.controller, **plan.settings)
    assert result.status == "ok"
    audit = result.audit()
    assert audit.max_percent / 100 < 1e-7
    assert result.dissipated[-1] > 1e-6 * audit.peak_energy      # damping does take energy
    assert result.tip_xy.shape == (result.t.size, 3, 3)


def test_free_motion_of_a_spatial_arm_conserves_energy():
    """No torque, no damping, soft random 3-joint arm with rotors (as the engine's 10 s test):
    the total energy stays within 1e-9 of the peak kinetic energy over 2 s at rtol 1e-11
    (the integration error of Dormand-Prince there is ~1e-11 of the state)."""
    model = build_spatial_model(random_spatial_arm(3, (2, 2, 1), seed=21, stiffness=0.01))
    q0, v0, _ = random_state(model.nq, 11, scale=0.05)
    v0[:3] *= 0.5
    # the soft arm sags past the small-deflection range under its own 3-D gravity: the check
    # is the model's own conservation law, so the divergence guard is off
    result = simulate(model, t_end=2.0, dt_out=0.01, q0=q0, v0=v0, rtol=1e-11, method="dopri5",
                      max_deflection=None)
    assert result.status == "ok"
    drift = np.max(np.abs(result.total_energy - result.total_energy[0])) / np.max(result.kinetic)
    assert drift < 1e-9
    assert np.all(result.work == 0.0) and np.all(result.dissipated == 0.0)


def _planar_and_spatial(name: str, gravity=None):
    spec = load_example(name)
    spec = spec if gravity is None else replace(spec, gravity=gravity)
    return build_model(spec), build_spatial_model(spec)


def _tip_difference(planar_model, spatial_model, trajectory, planar_law, spatial_law, t_end):
    options = dict(t_end=t_end, dt_out=0.01, rtol=1e-10, method="dopri5")
    planar = simulate(planar_model, trajectory, planar_law, **options)
    spatial = simulate(spatial_model, trajectory, spatial_law, **options)
    assert planar.status == spatial.status == "ok"
    assert np.max(np.abs(spatial.tip_xy[:, :, 2])) < 1e-12          # it stays in its plane
    moved = np.max(np.abs(planar.end_effector_xy - planar.end_effector_xy[0]))
    return np.max(np.abs(spatial.tip_xy[:, :, :2] - planar.tip_xy)), moved, planar, spatial


def test_a_planar_arm_as_spatial_follows_the_planar_run_under_joint_pd():
    """Bascetta's prototype with gravity in its plane, written as a spatial arm: joint PD with
    gravity compensation and the rigid feedforward (the planar rigid model against the rigid
    spatial model), 1 s quintic. Both integrate the same ODE (the engines agree to 1e-12) with
    the same method at rtol 1e-10, so the tips may differ by the integration error, ~1e-9 m."""
    planar_model, spatial_model = _planar_and_spatial("bascetta_prototype", (0.0, -9.81))
    trajectory = JointTrajectory("quintic", np.zeros(2), np.radians([60.0, -45.0]), 1.0)
    planar_law = make_controller(planar_model, trajectory, "joint-pd", gravity_compensation=True)
    Kp, Kd = planar_law.Kp, planar_law.Kd
    spatial_law = make_controller(spatial_model, trajectory, "joint-pd", kp=Kp, kd=Kd,
                                  gravity_compensation=True)
    difference, moved, planar, spatial = _tip_difference(planar_model, spatial_model, trajectory,
                                                         planar_law, spatial_law, 1.5)
    assert moved > 0.3 and difference < 1e-8
    assert np.max(np.abs(spatial.tau - planar.tau)) < 1e-6 * np.max(np.abs(planar.tau))


def test_a_planar_arm_as_spatial_follows_the_planar_run_under_mu_tip():
    """Damaren's arm (horizontal), mu-tip PD with mu = 0.96 and the planar default gains (the
    3-D law with a zero z gain: the tip never leaves the plane), rigid feedforward, 1 s cycloid."""
    planar_model, spatial_model = _planar_and_spatial("damaren1998")
    trajectory = JointTrajectory("cycloidal", np.zeros(2), np.radians([45.0, 45.0]), 1.0)
    planar_law = make_controller(planar_model, trajectory, "mu-tip", mu=0.96)
    Kp, Kd = (np.pad(k, ((0, 1), (0, 1))) for k in (planar_law.Kp, planar_law.Kd))
    spatial_law = make_controller(spatial_model, trajectory, "mu-tip", mu=0.96, kp=Kp, kd=Kd)
    difference, moved, *_ = _tip_difference(planar_model, spatial_model, trajectory, planar_law,
                                            spatial_law, 1.0)
    assert moved > 0.3 and difference < 1e-8


def test_the_spatial_mu_tip_default_gains_are_the_planar_ones_on_a_planar_arm():
    """The planar rule (Kp = (4 rad/s)^2 M_rhorho, Kd = 8 rad/s M_rhorho) on the 3-D tip: the
    pseudo-inverse task inertia has the planar 2 x 2 block and nothing out of the plane."""
    planar_model, spatial_model = _planar_and_spatial("damaren1998")
    trajectory = JointTrajectory("cycloidal", np.zeros(2), np.radians([45.0, 90.0]), 1.0)
    planar_law = make_controller(planar_model, trajectory, "mu-tip", mu=0.96)
    spatial_law = make_controller(spatial_model, trajectory, "mu-tip", mu=0.96)
    scale = np.max(np.abs(planar_law.Kp))
    assert np.max(np.abs(spatial_law.Kp[:2, :2] - planar_law.Kp)) < 1e-9 * scale
    assert np.max(np.abs(spatial_law.Kp[2])) < 1e-9 * scale


def test_joint_pd_with_gravity_compensation_holds_the_spatial_arm_at_its_static_offset():
    """spatial_waist under gravity, plain joint PD (no feedforward) plus the undeformed arm's
    gravity torque, 1 s quintic to (45, 30, -30) deg, 4 s run, damped links (2 %). At rest the
    PD must supply what the sag adds to the gravity torque: theta_d - theta = Kp^-1 (g_flexible
    - g_rigid) (statics, independent of the run), 6.3e-4 rad here. The joints must end within
    2e-5 rad of it (a thirtieth of the offset, so a run that ignored the sag fails; measured
    4.7e-7 rad, what the ring-down of the damped modes leaves after 3 s) and the tip within
    2e-5 m of the static equilibrium's at those angles (measured 4e-7 m)."""
    model = _damped_waist()
    plan = plan_run(model, to=TARGET, duration=1.0, t_end=4.0, controller="joint-pd",
                    gravity_compensation=True, rigid_feedforward=False, start_state="equilibrium",
                    dt_out=0.01)
    result = simulate(model, plan.trajectory, plan.controller, **plan.settings)
    assert result.status == "ok"
    flexible, rigid = spatial_holding_torques(model, TARGET)
    theta_rest = TARGET - np.linalg.solve(plan.controller.Kp, flexible - rigid)
    assert np.max(np.abs(TARGET - theta_rest)) > 5e-4
    assert np.max(np.abs(result.theta[-1] - theta_rest)) < 2e-5
    at_rest = spatial_static_equilibrium(model, theta_rest)
    tip_rest = spatial_tip_pose(model, make_spatial_data(model), at_rest)[0]
    assert np.linalg.norm(result.tip_xy[-1, -1] - tip_rest) < 2e-5
    assert np.linalg.norm(result.tip_xy[-1, -1] - result.tip_xy[0, -1]) > 0.2   # it moved


def test_default_joint_pd_keeps_the_spatial_arm_in_the_small_deflection_range():
    """Issue 18's criterion on the bundled spatial arm: default joint PD (and the rigid
    feedforward) on a 45 deg quintic of every joint in 5 s: each link's largest tip deflection
    across its own axis stays below 20 % of its length (measured 2.5 % on link 2, 0.15 % on
    link 3: the move is slow beside the 6.3 Hz first mode)."""
    model = build_spatial_model(load_example("spatial_waist"))
    plan = plan_run(model, to=np.radians([45.0, 45.0, 45.0]), duration=5.0, t_end=5.0,
                    controller="joint-pd", dt_out=0.01)
    result = simulate(model, plan.trajectory, plan.controller, **plan.settings)
    assert result.status == "ok"
    assert max(link_deflection_ratios(model, result)) < SMALL_DEFLECTION_LIMIT


def test_flexarm_simulate_runs_a_spatial_arm(tmp_path, capsys):
    """The CLI: text and JSON summaries with a 3-D tip, the CSV with z_ee, a GIF, the run
    figure and the HDF5 file (which loads back with its 3-D tips)."""
    from flexarm.sim.results import load_result

    gif, csv, png, h5 = (tmp_path / name for name in ("waist.gif", "waist.csv", "run.png", "run.h5"))
    args = ["simulate", "spatial_waist", "--to", "20,10,-10deg", "--duration", "0.2",
            "--t-end", "0.2", "--dt", "0.01", "--controller", "mu-tip"]
    assert main(args + ["--json", "--animate", str(gif), "--csv", str(csv), "--plot", str(png),
                        "--out", str(h5)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "ok" and len(summary["final_tip_xy_m"]) == 3
    assert len(summary["gains"]["Kp"]) == 3 and 0.0 <= summary["gains"]["mu"] <= 1.0
    assert gif.stat().st_size > 1000
    assert open(csv).read().splitlines()[1].endswith("x_ee,y_ee,z_ee")
    assert png.stat().st_size > 1000
    loaded = load_result(str(h5))
    assert loaded.tip_xy.shape[1:] == (3, 3)
    assert loaded.end_effector_xy[-1].tolist() == summary["final_tip_xy_m"]
    assert main(args) == 0
    assert "final_tip_xy_m" in capsys.readouterr().out


def test_spatial_runs_refuse_what_they_cannot_do_yet():
    model = build_spatial_model(load_example("spatial_waist"))
    with pytest.raises(OptionError, match="base_motion"):
        simulate(model, base_motion=BaseMotion())
    with pytest.raises(OptionError, match="engine"):
        simulate(model, engine="generated")
    with pytest.raises(OptionError, match="prescribed"):
        simulate(model, prescribed=[3])
    with pytest.raises(OptionError, match="shaper"):
        plan_run(model, to=TARGET, shaper="zz")
    assert main(["simulate", "spatial_waist", "--engine", "generated"]) == 2


def test_the_rigid_feedforward_alone_drives_the_rigid_spatial_arm_along_the_reference():
    """On the rigid spatial arm (no bending, no torsion) the feedforward controller's torque is
    the exact inverse dynamics of the reference (spatial RNEA), and the forward dynamics that
    integrates it is the articulated-body recursion, a different algorithm: open loop, the joints
    must follow the quintic to (45, 30, -30) deg in 1 s to the integration error (rtol 1e-10:
    asserted 1e-7 rad; any missing torque term, gravity, rotor or Coriolis, drifts by degrees)."""
    from flexarm.control.spatial import rigid_spatial_model

    model = rigid_spatial_model(build_spatial_model(load_example("spatial_waist")))
    trajectory = JointTrajectory("quintic", np.zeros(3), TARGET, 1.0)
    law = make_controller(model, trajectory, "feedforward")
    result = simulate(model, trajectory, law, t_end=1.2, dt_out=0.01, rtol=1e-10,
                      method="dopri5")
    reference = np.array([trajectory(t)[0] for t in result.t])
    assert result.status == "ok" and law.feedforward_kind == "rigid-inverse-dynamics"
    assert np.max(np.abs(result.theta - reference)) < 1e-7
