"""flexarm.control.shaping: ZV / ZVD / EI closed forms, convolution, shaped references and
torques, and the residual vibration of a flexible link after a shaped rest-to-rest move.

Measured (one Damaren Table 1 link, prescribed joint, quintic 0 -> 0.3 rad in 1 s, first locked
mode 0.769 Hz, residual = RMS tip deflection after the move): ZV 99.9 % reduction, ZVD 100.0 %,
EI (v_tol 5 %) 95.1 %; with the design frequency off by +10 % / -10 %: ZV 85.8 % / 82.9 %,
ZVD 98.0 % / 97.0 % (theory 1 - V: ZV 85.8 / 82.6, ZVD 98.0 / 97.0).
"""

from __future__ import annotations

import numpy as np
import pytest

from flexarm.control import (FeedforwardTable, Shaper, arm_shaper, convolve, ei, mode_frequencies,
                             multi_mode, reference_samples, residual_vibration, shape_torque,
                             shape_trajectory, shaper, zv, zvd)
from flexarm.control.shaping import _own_modes
from flexarm.errors import OptionError
from flexarm.arm.examples import load_example
from flexarm.linear import modes
from flexarm.engine.model import build_model
from flexarm.sim.simulate import simulate
from flexarm.arm.spec import ArmSpec, Link, Motor, TipBody
from flexarm.sim.trajectory import JointTrajectory

ZETAS = (0.0, 0.01, 0.05, 0.1, 0.3)


def _k(zeta):
    return np.exp(-zeta * np.pi / np.sqrt(1 - zeta ** 2))


# --------------------------------------------------------------------------------------------
# closed forms
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("zeta", ZETAS)
def test_zv_closed_form(zeta):
    f = 2.7
    s = zv(f, zeta)
    K = _k(zeta)
    np.testing.assert_allclose(s.amplitudes, [1 / (1 + K), K / (1 + K)], rtol=0, atol=1e-15)
    Td = 1 / (f * np.sqrt(1 - zeta ** 2))
    np.testing.assert_allclose(s.times, [0.0, Td / 2], rtol=1e-15, atol=0)
    assert s.amplitudes.sum() == pytest.approx(1.0, abs=1e-15)
    assert s.residual(f, zeta) < 1e-14
    assert residual_vibration(Shaper([0.0], [1.0]), f, zeta) == pytest.approx(1.0, abs=1e-15)
    assert s.kind == "zv" and s.design_hz == (f,) and s.design_zeta == (zeta,)


@pytest.mark.parametrize("zeta", ZETAS)
def test_zvd_closed_form_and_zero_slope(zeta):
    f = 1.3
    s = zvd(f, zeta)
    K = _k(zeta)
    np.testing.assert_allclose(s.amplitudes, np.array([1, 2 * K, K * K]) / (1 + K) ** 2, atol=1e-15)
    Td = 1 / (f * np.sqrt(1 - zeta ** 2))
    np.testing.assert_allclose(s.times, [0, Td / 2, Td], rtol=1e-15)
    assert s.residual(f, zeta) < 1e-14
    h = 1e-4 * f
    slope = (s.residual(f + h, zeta) - s.residual(f - h, zeta)) / (2 * h)
    assert abs(slope) < 1e-6                        # V ~ (df)^2 at the design frequency


def test_undamped_insensitivity_formulas():
    """ZV: V = |cos(pi r / 2)|, ZVD: V = cos^2(pi r / 2), r = f / f_design."""
    r = np.linspace(0.5, 1.5, 41)
    np.testing.assert_allclose(zv(1.0).residual(r), np.abs(np.cos(np.pi * r / 2)), atol=1e-14)
    np.testing.assert_allclose(zvd(1.0).residual(r), np.cos(np.pi * r / 2) ** 2, atol=1e-14)


def test_ei_undamped_closed_form():
    V = 0.05
    s = ei(4.0, 0.0, V)
    np.testing.assert_allclose(s.amplitudes, [(1 + V) / 4, (1 - V) / 2, (1 + V) / 4], atol=1e-15)
    np.testing.assert_allclose(s.times, [0, 0.125, 0.25], atol=1e-15)
    assert s.residual(4.0) == pytest.approx(V, abs=1e-15)


