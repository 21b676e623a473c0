"""Control of flexible arms: rigid inverse dynamics feedforward, joint PD and Damaren's mu-tip PD,
and input shaping (ZV, ZVD, EI). See docs/control.md.

>>> from flexarm.control import make_controller, rigid_inverse_dynamics, zv, shape_trajectory
>>> controller = make_controller(model, trajectory, kind="mu-tip", mu=0.96)
>>> result = simulate(model, trajectory, controller, t_end=10.0)

The controllers are :class:`flexarm.sim.simulate.Controller` objects: the torque is the rigid
inverse dynamics table (interpolated linearly) plus the feedback, all evaluated inside the
compiled closed loop.
"""

from __future__ import annotations

import numpy as np

from flexarm.choices import CONTROLLER_KINDS
from flexarm.errors import OptionError
from flexarm.engine.model import Model
from flexarm.engine.spatial_model import SpatialModel
from flexarm.sim.controller import Controller, arm_fingerprint
from flexarm.sim.trajectory import JointTrajectory
from flexarm.control.feedforward import (FeedforwardTable, default_times, end_effector_errors, end_effector_line,
                          oscillation_amplitude, reference_samples, rigid_end_effector,
                          rigid_inverse_dynamics, rigid_model, rigid_spec)
from flexarm.control.gains import (INERTIAS, Gains, default_joint_pd_gains, default_mu, joint_inertia,
                                   default_mu_tip_rate, divergence_rate,
                                   joint_pd_gains, mu_tip_closed_loop_growth,
                                   joint_stiffness, mu_tip_gains, rigid_closed_loop_poles, task_inertia)

__all__ = [
    "CONTROLLER_KINDS", "make_controller", "gain_configuration",
    "FeedforwardTable", "rigid_spec", "rigid_model", "rigid_inverse_dynamics", "default_times",
    "reference_samples", "rigid_end_effector", "end_effector_line", "end_effector_errors",
    "oscillation_amplitude",
    "Gains", "INERTIAS", "joint_inertia", "task_inertia", "mu_tip_gains", "joint_pd_gains",
    "default_joint_pd_gains", "default_mu", "default_mu_tip_rate", "divergence_rate",
    "mu_tip_closed_loop_growth", "joint_stiffness", "rigid_closed_loop_poles",
    "Shaper", "zv", "zvd", "ei", "shaper", "convolve", "multi_mode", "residual_vibration",
    "shape_trajectory", "shape_torque", "mode_frequencies", "arm_shaper",
]

_SHAPING = ("Shaper", "zv", "zvd", "ei", "shaper", "convolve", "multi_mode", "residual_vibration",
            "shape_trajectory", "shape_torque", "mode_frequencies", "arm_shaper")


