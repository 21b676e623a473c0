"""A prescribed base motion (issue 11): the arm on a vehicle. The base frame's translation and
rotation enter the recursions at their root; the engine is held to the independent Lagrangian
reference extended with three base coordinates (reference.lagrange), to Galilean invariance,
to the equivalence of a uniformly accelerated base with changed gravity, and to the energy
balance with the work of the ground (docs/dynamics.md section 13)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from reference.lagrange import LagrangianArm
from test_chains import CONFIGS, random_state, rel
from flexarm.arm.spec import BaseMotion, MotionChannel, dump_arm, loads_arm
from flexarm.errors import ArmFileError
from flexarm.engine import dynamics
from flexarm.engine.base_motion import BaseState, base_state
from flexarm.engine.model import build_model, make_data

TOL = 1e-10   # both sides exact to round-off (as tests/test_chains.py: the reference's Gauss
              # rules integrate the mode products to ~1e-14)


def random_base(rng) -> BaseState:
    """A base frame somewhere, moving and turning, accelerating: every term of docs/dynamics.md section 13 on."""
    return BaseState(rng.uniform(-2, 2, 3), rng.normal(size=3) * (1.0, 1.0, 2.0),
                     rng.normal(size=3) * (3.0, 3.0, 5.0))


@pytest.fixture(scope="module", params=range(len(CONFIGS)))
def pair(request):
    spec, st, mm = CONFIGS[request.param]
    model = build_model(spec, geometric_stiffening=st, motor_model=mm)
    return LagrangianArm(spec, geometric_stiffening=st, motor_model=mm), model, make_data(model)


def test_moving_base_dynamics_agree_with_the_extended_lagrangian(pair):
    """Inverse dynamics, forward dynamics, the base's wrench and the energies on a base that
    translates and rotates with random rates and accelerations, 1-4 links, 0-6 modes, revolute
    and prismatic joints, flexible bases, both motor models (the CONFIGS of test_chains)."""
    ref, model, data = pair
    rng = np.random.default_rng(11)
    for _ in range(3):
        q, v, a = random_state(rng, model.spec)
        base = random_base(rng)
        tau = rng.normal(size=model.n_links)
        assert rel(dynamics.rnea(model, data, q, v, a, base=base), ref.inverse_dynamics(q, v, a, base)) < TOL
        assert rel(dynamics.forward_dynamics(model, data, q, v, tau, base=base),
                   ref.forward_dynamics(q, v, tau, base=base)) < TOL
        mine = dynamics.energy(model, data, q, v, base=base)
        theirs = ref.energy(q, v, base)
        assert abs(mine.kinetic - theirs.kinetic) < TOL * max(theirs.kinetic, 1e-12)
        assert abs(mine.gravitational - theirs.gravitational) < TOL * (abs(theirs.gravitational) + theirs.kinetic)
        # the ground's power: the reference's wrench on the base coordinates times their rates
        wrench = ref.base_wrench(q, v, a, base)
        expected = float(wrench @ base.velocity)
        got = dynamics.ground_power(model, data, q, v, a, base)
        assert abs(got - expected) < TOL * np.linalg.norm(wrench) * np.linalg.norm(base.velocity)


def test_the_base_terms_have_teeth(pair):
    """The reference with a fixed base differs from the engine with a moving one by far more
    than TOL (so the comparison above is not passing trivially; the stiff elastic rows K q
    dominate the norm, hence 1e3 x TOL, not O(1))."""
    ref, model, data = pair
    rng = np.random.default_rng(12)
    q, v, a = random_state(rng, model.spec)
    base = random_base(rng)
    assert rel(dynamics.rnea(model, data, q, v, a, base=base), ref.inverse_dynamics(q, v, a)) > 1e3 * TOL


def test_galilean_invariance_and_uniform_acceleration():
    """A base at any place moving at constant velocity gives exactly the fixed-base dynamics;
    a base at constant acceleration A gives the fixed base with gravity g - A (Einstein's
    elevator); a turned base gives the fixed base with gravity turned the other way."""
    spec, st, mm = CONFIGS[5]
    spec = replace(spec, gravity=(0.3, -9.81))
    model = build_model(spec, st, mm)
    data = make_data(model)
    rng = np.random.default_rng(13)
    q, v, a = random_state(rng, spec)
    tau = rng.normal(size=model.n_links)
    fixed = dynamics.forward_dynamics(model, data, q, v, tau)
    drifting = BaseState(np.array([3.0, -1.0, 0.0]), np.array([2.5, 1.5, 0.0]), np.zeros(3))
    np.testing.assert_array_equal(dynamics.forward_dynamics(model, data, q, v, tau, base=drifting), fixed)
    A = np.array([1.7, -4.0])
    lifted = build_model(replace(spec, gravity=tuple(np.array(spec.gravity) - A)), st, mm)
    accelerating = BaseState(np.zeros(3), np.zeros(3), np.array([*A, 0.0]))
    np.testing.assert_allclose(dynamics.forward_dynamics(model, data, q, v, tau, base=accelerating),
                               dynamics.forward_dynamics(lifted, make_data(lifted), q, v, tau),
                               rtol=0, atol=1e-12 * np.abs(fixed).max())
    turn = 0.7
    c, s = np.cos(turn), np.sin(turn)
    g_base = np.array([[c, s], [-s, c]]) @ np.array(spec.gravity)
    turned = build_model(replace(spec, gravity=tuple(g_base)), st, mm)
    np.testing.assert_allclose(
        dynamics.forward_dynamics(model, data, q, v, tau, base=BaseState(np.array([0, 0, turn]), np.zeros(3), np.zeros(3))),
        dynamics.forward_dynamics(turned, make_data(turned), q, v, tau),
        rtol=0, atol=1e-11 * np.abs(fixed).max())


def test_profiles_evaluate_to_their_formulas():
    """Each channel's value, rate and acceleration against the closed forms (and the spline
    table against its own points and a finite difference)."""
    motion = BaseMotion(x=MotionChannel(start=0.5, velocity=2.0, acceleration=-0.6),
                        y=MotionChannel(amplitude=0.1, frequency=1.5, phase=0.3),
                        angle=MotionChannel(times=(0.0, 1.0, 2.5), values=(0.0, 0.4, -0.2)))
    t = 0.8
    state = base_state(motion, t)
    w = 2 * np.pi * 1.5
    np.testing.assert_allclose(state.position[:2], [0.5 + 2.0 * t - 0.3 * t * t, 0.1 * np.sin(w * t + 0.3)], rtol=1e-15)
    np.testing.assert_allclose(state.velocity[:2], [2.0 - 0.6 * t, 0.1 * w * np.cos(w * t + 0.3)], rtol=1e-14)
    np.testing.assert_allclose(state.acceleration[:2], [-0.6, -0.1 * w * w * np.sin(w * t + 0.3)], rtol=1e-14)
    for t_knot, value in ((0.0, 0.0), (1.0, 0.4), (2.5, -0.2), (3.0, -0.2)):
        assert abs(base_state(motion, t_knot).position[2] - value) < 1e-14
    for t_end in (0.0, 2.5):    # clamped: the table starts and ends at rest
        assert abs(base_state(motion, t_end).velocity[2]) < 1e-13
    h = 1e-5
    for which, part in ((0, "position"), (1, "velocity")):
        plus = getattr(base_state(motion, 1.7 + h), part)[2]
        minus = getattr(base_state(motion, 1.7 - h), part)[2]
        derivative = (base_state(motion, 1.7).velocity if which == 0 else base_state(motion, 1.7).acceleration)[2]
        assert abs((plus - minus) / (2 * h) - derivative) < 1e-8


def test_base_motion_table_round_trips_and_names_mistakes():
    text = """
