"""Joint-space reference trajectories: quintic, step acceleration, cycloidal, spin-up, tables.

Every trajectory is ``theta_d(t) = theta_0 + (theta_f - theta_0) s(t / T)`` with a normalised
profile ``s`` (quintic, step, cycloidal), or the spin-up law of Kane, Ryan & Banerjee, or a sampled
table. Evaluation is compiled (``evaluate_reference``) so a closed-loop run never leaves machine code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from flexarm.choices import PROFILES
from flexarm.engine.tables import interval_of
from flexarm.jit import njit

from flexarm.errors import OptionError

__all__ = ["PROFILES", "JointTrajectory", "evaluate_reference", "planar_two_link_ik",
           "cartesian_line", "MIN_DURATION"]

MIN_DURATION = 1e-6
"""Shortest manoeuvre (s): a 1 rad move in 1 us already asks ~1e12 rad/s^2 of the joints, and
far below it T^2 underflows (T = 1e-170 s gives a division by zero in the reference)."""

_CODE = {name: code for code, name in enumerate(PROFILES)}


@njit(cache=True)
def _profile(code, tau):
    """Normalised profile s, ds/dtau, d2s/dtau2 at tau = t / T (clamped to [0, 1]).

    quintic: Bascetta et al. PP, s = tau^3 (10 - 15 tau + 6 tau^2) (the paper prints the rise
    without the theta_0 offset); step: Bascetta ST, d2s/dtau2 = +4 on (0, 1/2], -4 on (1/2, 1];
    cycloidal: Damaren 1998 section 5, s = tau - sin(2 pi tau) / (2 pi).
    """
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    if code == 0:
        s = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)
        ds = 30.0 * tau ** 2 * (1.0 - tau) ** 2
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
        return s, ds, dds
    if code == 1:
        if tau <= 0.5:
            return 2.0 * tau ** 2, 4.0 * tau, 4.0
        r = 1.0 - tau
        return 1.0 - 2.0 * r ** 2, 4.0 * r, -4.0
    two_pi = 2.0 * np.pi
    return (tau - np.sin(two_pi * tau) / two_pi, 1.0 - np.cos(two_pi * tau),
            two_pi * np.sin(two_pi * tau))


@njit(cache=True)
def _spinup(rate, ramp, t):
    """Kane, Ryan & Banerjee (1987) spin-up: rate ramps smoothly to ``rate`` over ``ramp`` s."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= ramp:
        return rate * (t - 0.5 * ramp), rate, 0.0
    w = 2.0 * np.pi / ramp
    angle = rate / ramp * (0.5 * t * t + (np.cos(w * t) - 1.0) / (w * w))
    return angle, rate / ramp * (t - np.sin(w * t) / w), rate / ramp * (1.0 - np.cos(w * t))


@njit(cache=True)
def _table(times, values, rates, accels, t, j):
    """Cubic Hermite interpolation of joint j from sampled angle and rate; acceleration linear."""
    n = times.size
    if t <= times[0]:
        return values[0, j], rates[0, j], accels[0, j]
    if t >= times[n - 1]:
        return values[n - 1, j], rates[n - 1, j], accels[n - 1, j]
    k = interval_of(times, n, t)
    h = times[k + 1] - times[k]
    u = (t - times[k]) / h
    p0, p1 = values[k, j], values[k + 1, j]
    m0, m1 = rates[k, j] * h, rates[k + 1, j] * h
    h00 = 2 * u ** 3 - 3 * u ** 2 + 1
    h10 = u ** 3 - 2 * u ** 2 + u
    h01 = -2 * u ** 3 + 3 * u ** 2
    h11 = u ** 3 - u ** 2
    value = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1
    rate = ((6 * u ** 2 - 6 * u) * p0 + (3 * u ** 2 - 4 * u + 1) * m0
            + (-6 * u ** 2 + 6 * u) * p1 + (3 * u ** 2 - 2 * u) * m1) / h
    accel = (1 - u) * accels[k, j] + u * accels[k + 1, j]
    return value, rate, accel


@njit(cache=True, native=True)
def evaluate_reference(code, theta0, theta1, duration, times, values, rates, accels, t,
                       out_theta, out_rate, out_accel):
    """Reference angle, rate and acceleration of every joint at time t (written in place).

    For ``spinup`` theta1 holds the final spin rate (rad/s) and duration the ramp time.
    """
    n = theta0.size
    for j in range(n):
        if code == 3:
            a, b, c = _spinup(theta1[j], duration, t)
            out_theta[j] = theta0[j] + a
            out_rate[j] = b
            out_accel[j] = c
        elif code == 4:
            a, b, c = _table(times, values, rates, accels, t, j)
            out_theta[j], out_rate[j], out_accel[j] = a, b, c
        elif code == 5:
            out_theta[j], out_rate[j], out_accel[j] = theta0[j], 0.0, 0.0
        else:
            s, ds, dds = _profile(code, t / duration)
            span = theta1[j] - theta0[j]
            out_theta[j] = theta0[j] + span * s
            out_rate[j] = span * ds / duration
            out_accel[j] = span * dds / duration ** 2