@pytest.mark.parametrize("zeta", (0.0, 0.02, 0.1, 0.2))
@pytest.mark.parametrize("v_tol", (0.02, 0.05))
def test_ei_conditions(zeta, v_tol):
    f = 3.0
    s = ei(f, zeta, v_tol)
    assert len(s) == 3 and np.all(s.amplitudes > 0)
    assert s.amplitudes.sum() == pytest.approx(1.0, abs=1e-14)
    # V(design) = v_tol to round-off, a local maximum there
    assert s.residual(f, zeta) == pytest.approx(v_tol, abs=1e-12)
    h = 1e-4 * f
    assert abs(s.residual(f + h, zeta) - s.residual(f - h, zeta)) / (2 * h) < 1e-6
    assert s.residual(f * 0.98, zeta) < v_tol and s.residual(f * 1.02, zeta) < v_tol
    # a zero on each side of the design frequency, and V <= v_tol between them
    r = np.linspace(0.6, 1.4, 4001)
    V = s.residual(f * r, zeta)
    lo = r[:2000][np.argmin(V[:2000])]
    hi = r[2001:][np.argmin(V[2001:])]
    assert V[:2000].min() < 1e-3 and V[2001:].min() < 1e-3
    band = (r >= lo) & (r <= hi)
    assert V[band].max() <= v_tol + 1e-9
    # close to Singhose's curve fit (the starting point of the solve)
    Vt, z = v_tol, zeta
    A1 = 0.24968 + 0.24961 * Vt + 0.80008 * z + 1.23328 * Vt * z + 0.49599 * z ** 2 + 3.17316 * Vt * z ** 2
    assert s.amplitudes[0] == pytest.approx(A1, abs=5e-3)


def test_ei_is_wider_than_zvd_at_five_percent():
    """Singhose: the EI band with V <= 5 % is wider than ZVD's."""
    r = np.linspace(0.5, 1.5, 10001)

    def width(s):
        ok = r[s.residual(r) <= 0.05]
        return ok.max() - ok.min()

    assert width(ei(1.0)) > 1.3 * width(zvd(1.0)) > 1.3 * width(zv(1.0))


def test_shaper_by_name_and_errors():
    assert np.allclose(shaper("zvd", 2.0, 0.1).amplitudes, zvd(2.0, 0.1).amplitudes)
    with pytest.raises(OptionError, match="expected one of zv, zvd, ei"):
        shaper("zvdd", 1.0)
    with pytest.raises(OptionError, match="damping ratio"):
        zv(1.0, 1.0)
    with pytest.raises(OptionError, match="frequency"):
        zvd(-1.0)
    with pytest.raises(OptionError, match="summing to 1"):
        Shaper([0.0, 1.0], [0.5, 0.6])
    with pytest.raises(OptionError, match="non-decreasing"):
        Shaper([0.5, 0.1], [0.5, 0.5])
    with pytest.raises(OptionError, match="v_tol"):
        ei(1.0, 0.0, 0.7)


# --------------------------------------------------------------------------------------------
# convolution
# --------------------------------------------------------------------------------------------
def test_multi_mode_convolution():
    s = multi_mode([1.0, 3.3], [0.01, 0.05], "zv")
    assert len(s) == 4
    assert s.amplitudes.sum() == pytest.approx(1.0, abs=1e-15)
    assert s.residual(1.0, 0.01) < 1e-14 and s.residual(3.3, 0.05) < 1e-14
    assert s.duration == pytest.approx(zv(1.0, 0.01).duration + zv(3.3, 0.05).duration, rel=1e-15)
    assert s.design_hz == (1.0, 3.3)
    # the product rule: V_conv(w) = V_a(w) V_b(w) for zeta = 0
    a, b = zv(1.0), zvd(2.0)
    f = np.linspace(0.3, 4, 50)
    np.testing.assert_allclose((a * b).residual(f), a.residual(f) * b.residual(f), atol=1e-14)


def test_convolution_merges_coincident_impulses():
    """ZV * ZV at the same frequency is ZVD (undamped: (1/2, 1/2) * (1/2, 1/2) = (1/4, 1/2, 1/4))."""
    s = convolve(zv(2.0, 0.05), zv(2.0, 0.05))
    ref = zvd(2.0, 0.05)
    np.testing.assert_allclose(s.times, ref.times, atol=1e-15)
    np.testing.assert_allclose(s.amplitudes, ref.amplitudes, atol=1e-15)


# --------------------------------------------------------------------------------------------
# shaped references and torques
# --------------------------------------------------------------------------------------------
def test_shape_trajectory_is_the_convolution():
    traj = JointTrajectory("quintic", np.array([0.1, -0.2]), np.array([0.8, 0.5]), 1.5)
    s = zvd(1.1, 0.03)
    shaped = shape_trajectory(traj, s, dt=1e-3)
    assert shaped.profile == "table"
    assert shaped.duration == pytest.approx(1.5 + s.duration)
    np.testing.assert_allclose(shaped.theta0, traj.theta0, atol=1e-15)
    np.testing.assert_allclose(shaped.theta1, traj.theta1, atol=1e-12)
    t = np.random.default_rng(1).uniform(0, shaped.duration + 0.5, 200)
    got = reference_samples(shaped, t)
    want = [sum(a * reference_samples(traj, t - ti)[k] for ti, a in zip(s.times, s.amplitudes))
            for k in range(3)]
    np.testing.assert_allclose(got[0], want[0], atol=1e-12)        # Hermite angle: O(dt^4)
    np.testing.assert_allclose(got[1], want[1], atol=1e-8)         # Hermite rate: O(dt^3)
    np.testing.assert_allclose(got[2], want[2], atol=1e-5 * np.abs(want[2]).max())  # linear: O(dt^2)
    # rates and accelerations consistent with the angles (finite differences of the table)
    tt = np.linspace(0.2, shaped.duration - 0.2, 101)
    h = 1e-5
    th_p, th_m = reference_samples(shaped, tt + h)[0], reference_samples(shaped, tt - h)[0]
    np.testing.assert_allclose((th_p - th_m) / (2 * h), reference_samples(shaped, tt)[1], atol=1e-7)