[[link]]
length = 1.0
EI = 10.0
mass = 1.0

[base.motion.x]
velocity = 1.5
[base.motion.angle]
amplitude = 0.2
frequency = 0.5
"""
    spec = loads_arm(text)
    assert spec.base is None
    assert spec.base_motion == BaseMotion(x=MotionChannel(velocity=1.5),
                                          angle=MotionChannel(amplitude=0.2, frequency=0.5))
    assert loads_arm(dump_arm(spec)) == spec
    tabled = loads_arm(text + "[base.motion.y]\ntimes = [0.0, 1.0]\nvalues = [0.0, 0.3]\n")
    assert tabled.base_motion.y.values == (0.0, 0.3)
    assert loads_arm(dump_arm(tabled)) == tabled
    mast = loads_arm(text.replace("[base.motion.x]", "[base]\nlength = 0.5\nEI = 100.0\nmass = 1.0\n"
                                  "[base.motion.x]"))
    assert mast.base is not None and mast.base.length == 0.5 and mast.base_motion.x.velocity == 1.5
    assert loads_arm(dump_arm(mast)) == mast
    for bad, where in ((text + "[base.motion.z]\nvelocity = 1.0\n", "base.motion.z"),
                       (text.replace("velocity = 1.5", "speed = 1.5"), "base.motion.x.speed"),
                       (text.replace("frequency = 0.5", "frequency = -0.5"), "base.motion.angle.frequency"),
                       (text + "[base.motion.y]\ntimes = [0.0, 0.0]\nvalues = [0.0, 0.3]\n", "base.motion.y.times"),
                       (text + "[base.motion.y]\ntimes = [0.0, 1.0]\nvalues = [0.3]\n", "base.motion.y.values"),
                       (text + "[base.motion.y]\ntimes = [0.0, 1.0]\nvalues = [0.0, 0.3]\nvelocity = 1.0\n",
                        "base.motion.y.velocity")):
        with pytest.raises(ArmFileError) as info:
            loads_arm(bad)
        message = str(info.value)
        assert where in message and "\n" not in message


# ---------------------------------------------------------------------------------------------
# simulation on a moving base
# ---------------------------------------------------------------------------------------------
VEHICLE = BaseMotion(x=MotionChannel(velocity=0.3, acceleration=0.5),
                     y=MotionChannel(amplitude=0.02, frequency=2.0),
                     angle=MotionChannel(times=(0.0, 0.5, 1.0), values=(0.0, 0.3, 0.1)))


def _bascetta():
    from flexarm.arm.examples import load_example
    return build_model(replace(load_example("bascetta_prototype"), gravity=(0.0, -9.81)))


def test_energy_balance_closes_with_the_work_of_the_ground():
    """E(t) - E(0) = W - D on a base that accelerates, shakes and turns, with a joint PD
    controller doing work too: W integrates tau . theta' plus the ground's power. Measured
    1.3e-10 of the energy scale at rtol 1e-11 (the integrator's drift); 1e-9 leaves margin. The
    ground's share is large (without it the balance misses by ~1 J), so the check has teeth."""
    from flexarm.control import make_controller
    from flexarm.sim.simulate import simulate
    from flexarm.sim.trajectory import JointTrajectory
    model = _bascetta()
    move = JointTrajectory("quintic", np.zeros(2), np.array([0.5, -0.4]), 0.8)
    controller = make_controller(model, move, "joint-pd")
    run = simulate(model, move, controller, t_end=1.5, dt_out=0.01, rtol=1e-11, atol=1e-13,
                   base_motion=VEHICLE)
    assert run.status == "ok"
    E = run.kinetic + run.elastic + run.gravitational
    scale = np.abs(E).max() + np.abs(run.work).max()
    assert np.abs(E - E[0] - (run.work - run.dissipated)).max() < 1e-9 * scale
    joint_work = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(run.t) * (
        (run.tau * run.v[:, :2])[1:] + (run.tau * run.v[:, :2])[:-1]).sum(axis=1))])
    assert np.abs(run.work - joint_work).max() > 0.1 * scale   # the ground did real work
    # joint 1 driven exactly along the reference (the prescribed-joint route of the dynamics:
    # mass matrix and bias on the moving base); its torque's work is in W as well
    driven = simulate(model, move, controller, t_end=1.5, dt_out=0.01, rtol=1e-11, atol=1e-13,
                      base_motion=VEHICLE, prescribed=[0])
    assert driven.status == "ok"
    np.testing.assert_allclose(driven.q[:, 0], [move(t)[0][0] for t in driven.t], atol=1e-9)
    E = driven.kinetic + driven.elastic + driven.gravitational
    scale = np.abs(E).max() + np.abs(driven.work).max()
    assert np.abs(E - E[0] - (driven.work - driven.dissipated)).max() < 1e-9 * scale