@dataclass(frozen=True)
class JointTrajectory:
    """A joint-space reference for every joint.

    profile : one of PROFILES; theta0, theta1 : (n,) start and end angles (rad) (for ``spinup``:
    theta1 is the final spin rate in rad/s); duration : T in s (for ``spinup`` the ramp time);
    times, values, rates, accels : the sampled reference of a ``table`` profile.
    """

    profile: str
    theta0: np.ndarray
    theta1: np.ndarray
    duration: float = 1.0
    times: np.ndarray | None = None
    values: np.ndarray | None = None
    rates: np.ndarray | None = None
    accels: np.ndarray | None = None

    def __post_init__(self):
        if self.profile not in PROFILES:
            raise OptionError("profile", self.profile, f"expected one of {', '.join(PROFILES)}")
        if not (np.isfinite(self.duration) and self.duration >= MIN_DURATION):
            raise OptionError("duration", self.duration,
                              f"expected a finite duration >= {MIN_DURATION:g} s")
        theta0 = np.asarray(self.theta0, float)
        theta1 = np.asarray(self.theta1, float)
        if theta0.shape != theta1.shape or not np.all(np.isfinite(theta0)) or \
                not np.all(np.isfinite(theta1)):
            raise OptionError("theta1", list(theta1), f"expected {theta0.size} finite joint angles")
        object.__setattr__(self, "theta0", theta0)
        object.__setattr__(self, "theta1", theta1)

    @property
    def code(self) -> int:
        return _CODE[self.profile]

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times where the reference acceleration or jerk jumps (the integrator restarts there)."""
        if self.profile == "step":
            return (0.5 * self.duration, self.duration)
        if self.profile in ("quintic", "cycloidal", "spinup"):
            return (self.duration,)
        if self.profile == "table" and self.times is not None:
            return (float(self.times[-1]),)
        return ()

    def kernel_args(self):
        """The flat arguments of ``evaluate_reference`` (after the time)."""
        n = self.theta0.size
        empty = np.zeros((1, n))
        times = self.times if self.times is not None else np.zeros(1)
        return (self.code, self.theta0, self.theta1, float(self.duration), np.asarray(times, float),
                *(np.asarray(a, float) if a is not None else empty
                  for a in (self.values, self.rates, self.accels)))

    def __call__(self, t: float):
        """Reference (theta, rate, acceleration), each (n,), at time t."""
        n = self.theta0.size
        out = np.empty(n), np.empty(n), np.empty(n)
        evaluate_reference(*self.kernel_args(), float(t), *out)
        return out


def planar_two_link_ik(x, y, l1, l2, elbow_up=True):
    """Rigid inverse kinematics of a planar two-link arm: (theta1, theta2) placing the tip at (x, y).

    Raises OptionError when (x, y) is out of reach.
    """
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if not -1.0 - 1e-12 <= c2 <= 1.0 + 1e-12:
        raise OptionError("target", f"({x:.4g}, {y:.4g}) m",
                          f"out of reach: expected a distance between {abs(l1 - l2):.4g} and "
                          f"{l1 + l2:.4g} m from the base")
    c2 = min(1.0, max(-1.0, c2))
    theta2 = np.arccos(c2) * (1.0 if elbow_up else -1.0)
    theta1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(theta2), l1 + l2 * np.cos(theta2))
    return theta1, theta2


def cartesian_line(start_xy, end_xy, lengths, duration, profile="quintic", samples=401,
                   elbow_up=True) -> JointTrajectory:
    """A straight end-effector line for a two-link arm, timed by a profile, as a joint table.

    Angles come from ``planar_two_link_ik``; rates and accelerations by differentiating the
    rigid kinematics (J^-1 xdot and J^-1 (xddot - Jdot thetadot)).
    """
    l1, l2 = lengths
    times = np.linspace(0.0, duration, samples)
    start, end = np.asarray(start_xy, float), np.asarray(end_xy, float)
    code = _CODE[profile]
    values = np.empty((samples, 2)); rates = np.empty((samples, 2)); accels = np.empty((samples, 2))
    for k, t in enumerate(times):
        s, ds, dds = _profile(code, t / duration)
        point = start + (end - start) * s
        vel = (end - start) * ds / duration
        acc = (end - start) * dds / duration ** 2
        th1, th2 = planar_two_link_ik(point[0], point[1], l1, l2, elbow_up)
        jac = _two_link_jacobian(th1, th2, l1, l2)
        if abs(np.linalg.det(jac)) < 1e-9 * l1 * l2:
            raise OptionError("path", f"point ({point[0]:.4g}, {point[1]:.4g}) m at t = {t:.4g} s",
                              "expected a path clear of the arm's singular (straight or folded) "
                              "configurations")
        rate = np.linalg.solve(jac, vel)
        jac_dot_rate = _two_link_jacobian_dot_rate(th1, th2, rate, l1, l2)
        values[k] = th1, th2
        rates[k] = rate
        accels[k] = np.linalg.solve(jac, acc - jac_dot_rate)
    return JointTrajectory("table", values[0], values[-1], duration, times, values, rates, accels)


def _two_link_jacobian(th1, th2, l1, l2):
    s1, c1, s12, c12 = np.sin(th1), np.cos(th1), np.sin(th1 + th2), np.cos(th1 + th2)
    return np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])


def _two_link_jacobian_dot_rate(th1, th2, rate, l1, l2):
    w1, w12 = rate[0], rate[0] + rate[1]
    return np.array([-l1 * np.cos(th1) * w1 ** 2 - l2 * np.cos(th1 + th2) * w12 ** 2,
                     -l1 * np.sin(th1) * w1 ** 2 - l2 * np.sin(th1 + th2) * w12 ** 2])
