"""A run from choices a person makes: the reference (profile, start, target or end-effector line,
duration), the controller (kind, gains, mu, shaper) and the integrator settings, as the arguments
of :func:`flexarm.sim.simulate.simulate`.

``plan_run`` is what ``flexarm simulate`` and ``flexarm demo`` call; its parameters are the
library's names (``t_end``, ``dt_out``, ``bandwidth_hz``), and a bad value raises an
:class:`flexarm.errors.OptionError` naming that parameter.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


from flexarm.choices import (CONTROLLER_KINDS, METHODS, PROFILES, SHAPER_KINDS, SPATIAL_TASKS,
                             START_STATES)
from flexarm.control import end_effector_line, make_controller
from flexarm.engine.inputs import joint_angles
from flexarm.engine.dynamics import gravity_forces
from flexarm.engine.kinematics import end_effector, tip_positions
from flexarm.engine.model import make_data
from flexarm.engine.model import Model
from flexarm.engine.spatial_model import SpatialModel
from flexarm.errors import ModelError, OptionError
from flexarm.sim.controller import Controller
from flexarm.linear.state_space import static_equilibrium
from flexarm.sim.trajectory import JointTrajectory

# the shapers and the spatial engine's statics are imported where a run asks for them
# (start-up: a planar run without a shaper never loads them)

__all__ = ["RunPlan", "plan_run", "LINE_PROFILES"]

LINE_PROFILES = ("quintic", "step", "cycloidal")
"""Profiles that can time a straight end-effector line."""


@dataclass(frozen=True)
class RunPlan:
    """What :func:`flexarm.sim.simulate.simulate` needs: ``simulate(model, plan.trajectory,
    plan.controller, prescribed=plan.prescribed, **plan.settings)``; ``rest`` (n, 2): each link
    tip's deflection (deflected less rigid tip, m, world axes) in the static equilibrium at the
    reference's final angles, what the residual vibration is measured from (zero without
    gravity; :func:`flexarm.sim.summary.run_summary`)."""
    trajectory: JointTrajectory
    controller: Controller
    prescribed: list | None
    settings: dict = field(default_factory=dict)
    rest: np.ndarray | None = None


def plan_run(model: Model, *, profile: str = "quintic", start=None, to=None, to_xy=None,
             to_xyz=None, duration: float = 1.0, t_end: float | None = None, controller: str = "joint-pd",
             mu: float | None = None, kp=None, kd=None, bandwidth_hz: float | None = None,
             zeta: float | None = None,
             gravity_compensation: bool = False, rigid_feedforward: bool = True,
             shaper: str | None = None, torque_table=None,
             prescribe: bool = False, rtol: float | None = None, atol: float | None = None,
             dt_out: float | None = None, method: str = "auto",
             start_state: str = "equilibrium", task: str = "position") -> RunPlan:
    """Plan a run of ``model``.

    Parameters
    ----------
    profile : one of ``PROFILES`` (quintic: Bascetta PP; step: Bascetta ST; cycloidal: Damaren
        section 5)
    start, to : (n,) joint angles (rad; default: the file's initial_theta, and no motion)
    to_xy : (2,) end-effector goal (m) of a straight line instead of ``to`` (two-link arms)
    to_xyz : (3,) end-effector goal (m) of a spatial arm instead of ``to``: the joints move to
        the rigid arm's inverse kinematics solution nearest ``start``
        (:func:`flexarm.control.spatial.spatial_inverse_kinematics`; a joint-space move, not a
        straight line)
    duration, t_end : manoeuvre and simulated time (s; ``t_end`` defaults to 2 x duration)
    controller : one of ``CONTROLLER_KINDS``; its options ``mu``, ``kp``, ``kd`` (matrices),
        ``bandwidth_hz``, ``zeta`` (joint PD; None: :func:`flexarm.control.default_joint_pd_gains`,
        from the arm's first joints-locked mode), ``gravity_compensation``, ``torque_table``
        ((times, torques)), ``rigid_feedforward`` (joint-pd and mu-tip: the rigid arm's inverse
        dynamics along the reference, default True; False: plain feedback on the reference)
    shaper : an input shaper (``SHAPER_KINDS``) on the arm's first mode at the target
    prescribe : drive every joint exactly along the reference
    rtol, atol, dt_out, method : integrator settings (``dt_out`` defaults to min(1 ms, t_end);
        None and 'auto': :func:`flexarm.sim.simulate.simulate`'s defaults)
    start_state : 'equilibrium' (default: the links start in their static equilibrium under
        gravity at ``start``, and the rigid feedforward is corrected to the flexible arm's holding
        torques, so an arm at rest stays at rest) or 'undeformed' (q_e = 0)
    task : mu-tip on a spatial arm: 'position' (the 3-D tip) or 'pose' (position and rotation)
    """
    n = model.n_links
    spatial = isinstance(model, SpatialModel)
    _check_space(spatial, to_xy, to_xyz, task)
    start = joint_angles(model, start, "start")
    t_end = 2.0 * duration if t_end is None else t_end
    trajectory = (_reference(model, profile, start, to, to_xy, duration) if to_xyz is None
                  else _spatial_reference(model, profile, start, to, to_xyz, duration))
    if shaper is not None:
        if shaper not in SHAPER_KINDS:
            raise OptionError("shaper", shaper, f"expected one of {', '.join(SHAPER_KINDS)}")
        from flexarm.control.shaping import arm_shaper, shape_trajectory

        trajectory = shape_trajectory(trajectory, arm_shaper(model, shaper, trajectory, at="target"))
    if method not in METHODS:
        raise OptionError("method", method, f"expected one of {', '.join(METHODS)}")
    if start_state not in START_STATES:
        raise OptionError("start_state", start_state, f"expected one of {', '.join(START_STATES)}")
    at_rest = start_state == "equilibrium" and _sags(model)
    equilibrium = _spatial_statics()[0] if spatial else static_equilibrium
    q0 = equilibrium(model, start) if at_rest else np.concatenate([start, np.zeros(model.nq - n)])
    settings = dict(rtol=rtol, atol=atol, t_end=t_end, method=method, q0=q0,
                    dt_out=min(1e-3, t_end) if dt_out is None else dt_out)
    law = _controller(model, trajectory, controller, mu=mu, kp=kp, kd=kd,
                      bandwidth_hz=bandwidth_hz, zeta=zeta, torque_table=torque_table,
                      gravity_compensation=gravity_compensation,
                      rigid_feedforward=rigid_feedforward, task=task)
    if at_rest and law.inverse_dynamics is not None:
        law = _with_flexible_holding_torques(model, trajectory, law)
    # the reference's end is evaluated (a compiled kernel, loaded from the cache) only if needed
    rest = rest_deflections(model, trajectory(float(t_end))[0] if _sags(model) else None)
    return RunPlan(trajectory, law, list(range(n)) if prescribe else None, settings, rest)


def rest_deflections(model: Model | SpatialModel, theta) -> np.ndarray:
    """(n, 2) (spatial arms: (n, 3)) each link tip's deflection (deflected less rigid tip, m) in
    the static equilibrium under gravity at theta (zeros where nothing sags; theta may then be
    None)."""
    spatial = isinstance(model, SpatialModel)
    if not _sags(model):
        return np.zeros((model.n_links, 3 if spatial else 2))
    if spatial:
        from flexarm.sim.spatial_simulate import spatial_tip_deflections

        return spatial_tip_deflections(model, _spatial_statics()[0](model, theta))
    q = static_equilibrium(model, theta)
    return tip_positions(model, q) - tip_positions(model, q, deflected=False)


def _check_space(spatial: bool, to_xy, to_xyz, task) -> None:
    """The Cartesian target and the mu-tip task that this kind of arm takes."""
    if spatial and to_xy is not None:
        raise OptionError("to_xy", repr(to_xy), "expected to_xyz (x, y, z) on a spatial arm")
    if not spatial and to_xyz is not None:
        raise OptionError("to_xyz", repr(to_xyz), "expected to_xy (x, y) on a planar arm")
    if task not in SPATIAL_TASKS:
        raise OptionError("task", repr(task), f"expected one of {', '.join(SPATIAL_TASKS)}")


def _spatial_reference(model: SpatialModel, profile: str, start, to, to_xyz,
                       duration) -> JointTrajectory:
    """The joint reference from start to the rigid inverse kinematics of the point to_xyz."""
    if profile not in PROFILES:
        raise OptionError("profile", profile, f"expected one of {', '.join(PROFILES)}")
    if to is not None:
        raise OptionError("to_xyz", list(np.ravel(to_xyz)), "give either to (joint angles) or "
                                                            "to_xyz, not both")
    goal = np.asarray(to_xyz, float).reshape(-1)
    if goal.size != 3 or not np.all(np.isfinite(goal)):
        raise OptionError("to_xyz", list(np.ravel(to_xyz)), "expected three numbers x, y, z in metres")
    from flexarm.control.spatial import spatial_inverse_kinematics

    try:
        target = spatial_inverse_kinematics(model, goal, start)
    except ModelError as error:
        raise OptionError("to_xyz", goal.tolist(), f"expected a point the arm reaches ({error})") from None
    return JointTrajectory(profile, start, target, duration)


def _spatial_statics():
    """(static equilibrium, holding torques, workspace maker) of a spatial arm."""
    from flexarm.control.spatial import spatial_holding_torques, spatial_static_equilibrium
    from flexarm.engine.spatial_dynamics import make_spatial_data

    return spatial_static_equilibrium, spatial_holding_torques, make_spatial_data


def _sags(model: Model) -> bool:
    """Gravity acts and some link can bend."""
    return model.nq > model.n_links and bool(np.any(model.gravity != 0.0))


def holding_torques(model: Model, theta, data=None) -> tuple[np.ndarray, np.ndarray]:
    """Joint torques that hold the arm at rest at ``theta`` (n,): of the flexible arm in its
    static equilibrium under gravity, and of the rigid (undeformed) arm."""
    data = make_data(model) if data is None else data
    q_rigid = np.concatenate([theta, np.zeros(model.nq - model.n_links)])
    flexible = gravity_forces(model, data, static_equilibrium(model, theta, data))
    rigid = gravity_forces(model, data, q_rigid)
    return flexible[: model.n_links], rigid[: model.n_links]


def _with_flexible_holding_torques(model: Model, trajectory: JointTrajectory, law: Controller,
                                  samples: int = 41) -> Controller:
    """Add to the rigid inverse dynamics feedforward the difference between the flexible and the
    rigid arm's holding torques along the reference (sampled, interpolated linearly): exact at
    rest, a quasi-static correction while moving (Morris & Madani's static offset u_0)."""
    end = max(trajectory.breakpoints, default=0.0)
    times = np.linspace(0.0, end, samples) if end > 0.0 else np.zeros(1)
    if isinstance(model, SpatialModel):
        _, holding, make_workspace = _spatial_statics()
    else:
        holding, make_workspace = holding_torques, make_data
    data = make_workspace(model)
    correction = np.array([np.subtract(*holding(model, trajectory(t)[0], data)) for t in times])
    if law.feedforward is not None:     # a table already there: add the two on a common grid
        table_times, table = (np.asarray(a, float) for a in law.feedforward)
        grid = np.union1d(times, table_times)
        correction = _resample(times, correction, grid) + _resample(table_times, table, grid)
        times = grid
    return replace(law, feedforward=(times, correction))


def _resample(times, table, grid) -> np.ndarray:
    """Columns of ``table`` (k, n) at ``grid``, linearly interpolated, held outside."""
    return np.column_stack([np.interp(grid, times, column) for column in table.T])


def _reference(model: Model, profile: str, start, to, to_xy, duration) -> JointTrajectory:
    """The joint reference: start -> to, or the straight end-effector line to to_xy."""
    if profile not in PROFILES:
        raise OptionError("profile", profile, f"expected one of {', '.join(PROFILES)}")
    if to_xy is None:
        target = start.copy() if to is None else joint_angles(model, to, "to")
        return JointTrajectory(profile, start, target, duration)
    if to is not None:
        raise OptionError("to_xy", list(to_xy), "give either to (joint angles) or to_xy, not both")
    goal = np.asarray(to_xy, float).reshape(-1)
    if goal.size != 2 or not np.all(np.isfinite(goal)):
        raise OptionError("to_xy", list(np.ravel(to_xy)), "expected two numbers x, y in metres")
    if profile not in LINE_PROFILES:
        raise OptionError("profile", profile,
                          f"an end-effector line is timed by {', '.join(LINE_PROFILES)}")
    q = np.zeros(model.nq)
    q[: model.n_links] = start
    return end_effector_line(model, end_effector(model, q, deflected=False), goal, duration,
                             profile, elbow_up=model.n_links != 2 or start[1] >= 0)


def _controller(model: Model, trajectory: JointTrajectory, kind: str, *, mu, kp, kd,
                bandwidth_hz, zeta, torque_table, gravity_compensation,
                rigid_feedforward, task) -> Controller:
    if kind not in CONTROLLER_KINDS:
        raise OptionError("controller", kind, f"expected one of {', '.join(CONTROLLER_KINDS)}")
    if not isinstance(rigid_feedforward, bool):
        raise OptionError("rigid_feedforward", repr(rigid_feedforward), "expected True or False")
    if not rigid_feedforward and kind not in ("joint-pd", "mu-tip"):
        raise OptionError("rigid_feedforward", "False", f"the feedforward of controller {kind!r} "
                          f"cannot be turned off; expected controller 'joint-pd' or 'mu-tip'")
    if torque_table is not None and kind != "torque-table":
        raise OptionError("torque_table", "given", f"a torque table is the 'torque-table' "
                          f"controller's input; expected controller 'torque-table', not {kind!r}")
    if task != "position" and kind != "mu-tip":
        raise OptionError("task", repr(task), f"the task is the mu-tip output's; expected "
                          f"controller 'mu-tip', not {kind!r}")
    return make_controller(model, trajectory, kind, mu=mu, kp=kp, kd=kd, bandwidth_hz=bandwidth_hz,
                           zeta=zeta, gravity_compensation=gravity_compensation,
                           torque_table=torque_table, feedforward=rigid_feedforward, task=task)