def test_a_drifting_base_moves_the_arm_along_and_nothing_else():
    """Galilean invariance in the closed loop: on a base at constant velocity the joint and
    elastic motion equals the fixed base's (to the integrators' tolerance: the step sizes differ
    through the work integral), and the world tips are the fixed-base tips carried along."""
    from flexarm.sim.simulate import simulate
    model = _bascetta()
    drift = BaseMotion(x=MotionChannel(start=1.0, velocity=2.0), y=MotionChannel(velocity=-0.5))
    q0 = np.zeros(model.nq)
    q0[:2] = (0.3, 0.5)
    still = simulate(model, t_end=0.5, dt_out=0.01, q0=q0, rtol=1e-11, atol=1e-13)
    moving = simulate(model, t_end=0.5, dt_out=0.01, q0=q0, rtol=1e-11, atol=1e-13, base_motion=drift)
    np.testing.assert_allclose(moving.q, still.q, rtol=0, atol=1e-8 * np.abs(still.q).max())
    carried = still.tip_xy + np.stack([1.0 + 2.0 * still.t, -0.5 * still.t], axis=1)[:, None, :]
    np.testing.assert_allclose(moving.tip_xy, carried, rtol=0, atol=1e-8)


def test_a_uniformly_accelerated_base_is_changed_gravity_in_the_closed_loop():
    from flexarm.sim.simulate import simulate
    model = _bascetta()
    A = np.array([2.0, 3.0])
    lifted = build_model(replace(model.spec, gravity=tuple(np.array(model.spec.gravity) - A)))
    pushed = simulate(model, t_end=0.5, dt_out=0.01, rtol=1e-11, atol=1e-13,
                      base_motion=BaseMotion(x=MotionChannel(acceleration=A[0]),
                                             y=MotionChannel(acceleration=A[1])))
    heavier = simulate(lifted, t_end=0.5, dt_out=0.01, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(pushed.q, heavier.q, rtol=0, atol=1e-8 * np.abs(heavier.q).max())


def test_simulate_reads_the_arm_files_base_motion_and_refuses_the_generated_engine():
    from flexarm.errors import OptionError
    from flexarm.sim.simulate import simulate
    model = _bascetta()
    on_vehicle = build_model(replace(model.spec, base_motion=VEHICLE))
    from_file = simulate(on_vehicle, t_end=0.2, dt_out=0.01)
    from_argument = simulate(model, t_end=0.2, dt_out=0.01, base_motion=VEHICLE)
    np.testing.assert_array_equal(from_file.q, from_argument.q)
    assert "[base.motion.x]" in from_file.meta["arm_file"]
    with pytest.raises(OptionError, match="engine"):
        simulate(on_vehicle, t_end=0.2, engine="generated")
    with pytest.raises(OptionError, match="base_motion"):
        simulate(model, t_end=0.2, base_motion={"x": {"velocity": 1.0}})


def test_the_cli_picks_the_base_motion_up_from_the_arm_file(tmp_path):
    """flexarm simulate on a rigid pendulum whose base accelerates upwards at 2 m/s^2 in a
    horizontal plane swings like the same pendulum under gravity (0, -2) on a fixed base; the
    energy audit, with the ground's work, closes; the default joint PD's rigid feedforward
    knows the base's motion and holds the link as it holds it under gravity."""
    import json
    from test_cli import run_ok
    from test_cli_run import RIGID_LINK
    (tmp_path / "lift.toml").write_text(RIGID_LINK + "\n[base.motion.y]\nacceleration = 2.0\n")
    (tmp_path / "heavy.toml").write_text("gravity = [0.0, -2.0]\n" + RIGID_LINK)
    argv = ("--t-end", "1.0", "--json", "--rtol", "1e-11", "--controller", "none")
    lifted = json.loads(run_ok("simulate", str(tmp_path / "lift.toml"), *argv))
    heavy = json.loads(run_ok("simulate", str(tmp_path / "heavy.toml"), *argv))
    assert lifted["final_joint_coordinates"][0] == pytest.approx(heavy["final_joint_coordinates"][0], abs=1e-9)
    assert heavy["final_joint_coordinates"][0] < -0.1          # it did swing
    assert lifted["final_tip_xy_m"][1] == pytest.approx(heavy["final_tip_xy_m"][1] + 0.5 * 2.0 * 1.0 ** 2, abs=1e-9)
    assert lifted["energy_error_max_percent"] < 1e-6
    held = json.loads(run_ok("simulate", str(tmp_path / "lift.toml"), *argv[:-2]))
    assert abs(held["final_joint_coordinates"][0]) < 1e-9


def test_world_tips_include_the_base_pose(pair):
    """Tip positions on a placed and turned base against the reference's own chain started at
    the base pose (reference.lagrange builds it from (X, Y, Phi)); the closed loop's compiled
    transform (base_to_world, positions and velocities) against the same, velocities through
    the reference's jets."""
    from reference.lagrange import seed_jet
    from flexarm.engine.base_motion import base_to_world
    from flexarm.engine.kinematics import end_effector, tip_positions
    from flexarm.engine.layout import BASE_STATE_SIZE
    from flexarm.engine.tips import link_tips
    ref, model, data = pair
    rng = np.random.default_rng(14)
    q, v, _ = random_state(rng, model.spec)
    base = random_base(rng)
    ext = seed_jet(np.concatenate([base.position, q]), np.concatenate([base.velocity, v]), 0, 0)
    frames = ref._frames(ext[3:], root=(ext[0], ext[1], ext[2]))[2]
    expected = np.array([[float(f[3].val), float(f[4].val)] for f in frames])
    rates = np.array([[float(f[3].d1[-1]), float(f[4].d1[-1])] for f in frames])
    scale = 1.0 + np.abs(expected).max()
    np.testing.assert_allclose(tip_positions(model, q, base=base), expected, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(end_effector(model, q, base=base), expected[-1], rtol=0, atol=1e-13 * scale)
    tips = np.zeros((model.n_links, 4))
    link_tips(*model.kernel_args[:3], q, v, True, tips)
    base_to_world(base.packed()[:BASE_STATE_SIZE], tips)
    np.testing.assert_allclose(tips[:, :2], expected, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(tips[:, 2:], rates, rtol=0, atol=1e-12 * (1.0 + np.abs(rates).max()))


def test_snapshots_draw_the_arm_on_the_moving_base():
    """The snapshot figure of a run on a moving base: every drawn arm ends at the run's world
    end-effector position of its row (the drawing and the trace agree)."""
    from flexarm.engine.kinematics import chain_polylines
    from flexarm.sim.plot import _instants, plot_snapshots
    from flexarm.sim.simulate import simulate
    model = _bascetta()
    run = simulate(model, t_end=0.5, dt_out=0.01, base_motion=VEHICLE)
    fig = plot_snapshots(run, lambda q: chain_polylines(model, q), count=4)
    drawn = [line.get_xydata() for line in fig.axes[0].lines[:-1]]   # the last is the trace
    per_row = len(chain_polylines(model, run.q[0]))
    ends = np.array([lines[-1] for lines in drawn[per_row - 1::per_row]])
    rows = _instants(run, 4)            # the rows the figure draws
    np.testing.assert_allclose(ends, run.end_effector_xy[rows], atol=1e-9)
    assert np.ptp(ends[:, 0]) > 0.05    # the base did carry the arm along
