"""Time simulation: conservation laws, the energy audit, convergence, geometric stiffening."""

import numpy as np
import pytest

from flexarm.control import joint_pd_gains
from flexarm.errors import OptionError
from flexarm.arm.examples import load_example
from flexarm.engine.model import build_model
from flexarm.sim.results import export_csv, load_result, save_result
from flexarm.sim.simulate import Controller, simulate
from flexarm.arm.spec import loads_arm
from flexarm.sim.trajectory import JointTrajectory

# Kane, Ryan & Banerjee's spin-up beam (REFERENCES.md): l = 10 m, EI = 1.4e4 N m^2, rho A = 1.2
SPIN_UP_BEAM = """
name = "spin-up beam"
[[link]]
length = 10.0
EI = 1.4e4
mass = 12.0
modes = 3
"""


@pytest.fixture(scope="module")
def damaren():
    return build_model(load_example("damaren1998"))


def _deflected_start(model):
    q0 = np.zeros(model.nq)
    q0[model.n_links:] = 0.01 * (-1.0) ** np.arange(model.nq - model.n_links)
    v0 = np.zeros(model.nq)
    v0[0] = 0.5
    return q0, v0


def test_free_vibration_conserves_energy_over_ten_seconds(damaren):
    # no gravity, damping or torque: E(t) = E(0); DP5's drift grows with the step count, so this
    # asks for tight tolerances (1e-9 relative over 10 s is the requirement)
    q0, v0 = _deflected_start(damaren)
    run = simulate(damaren, t_end=10.0, dt_out=0.01, q0=q0, v0=v0, rtol=1e-12, atol=1e-14)
    energy = run.total_energy
    assert run.status == "ok"
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-9
    assert np.all(run.work == 0.0) and np.all(run.dissipated == 0.0)


def test_halving_the_tolerance_halves_the_error(damaren):
    # DP5 with per-step error control is tolerance proportional: global error ~ rtol, so the
    # error against a tight reference halves with rtol, and the step count grows by 2^(1/5)
    q0, v0 = _deflected_start(damaren)
    reference = simulate(damaren, t_end=2.0, dt_out=1.0, q0=q0, v0=v0, rtol=1e-12, atol=1e-14)
    x_ref = np.concatenate([reference.q[-1], reference.v[-1]])
    errors, steps = [], []
    for rtol in (4e-7, 2e-7, 1e-7):
        run = simulate(damaren, t_end=2.0, dt_out=1.0, q0=q0, v0=v0, rtol=rtol, atol=1e-2 * rtol)
        errors.append(np.linalg.norm(np.concatenate([run.q[-1], run.v[-1]]) - x_ref))
        steps.append(run.meta["steps"])
    for coarse, fine in zip(errors, errors[1:]):
        assert 1.7 < coarse / fine < 2.4
    for few, many in zip(steps, steps[1:]):
        assert 2 ** 0.2 * 0.93 < many / few < 2 ** 0.2 * 1.07


def _pd_controller(model, theta, bandwidth_hz=2.0, zeta=0.7):
    kp, kd = joint_pd_gains(model, theta, bandwidth_hz, zeta)
    return Controller("joint-pd", Kp=kp, Kd=kd)


@pytest.mark.parametrize("profile, paper_rms_percent", [("quintic", 2.53e-4), ("step", 2.46e-3)])
def test_bascetta_manoeuvres_balance_energy_100x_better_than_table_3(profile, paper_rms_percent):
    # Bascetta et al. Table 3: RMS energy-balance error of their complete model; the paper gives
    # no joint targets or duration: both joints 0 -> 90 deg in 1 s, 2 s simulated, 25000 points
    model = build_model(load_example("bascetta_prototype"))
    target = np.radians([90.0, 90.0])
    trajectory = JointTrajectory(profile, np.zeros(2), target, 1.0)
    # at rtol 1e-7: the balance then checks the model's power against its energy, not the
    # integrator's error, which it follows (RMS 1.1e-5 % at the default 3e-6, 2.6e-6 % at 1e-6)
    run = simulate(model, trajectory, _pd_controller(model, target), t_end=2.0, dt_out=2.0 / 25000,
                   rtol=1e-7)
    audit = run.audit()
    assert run.status == "ok"
    assert audit.rms_percent < paper_rms_percent / 100
    assert audit.peak_energy > 0.1  # a real manoeuvre: joules of kinetic energy came and went
    np.testing.assert_allclose(run.theta[-1], target, atol=2e-3)  # the PD brought it there