def test_shape_trajectory_step_profile_keeps_its_jumps():
    traj = JointTrajectory("step", np.zeros(1), np.ones(1), 1.0)
    s = zv(2.0)
    shaped = shape_trajectory(traj, s)
    # each copy (amplitude 1/2) jumps by +4, -8, +4 rad/s^2 at t_i + 0, 0.5, 1 (t_i = 0, 0.25)
    for b, jump in ((0.0, 2.0), (0.25, 2.0), (0.5, -4.0), (0.75, -4.0), (1.0, 2.0), (1.25, 2.0)):
        before = reference_samples(shaped, [b - 1e-6])[2][0, 0]
        after = reference_samples(shaped, [b + 1e-6])[2][0, 0]
        assert after - before == pytest.approx(jump, abs=1e-3)
    with pytest.raises(OptionError, match="spin-up"):
        shape_trajectory(JointTrajectory("spinup", np.zeros(1), np.ones(1), 1.0), s)


def test_shape_torque_is_the_convolution():
    t = np.linspace(0.0, 2.0, 81)
    tau = np.column_stack([np.sin(3 * t) + 0.5, t ** 2])
    table = FeedforwardTable(t, tau)
    s = zvd(1.7, 0.02)
    out = shape_torque(table, s)
    q = np.random.default_rng(2).uniform(-0.5, 4.0, 300)
    want = sum(a * table(q - ti) for ti, a in zip(s.times, s.amplitudes))
    np.testing.assert_allclose(out(q), want, atol=1e-13)
    assert out.times[-1] == pytest.approx(2.0 + s.duration)


# --------------------------------------------------------------------------------------------
# the arm's own modes
# --------------------------------------------------------------------------------------------
def test_mode_frequencies_from_linear_and_fallback():
    model = build_model(load_example("damaren1998"))
    th = np.array([0.3, 1.2])
    for joints in ("free", "locked"):
        f, z = mode_frequencies(model, th, joints)
        np.testing.assert_allclose(f, modes(model, th, joints=joints).frequencies_hz, rtol=1e-12)
        f2, _ = _own_modes(model, th, joints)
        np.testing.assert_allclose(f2, f, rtol=1e-8)


def test_arm_shaper_configurations():
    model = build_model(load_example("damaren1998"))
    traj = JointTrajectory("cycloidal", np.zeros(2), np.array([np.pi / 2, np.pi / 2]), 5.0)
    target = arm_shaper(model, "zv", traj, at="target")
    f_target = mode_frequencies(model, traj.theta1)[0][0]
    assert target.design_hz[0] == pytest.approx(f_target, rel=1e-12)
    start = arm_shaper(model, "zv", traj, at="start", joints="locked")
    target_locked = arm_shaper(model, "zv", traj, at="target", joints="locked")
    mean = arm_shaper(model, "zv", traj, at="mean", samples=5)
    f_path = [mode_frequencies(model, th)[0][0] for th in reference_samples(traj, np.linspace(0, 5, 5))[0]]
    assert mean.design_hz[0] == pytest.approx(np.mean(f_path), rel=1e-12)
    # the locked modes depend on the configuration (free ones hardly: Damaren's tip-mass result)
    assert target_locked.design_hz[0] > 1.2 * start.design_hz[0]       # 0.345 Hz against 0.267 Hz
    two = arm_shaper(model, "zvd", at=[0.2, 0.4], joints="locked", n_modes=2)
    assert len(two) == 9 and len(two.design_hz) == 2
    assert arm_shaper(model, "zv", traj, frequency_scale=1.1).design_hz[0] == pytest.approx(1.1 * f_target)
    with pytest.raises(OptionError, match="needs the trajectory"):
        arm_shaper(model, "zv")


