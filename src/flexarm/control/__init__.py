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
from flexarm.sim.controller import Controller, arm_fingerprint
from flexarm.sim.trajectory import JointTrajectory
from flexarm.control.feedforward import (FeedforwardTable, default_times, end_effector_errors, end_effector_line,
                          oscillation_amplitude, reference_samples, rigid_end_effector,
                          rigid_inverse_dynamics, rigid_model, rigid_spec)
from flexarm.control.gains import (INERTIAS, Gains, joint_inertia, joint_pd_gains, joint_stiffness, mu_tip_gains,
                    rigid_closed_loop_poles, task_inertia)
from flexarm.control.shaping import (Shaper, arm_shaper, convolve, ei, mode_frequencies, multi_mode, residual_vibration,
                      shape_torque, shape_trajectory, shaper, zv, zvd)

__all__ = [
    "CONTROLLER_KINDS", "make_controller", "gain_configuration",
    "FeedforwardTable", "rigid_spec", "rigid_model", "rigid_inverse_dynamics", "default_times",
    "reference_samples", "rigid_end_effector", "end_effector_line", "end_effector_errors",
    "oscillation_amplitude",
    "Gains", "INERTIAS", "joint_inertia", "task_inertia", "mu_tip_gains", "joint_pd_gains",
    "joint_stiffness", "rigid_closed_loop_poles",
    "Shaper", "zv", "zvd", "ei", "shaper", "convolve", "multi_mode", "residual_vibration",
    "shape_trajectory", "shape_torque", "mode_frequencies", "arm_shaper",
]



def gain_configuration(trajectory: JointTrajectory) -> np.ndarray:
    """The configuration the gains are scheduled at: the reference's final angles ``theta_d``
    (Damaren: ``M_thth(theta_d, 0)`` at the L shape), its start for a spin-up."""
    if trajectory.profile == "table" and trajectory.values is not None:
        return np.asarray(trajectory.values, float)[-1].copy()
    if trajectory.profile == "spinup":
        return np.asarray(trajectory.theta0, float).copy()
    return np.asarray(trajectory.theta1, float).copy()


def make_controller(model: Model, trajectory: JointTrajectory, kind: str = "feedforward",
                    mu: float = 0.96, kp=None, kd=None, *, theta_gains=None,
                    kp_rate: float = 4.0, kd_rate: float = 8.0, inertia: str = "task",
                    bandwidth_hz: float = 1.0, zeta: float = 1.0,
                    feedforward: FeedforwardTable | None | bool = True, dt: float = 1e-3,
                    gravity_compensation: bool = False, torque_table=None) -> Controller:
    """A :class:`flexarm.sim.simulate.Controller` for ``simulate(model, trajectory, controller, ...)``.

    kind : 'none' (no torque), 'torque-table' (the joint torques of ``torque_table`` = (times
        (k,), torques (k, n)), linearly interpolated), 'feedforward' (rigid inverse dynamics
        only, Damaren Fig. 7), 'joint-pd' (plus
        ``Kp (theta_d - theta) + Kd (theta_d' - theta')``) or 'mu-tip' (plus Damaren eq. 39 with
        ``mu``, Fig. 8).
    kp, kd : gain matrices (2 x 2 Cartesian for 'mu-tip', n x n for 'joint-pd'; a vector means a
        diagonal). Default: :func:`mu_tip_gains` (kp_rate, kd_rate, inertia) or
        :func:`joint_pd_gains` (bandwidth_hz, zeta) at ``theta_gains`` (default
        :func:`gain_configuration`: the reference's final angles).
    feedforward : True (default: Damaren's rigid inverse dynamics along the trajectory, computed
        in the compiled loop, ``Controller.inverse_dynamics``), 'table' (the same sampled every
        ``dt`` by :func:`rigid_inverse_dynamics` and interpolated linearly), a FeedforwardTable
        to use instead (e.g. from :func:`shape_torque`), or False/None for none.
    gravity_compensation : joint PD only: add the gravity torque of the undeformed arm at the
        measured angles (off by default: the feedforward already carries gravity along theta_d).
    """
    if kind not in CONTROLLER_KINDS:
        raise OptionError("kind", repr(kind), f"expected one of {', '.join(CONTROLLER_KINDS)}")
    if kind == "none":
        return Controller(kind="none")
    if kind == "torque-table":
        if torque_table is None:
            raise OptionError("torque_table", "(missing)", "expected (times, torques) for kind 'torque-table'")
        return Controller(feedforward=tuple(torque_table), kind="torque-table")
    rigid = None
    if feedforward is True:
        rigid, table = rigid_model(model), None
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
        if kp is None or kd is None:
            g = joint_pd_gains(model, theta_g, bandwidth_hz, zeta)
            kp = g.Kp if kp is None else kp
            kd = g.Kd if kd is None else kd
        return Controller("joint-pd", Kp=np.asarray(kp, float), Kd=np.asarray(kd, float),
                          gravity_compensation=bool(gravity_compensation), feedforward=ff,
                          inverse_dynamics=rigid, kind="joint-pd", arm=arm_fingerprint(model))
    if not (np.isfinite(mu) and 0.0 <= mu <= 1.0):
        raise OptionError("mu", mu, "expected a mu in [0, 1] (Damaren eq. 3; his runs use 0.96)")
    if kp is None or kd is None:
        g = mu_tip_gains(model, theta_g, kp_rate, kd_rate, inertia)
        kp = g.Kp if kp is None else kp
        kd = g.Kd if kd is None else kd
    return Controller("mu-tip", Kp=np.asarray(kp, float), Kd=np.asarray(kd, float), mu=float(mu),
                      feedforward=ff, inverse_dynamics=rigid, kind="mu-tip",
                      arm=arm_fingerprint(model))