def test_energy_balance_with_gravity_damping_and_torques():
    # vertical arm, damped links, gravity-compensated PD: E(t) - E(0) = W(t) - D(t)
    text = load_example("morris_madani")
    from dataclasses import replace
    links = tuple(replace(link, damping_ratio=0.02) for link in text.links)
    model = build_model(replace(text, links=links))
    target = np.radians([30.0, -30.0])
    trajectory = JointTrajectory("quintic", np.zeros(2), target, 1.0)
    # the 1e-6 % bound is for rtol 1e-9 (the audit error follows the tolerance)
    run = simulate(model, trajectory, _pd_controller(model, target, 1.0), t_end=3.0,
                   rtol=1e-9, atol=1e-12)
    assert run.dissipated[-1] > 0 and np.all(np.diff(run.dissipated) >= -1e-15)
    assert run.audit().rms_percent < 1e-6
    assert abs(run.gravitational[-1] - run.gravitational[0]) > 0.1  # gravity did real work


def test_prescribed_joint_follows_its_angle_exactly():
    model = build_model(loads_arm(SPIN_UP_BEAM))
    trajectory = JointTrajectory("spinup", np.zeros(1), np.array([6.0]), 15.0)
    run = simulate(model, trajectory, t_end=4.0, dt_out=0.1, prescribed=[0], rtol=1e-9,
                   atol=1e-12)   # the audit bound below is for rtol 1e-9
    expected = np.array([trajectory(t)[0][0] for t in run.t])
    np.testing.assert_allclose(run.theta[:, 0], expected, rtol=1e-7, atol=1e-9)
    # the torque that drives it does all the work: W = E(t) - E(0)
    assert run.audit().rms_percent < 1e-6


def test_spin_up_beam_stays_bounded_only_with_geometric_stiffening():
    # Kane, Ryan & Banerjee 1987: the spin rate (6 rad/s) passes the first bending frequency
    # (3.80 rad/s); without the foreshortening terms the linear model diverges
    spec = loads_arm(SPIN_UP_BEAM)
    trajectory = JointTrajectory("spinup", np.zeros(1), np.array([6.0]), 15.0)
    stiff = simulate(build_model(spec), trajectory, t_end=20.0, dt_out=0.05, prescribed=[0])
    soft = simulate(build_model(spec, geometric_stiffening=False), trajectory, t_end=20.0,
                    dt_out=0.05, prescribed=[0], max_deflection=None)  # follow it all the way
    assert stiff.status == "ok"
    assert np.max(stiff.tip_deflection) < 0.1 * 10.0      # bounded, small (about 0.58 m)
    assert stiff.tip_deflection[-1] < 0.01                  # and settles once the spin is steady
    assert np.max(soft.tip_deflection) > 10 * 10.0          # grows far past the beam's length


def test_divergence_stops_with_a_message_and_keeps_the_run():
    model = build_model(loads_arm(SPIN_UP_BEAM), geometric_stiffening=False)
    trajectory = JointTrajectory("spinup", np.zeros(1), np.array([6.0]), 15.0)
    # the linear model grows as exp(4.6 t) until the state overflows (near t = 85 s)
    run = simulate(model, trajectory, t_end=300.0, dt_out=0.5, prescribed=[0],
                   max_deflection=None)  # no deflection limit: the overflow itself stops it
    assert run.status.startswith("stopped at t = ")
    assert "q1." in run.status
    assert 20.0 < run.t[-1] < 300.0
    assert np.all(np.isfinite(run.q))


def test_result_file_round_trip_is_lossless(tmp_path, damaren):
    q0, v0 = _deflected_start(damaren)
    run = simulate(damaren, t_end=0.2, dt_out=0.01, q0=q0, v0=v0)
    path = tmp_path / "run.h5"
    save_result(run, str(path))
    back = load_result(str(path))
    for name in ("t", "q", "v", "tau", "work", "kinetic", "tip_xy", "root_strain"):
        assert np.array_equal(getattr(run, name), getattr(back, name))
    assert back.q_names == run.q_names and back.meta == run.meta
    export_csv(run, str(tmp_path / "run.csv"))
    table = np.loadtxt(tmp_path / "run.csv", delimiter=",", skiprows=2)  # units, names
    assert table.shape == (run.t.size, 1 + 2 * damaren.nq + 2 + 7)
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize("kwargs, option", [
    (dict(t_end=-1.0), "^t_end "), (dict(t_end=float("nan")), "^t_end "),
    (dict(dt_out=0.0), "^dt_out "), (dict(rtol=2.0), "^rtol "),
])
def test_bad_run_options_are_clear_errors(damaren, kwargs, option):
    # the library names its own parameters (the CLI maps them to flags), as a ValueError
    with pytest.raises(OptionError, match=option) as error:
        simulate(damaren, **kwargs)
    assert isinstance(error.value, ValueError) and "--" not in str(error.value)