# --------------------------------------------------------------------------------------------
# residual vibration after a rest-to-rest move (one flexible link, prescribed joint)
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def link_runs():
    """One Damaren Table 1 link (0.5 m, EI 1, 0.1 kg, 1 kg tip, two clamped-free modes) driven
    exactly along a quintic 0 -> 0.3 rad in 1 s (prescribed joint: the locked-joint modes
    apply); RMS and peak tip deflection after the move, for each reference."""
    link = Link(length=0.5, EI=1.0, mass=0.1, modes=2, tip=TipBody(1.0, 0.001),
                motor=Motor(rotor_inertia=0.001))
    model = build_model(ArmSpec(links=(link,), name="one link"))
    traj = JointTrajectory("quintic", np.zeros(1), np.array([0.3]), 1.0)
    f1 = float(arm_shaper(model, "zv", traj, joints="locked").design_hz[0])
    t_quiet = 1.0 + 2.0 / f1                  # after the longest shaper (ZVD designed at 0.9 f1)
    t_end = t_quiet + 3.0 / f1
    cases = {"none": None, "zv": zv(f1), "zvd": zvd(f1), "ei": ei(f1, 0.0, 0.05),
             "zv+10%": zv(1.1 * f1), "zvd+10%": zvd(1.1 * f1),
             "zv-10%": zv(0.9 * f1), "zvd-10%": zvd(0.9 * f1)}
    out = {}
    for name, s in cases.items():
        ref = traj if s is None else shape_trajectory(traj, s)
        r = simulate(model, ref, None, t_end=t_end, dt_out=0.005, prescribed=[0], rtol=1e-9, atol=1e-12)
        assert r.status == "ok"
        d = r.tip_deflection[r.t > t_quiet, 0]
        out[name] = (float(np.sqrt(np.mean(d ** 2))), float(d.max()))
    return f1, out


def _reduction(runs, name, which=0):
    return 1.0 - runs[name][which] / runs["none"][which]


def test_zv_cuts_residual_vibration_by_90_percent(link_runs):
    f1, runs = link_runs
    assert f1 == pytest.approx(0.769, abs=2e-3)
    assert runs["none"][0] > 0.05                       # a real residual: ~69 mm RMS
    for which in (0, 1):                                # RMS and peak
        assert _reduction(runs, "zv", which) > 0.99     # measured 99.9 %
        assert _reduction(runs, "zvd", which) > 0.99    # measured 100.0 %
    assert _reduction(runs, "ei") == pytest.approx(0.95, abs=0.01)   # 1 - v_tol: measured 95.1 %


def test_zvd_is_robust_to_a_ten_percent_frequency_error(link_runs):
    _, runs = link_runs
    for sign, ratio in (("+", 1 / 1.1), ("-", 1 / 0.9)):
        zv_red = _reduction(runs, f"zv{sign}10%")
        zvd_red = _reduction(runs, f"zvd{sign}10%")
        assert zvd_red > 0.95                           # measured 98.0 % / 97.0 %
        assert zv_red < zvd_red - 0.1                   # ZV degrades more: 85.8 % / 82.9 %
        # the nonlinear link follows the linear theory V(f / f_design)
        assert zv_red == pytest.approx(1 - abs(np.cos(np.pi * ratio / 2)), abs=0.01)
        assert zvd_red == pytest.approx(1 - np.cos(np.pi * ratio / 2) ** 2, abs=0.01)


def test_two_link_arm_multi_mode_shaper():
    """Damaren Table 1 arm, both joints prescribed along a quintic (0, 90) -> (5.7, 95.7) deg in
    2 s: ZV on the first locked mode at the target cuts the residual end-effector deflection by
    96.9 %, the two-mode ZV (convolution) at the mean configuration by 98.8 % (measured)."""
    model = build_model(load_example("damaren1998"))
    th0 = np.array([0.0, np.pi / 2])
    traj = JointTrajectory("quintic", th0, th0 + 0.1, 2.0)
    q0 = np.zeros(model.nq)
    q0[:2] = th0
    one = arm_shaper(model, "zv", traj, at="target", joints="locked")
    two = arm_shaper(model, "zv", traj, at="mean", joints="locked", n_modes=2)
    assert len(two) == 4 and two.design_hz[1] > 2.5 * two.design_hz[0]
    t_quiet = 10.0
    rms = {}
    for name, s in (("none", None), ("one", one), ("two", two)):
        ref = traj if s is None else shape_trajectory(traj, s)
        r = simulate(model, ref, None, t_end=t_quiet + 6.0, dt_out=0.01, q0=q0, prescribed=[0, 1])
        assert r.status == "ok"
        d = r.tip_deflection[r.t > t_quiet, -1]
        rms[name] = float(np.sqrt(np.mean(d ** 2)))
    assert rms["none"] > 0.03                                  # 52 mm RMS unshaped
    assert 1 - rms["one"] / rms["none"] > 0.95
    assert 1 - rms["two"] / rms["none"] > 0.98
    assert rms["two"] < rms["one"]