def __getattr__(name: str):
    """The input shapers, imported on first use (PEP 562): a run without one never loads them."""
    if name in _SHAPING:
        from flexarm.control import shaping

        value = getattr(shaping, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'flexarm.control' has no attribute {name!r}")



def gain_configuration(trajectory: JointTrajectory) -> np.ndarray:
    """The configuration the gains are scheduled at: the reference's final angles ``theta_d``
    (Damaren: ``M_thth(theta_d, 0)`` at the L shape), its start for a spin-up."""
    if trajectory.profile == "table" and trajectory.values is not None:
        return np.asarray(trajectory.values, float)[-1].copy()
    if trajectory.profile == "spinup":
        return np.asarray(trajectory.theta0, float).copy()
    return np.asarray(trajectory.theta1, float).copy()


def make_controller(model: Model, trajectory: JointTrajectory, kind: str = "feedforward",
                    mu: float | None = None, kp=None, kd=None, *, theta_gains=None,
                    kp_rate: float | None = None, kd_rate: float | None = None, inertia: str = "task",
                    bandwidth_hz: float | None = None, zeta: float | None = None,
                    feedforward: FeedforwardTable | None | bool = True, dt: float = 1e-3,
                    gravity_compensation: bool = False, torque_table=None,
                    task: str = "position") -> Controller:
    """A :class:`flexarm.sim.simulate.Controller` for ``simulate(model, trajectory, controller, ...)``.

    kind : 'none' (no torque), 'torque-table' (the joint torques of ``torque_table`` = (times
        (k,), torques (k, n)), linearly interpolated), 'feedforward' (rigid inverse dynamics
        only, Damaren Fig. 7), 'joint-pd' (plus
        ``Kp (theta_d - theta) + Kd (theta_d' - theta')``) or 'mu-tip' (plus Damaren eq. 39 with
        ``mu``, Fig. 8; None: :func:`default_mu`, the mu whose linearised loop decays fastest:
        Damaren's 0.96 on his arm).
    kp, kd : gain matrices (2 x 2 Cartesian for 'mu-tip', 3 x 3 on a spatial arm's 3-D tip
        position; n x n for 'joint-pd'; a vector means a diagonal). Default: :func:`mu_tip_gains` (kp_rate, kd_rate, inertia; rates None:
        Damaren's 4 and 8 rad/s, raised to 2 sigma and 4 sigma where gravity makes the arm fall
        at the rate sigma > 2 1/s, :func:`default_mu_tip_rate`) or
        :func:`default_joint_pd_gains` (bandwidth_hz, zeta; where None, half the first
        joints-locked mode, at most 2 Hz, and 0.7) at ``theta_gains`` (default
        :func:`gain_configuration`: the reference's final angles). ``Controller.gains`` records
        which gains were chosen and why.
    feedforward : True (default: Damaren's rigid inverse dynamics along the trajectory, computed
        in the compiled loop, ``Controller.inverse_dynamics``), 'table' (the same sampled every
        ``dt`` by :func:`rigid_inverse_dynamics` and interpolated linearly), a FeedforwardTable
        to use instead (e.g. from :func:`shape_torque`), or False/None for none.
    gravity_compensation : joint PD only: add the gravity torque of the undeformed arm at the
        measured angles (off by default: the feedforward already carries gravity along theta_d).
    task : mu-tip on a spatial arm: 'position' (the 3-D tip, default) or 'pose' (position and
        rotation, 6 x 6 gains; docs/spatial.md section 10)
    """
    if kind not in CONTROLLER_KINDS:
        raise OptionError("kind", repr(kind), f"expected one of {', '.join(CONTROLLER_KINDS)}")
    if kind == "none":
        return Controller(kind="none")
    if kind == "torque-table":
        if torque_table is None:
            raise OptionError("torque_table", "(missing)", "expected (times, torques) for kind 'torque-table'")
        return Controller(feedforward=tuple(torque_table), kind="torque-table")
    spatial = isinstance(model, SpatialModel)
    if spatial:     # the spatial gain rules, loaded only for a spatial arm
        from flexarm.control.spatial import (default_spatial_joint_pd_gains, default_spatial_mu,
                                            rigid_spatial_model, spatial_mu_tip_gains)
    if spatial and (isinstance(feedforward, str) or inertia != "task"):
        raise OptionError("feedforward" if isinstance(feedforward, str) else "inertia",
                          repr(feedforward if isinstance(feedforward, str) else inertia),
                          "expected the defaults on a spatial arm (True; 'task')")
    rigid = None
    if feedforward is True:
        rigid, table = (rigid_spatial_model(model) if spatial else rigid_model(model)), None
    elif isinstance(feedforward, str) and feedforward == "table":
        table = rigid_inverse_dynamics(model, trajectory, dt=dt)
    elif feedforward is None or feedforward is False:
        table = None
    elif isinstance(feedforward, FeedforwardTable):
        table = feedforward
    else:
        table = FeedforwardTable(*feedforward)
    ff = None if table is None else table.as_tuple()
    if table is not None and table.n_joints != model.n_links:
        raise OptionError("feedforward", f"{table.n_joints} joints", f"expected {model.n_links}")
    if trajectory.theta0.size != model.n_links:
        raise OptionError("trajectory", f"{trajectory.theta0.size} joints",
                          f"expected {model.n_links} joints")
    if kind == "feedforward":
        return Controller("none", feedforward=ff, inverse_dynamics=rigid, kind="feedforward",
                          arm=arm_fingerprint(model))
    theta_g = gain_configuration(trajectory) if theta_gains is None else np.asarray(theta_gains, float)
    if kind == "joint-pd":
        default_gains = default_spatial_joint_pd_gains if spatial else default_joint_pd_gains
        kp, kd, record = _chosen(default_gains(model, theta_g, bandwidth_hz, zeta)
                                 if kp is None or kd is None else None, kp, kd)
        return Controller("joint-pd", Kp=kp, Kd=kd,
                          gravity_compensation=bool(gravity_compensation), feedforward=ff,
                          inverse_dynamics=rigid, kind="joint-pd", gains=record,
                          arm=arm_fingerprint(model))
    if mu is not None and not (np.isfinite(mu) and 0.0 <= mu <= 1.0):
        raise OptionError("mu", mu, "expected a mu in [0, 1] (Damaren eq. 3; his runs use 0.96)")
    if task != "position" and not spatial:
        raise OptionError("task", repr(task), "expected 'position': the pose task is a spatial "
                          "arm's (a planar arm's mu-tip output follows its number of links)")
    gains = (spatial_mu_tip_gains(model, theta_g, kp_rate, kd_rate, task) if spatial
             else mu_tip_gains(model, theta_g, kp_rate, kd_rate, inertia))
    if spatial:
        _check_task_gains(task, kp, kd)
    kp, kd, record = _chosen(gains if kp is None or kd is None else None, kp, kd)
    if mu is None:
        mu, record["mu_rule"] = (default_spatial_mu if spatial else default_mu)(
            model, theta_g, *(np.diag(k) if k.ndim == 1 else k for k in (kp, kd)))
    record["mu"] = float(mu)
    return Controller("mu-tip", Kp=kp, Kd=kd, mu=float(mu), feedforward=ff,
                      inverse_dynamics=rigid, kind="mu-tip", gains=record,
                      arm=arm_fingerprint(model))


def _check_task_gains(task: str, kp, kd) -> None:
    """Given mu-tip gains of a spatial arm have the task's size (3 position, 6 pose)."""
    size = 6 if task == "pose" else 3
    for name, gain in (("kp", kp), ("kd", kd)):
        if gain is not None and np.shape(gain)[:1] != (size,):
            raise OptionError(name, f"{np.shape(gain)} gains", f"expected {size} gains (or a "
                              f"{size} x {size} matrix) for task {task!r}")


def _chosen(default: Gains | None, kp, kd):
    """(Kp, Kd, record): the given gains where given, else the default's, and how they came."""
    Kp = np.asarray(default.Kp if kp is None else kp, float)
    Kd = np.asarray(default.Kd if kd is None else kd, float)
    record = default.record() if default is not None else {"bandwidth_hz": None, "zeta": None}
    given = [name for name, gain in (("Kp", kp), ("Kd", kd)) if gain is not None]
    if given:
        record["rule"] = " and ".join(given) + " given" + (
            f"; {record['rule']}" if default is not None else "")
    record.update(Kp=(np.diag(Kp) if Kp.ndim == 1 else Kp).tolist(),
                  Kd=(np.diag(Kd) if Kd.ndim == 1 else Kd).tolist())
    return Kp, Kd, record