def test_python_controller_callback_runs_at_its_rate_with_zero_order_hold():
    # a rigid link (J = m l^2/3 + m_t l^2) under a digital PD at 200 Hz: the held torque is
    # piecewise constant, so between ticks theta'' = tau_k / J exactly; compare with the
    # continuous compiled PD (ZOH adds a half-period delay: O(1/rate) difference)
    spec = loads_arm("[[link]]\nlength = 0.5\nEI = 1.0\nmass = 0.2\nmodes = 0\n"
                     "[link.tip]\nmass = 0.3\n")
    model = build_model(spec)
    inertia = 0.2 * 0.25 / 3 + 0.3 * 0.25
    calls = []

    def pd(t, q, v):
        calls.append(t)
        return np.array([4.0 * (1.0 - q[0]) - 1.0 * v[0]])

    digital = simulate(model, t_end=1.0, dt_out=0.01, callback=pd, control_rate=200.0)
    assert len(calls) == 200 and calls[1] == pytest.approx(0.005)
    # between the first two ticks the torque is the held 4 N m: theta = 4 t^2 / (2 J)
    k = 1  # the sample at t = 0.01 s, two held torques after the start, by hand
    tau0, t1 = 4.0, 0.005
    theta1, rate1 = tau0 * t1 ** 2 / (2 * inertia), tau0 * t1 / inertia
    tau1 = 4.0 * (1 - theta1) - rate1
    expected = theta1 + rate1 * 0.005 + tau1 * 0.005 ** 2 / (2 * inertia)
    assert digital.theta[k, 0] == pytest.approx(expected, rel=1e-9)
    analog = simulate(model, t_end=1.0, dt_out=0.01, trajectory=JointTrajectory(
        "hold", np.array([1.0]), np.array([1.0]), 1.0),
        controller=Controller("joint-pd", Kp=[[4.0]], Kd=[[1.0]]))
    assert np.max(np.abs(digital.theta - analog.theta)) < 0.02
    # the reported torque is the held one: at t = 0 the first command, 4 N m
    assert digital.tau[0, 0] == 4.0 and digital.tau[1, 0] == pytest.approx(tau1, rel=1e-9)


def test_callback_runs_only_at_ticks_whatever_else_restarts_the_integrator():
    # a quintic's breakpoint (T = 0.25 s) and the progress chunks must not resample the hold
    model = build_model(loads_arm("[[link]]\nlength = 0.5\nEI = 1.0\nmass = 0.2\nmodes = 1\n"))
    calls = []

    def hold(t, q, v):
        calls.append(t)
        return np.array([0.01])

    trajectory = JointTrajectory("quintic", np.zeros(1), np.ones(1), 0.25)
    runs = [simulate(model, trajectory, t_end=0.5, dt_out=0.01, callback=hold, control_rate=10.0,
                     progress=watch) for watch in (None, lambda fraction: None)]
    assert calls == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4] * 2)
    assert all(run.status == "ok" for run in runs)
    assert np.array_equal(runs[0].q, runs[1].q)  # watching the progress changes nothing


def test_restart_points_a_rounding_error_apart_are_merged():
    # progress chunks at t_end k / 40 land within 1e-17 of the step profile's T/2 and T
    model = build_model(load_example("damaren1998"))
    trajectory = JointTrajectory("step", np.zeros(2), np.radians([10.0, 0.0]), 0.9)
    run = simulate(model, trajectory, t_end=0.9, dt_out=0.01, progress=lambda fraction: None)
    assert run.status == "ok" and run.t[-1] == pytest.approx(0.9)


@pytest.mark.parametrize("kwargs, option", [
    (dict(trajectory=JointTrajectory("quintic", np.zeros(3), np.ones(3), 1.0)), "trajectory"),
    (dict(trajectory=JointTrajectory("quintic", np.zeros(1), np.ones(1), 1.0)), "trajectory"),
    (dict(prescribed=[5]), "prescribed"),
    (dict(v0=[0.0, 1.0]), "v0"),
    (dict(controller=Controller(feedforward=([0.0, 1.0], [1.0, 2.0, 3.0]))), "feedforward"),
    (dict(controller=Controller("joint-pd", Kp="abc")), "^Kp "),
    (dict(t_end=1e6, dt_out=1e-6), "^dt_out "),
])
def test_api_mistakes_are_flexarm_errors(damaren, kwargs, option):
    with pytest.raises(OptionError, match=option):
        simulate(damaren, **kwargs)
