"""Rigid inverse dynamics feedforward (Damaren 1998 section 5, ``tau_inv``).

The feedforward of every controller in :mod:`flexarm.control` is the torque the *rigid* arm
needs to follow the joint reference exactly: the same spec with its links made rigid
(``modes = 0``; tip bodies, motors, payload and gravity kept), through the engine's recursive
Newton-Euler inverse dynamics :func:`flexarm.engine.dynamics.rnea` along ``(theta_d, theta_d',
theta_d'')``. The result is a :class:`FeedforwardTable` ``(times, torques)`` that
:class:`flexarm.sim.simulate.Controller` interpolates linearly (``feedforward=table.as_tuple()``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from flexarm.engine.dynamics import rnea
from flexarm.errors import ModelError, OptionError
from flexarm.engine.kinematics import end_effector, end_effector_jacobians
from flexarm.engine.model import Model, build_model, make_data
from flexarm.arm.spec import ArmSpec
from flexarm.sim.trajectory import JointTrajectory, cartesian_line, evaluate_reference

__all__ = ["FeedforwardTable", "rigid_spec", "rigid_model", "rigid_inverse_dynamics",
           "default_times", "reference_samples", "rigid_end_effector", "end_effector_line",
           "end_effector_errors", "oscillation_amplitude"]

_EDGE = 1e-9
"""Half-width (relative to the move's duration) of the sample pair put around each acceleration
jump of the reference, so that the linearly interpolated torque jumps there too."""


@dataclass(frozen=True)
class FeedforwardTable:
    """A sampled joint-torque schedule: ``times`` (k,) s, increasing; ``torques`` (k, n) N m.

    ``Controller(feedforward=table.as_tuple())`` interpolates it linearly and holds the first and
    last rows outside the table.
    """

    times: np.ndarray
    torques: np.ndarray

    def __post_init__(self):
        t = np.ascontiguousarray(self.times, dtype=float).reshape(-1)
        tau = np.ascontiguousarray(self.torques, dtype=float)
        if tau.ndim == 1:
            tau = tau.reshape(-1, 1)
        if t.size < 1 or tau.shape[0] != t.size:
            raise OptionError("feedforward", f"{t.size} times, torques {tau.shape}",
                              "expected one torque row per time")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(tau))):
            raise OptionError("feedforward", "non-finite entries", "expected finite times and torques")
        if np.any(np.diff(t) < 0):
            raise OptionError("feedforward", "times", "expected non-decreasing times")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "torques", tau)

    @property
    def n_joints(self) -> int:
        return int(self.torques.shape[1])

    def as_tuple(self) -> tuple[np.ndarray, np.ndarray]:
        """``(times, torques)``, the form ``Controller(feedforward=...)`` takes."""
        return self.times, self.torques

    def __call__(self, t) -> np.ndarray:
        """Torques at time(s) t, interpolated as the simulator does: (n,) or (len(t), n)."""
        ts = np.atleast_1d(np.asarray(t, float))
        out = np.column_stack([np.interp(ts, self.times, self.torques[:, j])
                               for j in range(self.n_joints)])
        return out[0] if np.ndim(t) == 0 else out


# --------------------------------------------------------------------------------------------
# the rigid arm
# --------------------------------------------------------------------------------------------
def rigid_spec(spec: ArmSpec) -> ArmSpec:
    """The same arm with every link (and a flexible base) rigid (``modes = 0``); bodies, motors,
    payload, gravity kept."""
    if not isinstance(spec, ArmSpec):
        raise ModelError(f"rigid_spec needs an ArmSpec, got {type(spec).__name__}")
    links = tuple(replace(link, modes=0, segments=1) for link in spec.links)
    name = f"{spec.name} (rigid)" if spec.name else "rigid arm"
    base = None if spec.base is None else replace(spec.base, modes=0)
    return replace(spec, links=links, name=name, base=base)


def rigid_model(spec_or_model, geometric_stiffening: bool | None = None,
                motor_model: str | None = None) -> Model:
    """The packed model of the arm with its links made rigid.

    ``spec_or_model``: an ArmSpec, or a Model (its spec and motor model are used). The rigid
    model has ``nq = n_links``; its mass matrix equals the theta-theta block of the flexible
    model at ``q_e = 0`` (same mass distribution, same rigid kinematics).
    """
    if isinstance(spec_or_model, Model):
        spec = spec_or_model.spec
        motor_model = motor_model or spec_or_model.motor_model
        if geometric_stiffening is None:
            geometric_stiffening = spec_or_model.geometric_stiffening
    else:
        spec = spec_or_model
    return build_model(rigid_spec(spec), geometric_stiffening=True if geometric_stiffening is None
                       else bool(geometric_stiffening), motor_model=motor_model or "complete")


def _as_rigid(spec_or_model) -> Model:
    if isinstance(spec_or_model, Model) and spec_or_model.nq == spec_or_model.n_links:
        return spec_or_model
    return rigid_model(spec_or_model)


# --------------------------------------------------------------------------------------------
# sampling the reference
# --------------------------------------------------------------------------------------------
def _span(trajectory: JointTrajectory) -> float:
    """The time after which the reference is at rest (or, for spin-up, stationary)."""
    if trajectory.profile == "table" and trajectory.times is not None:
        return float(np.asarray(trajectory.times)[-1])
    return float(trajectory.duration)


def default_times(trajectory: JointTrajectory, dt: float = 1e-3, t_end: float | None = None) -> np.ndarray:
    """Sample times for a feedforward table: every ``dt`` over the move (``t_end`` defaults to its
    duration; for a table, its last time), with a pair of samples ``b -/+ 1e-9 T`` around each
    acceleration jump ``b`` of the profile (trajectory.breakpoints and t = 0 for 'step') so the
    interpolated torque jumps where the reference acceleration does."""
    if not (np.isfinite(dt) and dt > 0):
        raise OptionError("dt", dt, "expected a sample step > 0 s")
    end = _span(trajectory) if t_end is None else float(t_end)
    if not (np.isfinite(end) and end > 0):
        raise OptionError("t_end", end, "expected a finite end time > 0 s")
    count = max(2, int(np.ceil(end / dt - 1e-9)) + 1)
    times = np.linspace(0.0, end, count)
    eps = _EDGE * max(end, 1.0)
    jumps = [b for b in trajectory.breakpoints if 0.0 < b <= end]
    if trajectory.profile == "step":
        jumps = [0.0, *jumps]
    extra = []
    for b in jumps:
        if b > 0:
            extra.append(b - eps)
        if b < end:
            extra.append(b + eps)
    if extra:
        times = np.unique(np.concatenate([times, extra]))
    return times


def reference_samples(trajectory: JointTrajectory, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(theta_d, theta_d', theta_d'')``, each (k, n), of the reference at the given times
    (the same compiled evaluation the simulator uses)."""
    ts = np.asarray(times, float).reshape(-1)
    n = trajectory.theta0.size
    th, rate, acc = np.empty((ts.size, n)), np.empty((ts.size, n)), np.empty((ts.size, n))
    args = trajectory.kernel_args()
    for k, t in enumerate(ts):
        evaluate_reference(*args, float(t), th[k], rate[k], acc[k])
    return th, rate, acc


# --------------------------------------------------------------------------------------------
# rigid inverse dynamics
# --------------------------------------------------------------------------------------------
def rigid_inverse_dynamics(spec_or_model, trajectory: JointTrajectory, times=None,
                           dt: float = 1e-3, gravity: bool = True) -> FeedforwardTable:
    """Damaren's ``tau_inv``: the rigid arm's joint torques along the reference.

    ``tau(t_k) = rnea(rigid, theta_d(t_k), theta_d'(t_k), theta_d''(t_k))`` (with the gravity
    torque when ``gravity``), evaluated by the engine's recursive Newton-Euler on
    :func:`rigid_model`.

    Parameters
    ----------
    spec_or_model : ArmSpec or Model
        The arm (a flexible model is made rigid; a rigid model is used as it is).
    trajectory : JointTrajectory
        Any joint reference (a 'table' from :func:`end_effector_line` / ``cartesian_line`` or from
        :func:`flexarm.control.shaping.shape_trajectory` included).
    times : array, optional
        Sample times; default :func:`default_times` (every ``dt``, with the jump pairs).

    Returns
    -------
    FeedforwardTable
    """
    model = _as_rigid(spec_or_model)
    n = model.n_links
    if trajectory.theta0.size != n:
        raise OptionError("trajectory", f"{trajectory.theta0.size} joints", f"expected {n} joints")
    ts = default_times(trajectory, dt) if times is None else np.asarray(times, float).reshape(-1)
    th, rate, acc = reference_samples(trajectory, ts)
    data = make_data(model)
    torques = np.empty((ts.size, n))
    for k in range(ts.size):
        torques[k] = rnea(model, data, th[k], rate[k], acc[k], gravity=gravity)[:n]
    return FeedforwardTable(ts, torques)


def rigid_end_effector(model: Model, trajectory: JointTrajectory, times) -> tuple[np.ndarray, np.ndarray]:
    """``rho_d = F(theta_d, 0)`` and ``rho_d' = J_theta(theta_d, 0) theta_d'`` (each (k, 2)) along
    the reference: the rigid end-effector trajectory that the mu-tip loop tracks."""
    th, rate, _ = reference_samples(trajectory, times)
    n = model.n_links
    pos = np.empty((th.shape[0], 2))
    vel = np.empty((th.shape[0], 2))
    q = np.zeros(model.nq)
    for k in range(th.shape[0]):
        q[:n] = th[k]
        pos[k] = end_effector(model, q, deflected=False)
        Jt, _ = end_effector_jacobians(model, q)
        vel[k] = Jt @ rate[k]
    return pos, vel


def end_effector_line(spec_or_model, start_xy, end_xy, duration: float, profile: str = "quintic",
                      samples: int = 401, elbow_up: bool = True) -> JointTrajectory:
    """A straight end-effector line of a two-link arm as a joint 'table' reference
    (:func:`flexarm.sim.trajectory.cartesian_line` with the arm's link lengths)."""
    spec = spec_or_model.spec if isinstance(spec_or_model, Model) else spec_or_model
    if spec.n_links != 2:
        raise OptionError("arm", f"{spec.n_links} links", "a straight end-effector line needs a two-link arm")
    lengths = tuple(float(link.length) for link in spec.links)
    return cartesian_line(start_xy, end_xy, lengths, duration, profile=profile, samples=samples,
                          elbow_up=elbow_up)


# --------------------------------------------------------------------------------------------
# measures of a run (Damaren Figs. 7-8)
# --------------------------------------------------------------------------------------------
def end_effector_errors(model: Model, trajectory: JointTrajectory, result) -> np.ndarray:
    """(nt, 2) end-effector tracking error ``F(theta, q_e) - F(theta_d, 0)`` of a simulated run
    (actual end effector against the rigid reference; Damaren's x- and y-tracking errors)."""
    rho_d, _ = rigid_end_effector(model, trajectory, result.t)
    return np.asarray(result.end_effector_xy) - rho_d


def oscillation_amplitude(t, x, period: float, t0: float = -np.inf, t1: float = np.inf) -> np.ndarray:
    """Largest deviation of ``x`` (nt,) or (nt, m) from its moving average over one ``period``
    (a high-pass that removes trends slower than the period and keeps the vibration at and
    above ``1/period``), over ``t0 + period <= t <= t1 - period``. Uniform samples ``t``."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    flat = x.ndim == 1
    x = x.reshape(t.size, -1)
    dt = float(t[1] - t[0])
    m = max(1, int(round(period / dt)))
    kernel = np.ones(m) / m
    lo, hi = max(t0, t[0]) + period, min(t1, t[-1]) - period
    window = (t >= lo) & (t <= hi)
    if not window.any():
        raise OptionError("window", f"[{t0}, {t1}] s", f"expected a window longer than two periods ({period:.4g} s)")
    out = np.empty(x.shape[1])
    for j in range(x.shape[1]):
        smooth = np.convolve(x[:, j], kernel, mode="same")
        out[j] = np.max(np.abs(x[window, j] - smooth[window]))
    return out[0] if flat else out
