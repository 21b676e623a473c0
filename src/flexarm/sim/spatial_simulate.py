"""Time simulation of spatial arms: the Python driver over the compiled spatial closed loop
(:mod:`flexarm.sim.spatial_loop`). :func:`flexarm.sim.simulate.simulate` hands a SpatialModel
here; the segments, the method switch ('auto'), the status messages and the records are the
planar driver's.
"""

from __future__ import annotations

from datetime import datetime, timezone

import numpy as np

from flexarm import __version__
from flexarm.arm.spec import dump_arm
from flexarm.choices import METHODS
from flexarm.engine.inputs import joint_angles, vector
from flexarm.engine.spatial_layout import make_work
from flexarm.engine.spatial_model import SpatialModel
from flexarm.engine.spatial_passes import position_pass
from flexarm.engine.kinematics import section_y_max
from flexarm.errors import OptionError
from flexarm.jit import njit
from flexarm.sim import simulate as planar
from flexarm.sim.controller import Controller
from flexarm.sim.results import Result
from flexarm.sim.segments import run_segments
from flexarm.sim.spatial_loop import (TIP_SIZE, integrate_spatial, integrate_spatial_radau,
                                      spatial_along_the_run, spatial_loop_args, spatial_rhs,
                                      spatial_rhs_jacobian, spatial_torques_along)
from flexarm.sim.trajectory import MIN_DURATION, JointTrajectory

__all__ = ["simulate_spatial", "spatial_state_scales", "spatial_deflection_ratios", "spatial_rows",
           "spatial_tip_deflections"]

COMPILED = {"dopri5": integrate_spatial, "radau": integrate_spatial_radau}


def spatial_state_scales(model: SpatialModel) -> np.ndarray:
    """A size per state entry of x = (q, v, W, D) (2 nq + 2,): 1 rad per joint, the link's
    length in m per elastic coordinate (the bending modes are normalised to unit RMS and the
    torsion shapes to a unit tip twist, so q_e times the length is a tip displacement), the same
    per second for the rates, 1 J for the two energy integrals (as
    :func:`flexarm.sim.simulate.state_scales`)."""
    q_scale = np.ones(model.nq)
    for i, link in enumerate(model.spec.links):
        q_scale[model.elastic_slice(i)] = link.length
    return np.concatenate([q_scale, q_scale, [1.0, 1.0]])


@njit(cache=True, native=True)
def _link_deflections(m, w, q_rows, n, out):
    """Each link's elastic tip displacement across its own axis over its length, per row."""
    for k in range(q_rows.shape[0]):
        position_pass(m, w, q_rows[k])
        for i in range(n):
            out[k, i] = np.sqrt(w.d[i, 1] ** 2 + w.d[i, 2] ** 2) / m.length[i]


def spatial_deflection_ratios(model: SpatialModel, q) -> np.ndarray:
    """(nt, n) |w_i(l_i)| / l_i: each link's elastic tip displacement in its own frame (both
    bending planes) as a fraction of its length, at every row of ``q`` (nt, nq)."""
    q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
    out = np.zeros((q.shape[0], model.n_links))
    _link_deflections(model.arrays, make_work(model.n_links, max(model.max_elastic, 1)), q,
                      model.n_links, out)
    return out


def _check_spatial_run(model, trajectory, controller, engine, base_motion, method) -> None:
    if base_motion is not None:
        raise OptionError("base_motion", "given", "expected None: a moving base is not "
                                                  "available on a spatial arm yet (flexarm docs spatial)")
    if engine != "engine":
        raise OptionError("engine", engine, "expected 'engine' on a spatial arm (the generated "
                                            "C code is planar)")
    if method not in METHODS:
        raise OptionError("method", method, f"expected one of {', '.join(METHODS)}")
    if trajectory is not None and not isinstance(trajectory, JointTrajectory):
        raise OptionError("trajectory", type(trajectory).__name__,
                          "expected a JointTrajectory (flexarm.sim.trajectory) or None")
    if controller is not None and not isinstance(controller, Controller):
        raise OptionError("controller", repr(controller), "expected a Controller: build one with "
                          "flexarm.control.make_controller(model, trajectory, kind)")
    rigid = None if controller is None else controller.inverse_dynamics
    if rigid is not None and not isinstance(rigid, SpatialModel):
        raise OptionError("controller", "with a planar rigid model", "expected a controller "
                          "built for this spatial arm by make_controller(model, ...)")


def _integrator(method: str, failures: list):
    """The compiled integrator of ``method``, the switching one (auto) or SciPy's BDF."""
    if method == "auto":
        return planar.Switching(integrate_spatial, integrate_spatial_radau)
    if method == "bdf":
        return planar._bdf_integrator(failures, spatial_rhs, spatial_rhs_jacobian)
    return COMPILED[method]


def simulate_spatial(model: SpatialModel, trajectory: JointTrajectory | None = None,
                     controller: Controller | None = None, t_end: float = 1.0,
                     dt_out: float = 1e-3, q0=None, v0=None, rtol: float | None = None,
                     atol: float | None = None, prescribed=None, max_steps: int = 10_000_000,
                     progress=None, method: str = "auto", callback=None,
                     control_rate: float = 1000.0,
                     max_deflection: float | None = planar.DIVERGENCE_LIMIT,
                     max_wall_s: float = 3600.0, engine: str = "engine",
                     base_motion=None) -> Result:
    """:func:`flexarm.sim.simulate.simulate` for a spatial arm (same parameters and Result;
    ``tip_xy`` and ``tip_rigid_xy`` are (nt, n, 3) world positions). Not yet on spatial arms:
    ``base_motion``, engine 'generated'."""
    _check_spatial_run(model, trajectory, controller, engine, base_motion, method)
    n = model.n_links
    if not (np.isfinite(t_end) and t_end >= MIN_DURATION):
        raise OptionError("t_end", t_end, f"expected a finite end time >= {MIN_DURATION:g} s")
    if not (np.isfinite(dt_out) and 0 < dt_out <= t_end):
        raise OptionError("dt_out", dt_out, f"expected an output step in (0, {t_end}] s")
    rtol = planar.DEFAULT_RTOL if rtol is None else rtol
    for name, tol in (("rtol", rtol), ("atol", atol)):
        if tol is not None and not (np.isfinite(tol) and 0 < tol < 1):
            raise OptionError(name, tol, "expected a tolerance in (0, 1)")
    planar._check_budgets(max_deflection, max_wall_s)
    q0 = (np.concatenate([joint_angles(model, None), np.zeros(model.nq - n)]) if q0 is None
          else vector(model, q0, "q0").copy())
    v0 = np.zeros(model.nq) if v0 is None else vector(model, v0, "v0").copy()
    controller = planar._with_callback_table(controller or Controller(), callback, control_rate, n)
    trajectory = trajectory or JointTrajectory("hold", q0[:n], q0[:n], 1.0)
    planar._check_trajectory(trajectory, n)
    prescribed = planar._check_prescribed(prescribed, n)
    args = spatial_loop_args(model, controller, trajectory, prescribed)
    t_out = planar.output_times(t_end, dt_out)
    x = np.concatenate([q0, v0, [0.0, 0.0]])
    atol_entries = (rtol * spatial_state_scales(model) if atol is None
                    else np.full(x.size, float(atol)))
    check = planar._divergence_check(model, max_deflection, x)
    failures: list = []
    integrate = _integrator(method, failures)
    jit_s = planar._warm_up(COMPILED.get(method, integrate_spatial), method, args, x, rtol,
                            atol_entries, spatial_torques_along)
    run = run_segments(integrate, args, x, t_out, trajectory.breakpoints, rtol, atol_entries,
                       max_steps, planar.integrator_carry(method, x.size), check, progress,
                       max_wall_s, **planar._digital_controller(
                           callback, control_rate, t_end, model, args, spatial_torques_along))
    x_all, steps, status, reached, beyond = run.rows, run.steps, run.status, run.reached, run.beyond
    t_all = t_out[: x_all.shape[0]]
    torques = np.concatenate(run.torques) if callback is not None else _torques(t_all, x_all, args, n)
    message = planar._status_message(model, status, reached, x_all, failures, method, beyond,
                                     max_deflection, max_wall_s)
    result = _result(model, t_all, x_all, torques, message)
    result.meta.update(
        steps=int(steps), wall_s=run.wall_s, cpu_s=run.cpu_s, jit_s=jit_s + run.jit_s, rtol=rtol,
        atol=float(atol) if atol is not None else atol_entries.tolist(), t_end=float(t_end),
        method=method, engine=engine, space="spatial",
        method_changes=[list(c) for c in getattr(integrate, "changes", [(0.0, method)])],
        controller=controller.name, feedback=controller.feedback,
        feedforward=controller.feedforward_kind, gains=controller.gains,
        trajectory=trajectory.profile, max_deflection=max_deflection,
        max_wall_s=float(max_wall_s), arm_file=dump_arm(model.spec), flexarm_version=__version__,
        date=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        options=planar._options_record(trajectory, controller, dict(
            method=method, engine=engine, rtol=rtol, atol=atol, t_end=float(t_end),
            dt_out=float(dt_out), max_steps=int(max_steps), max_deflection=max_deflection,
            max_wall_s=float(max_wall_s)), q0, v0, prescribed, callback, control_rate),
        move_end_s=float(max(trajectory.breakpoints, default=0.0)))
    return result


def _torques(t, x, args, n) -> np.ndarray:
    return planar._torques(t, x, args, n, spatial_torques_along)


def _root_curvatures(model: SpatialModel, q) -> np.ndarray:
    """(nt, n) in-plane bending curvature w_y''(0) at each link root (1/m)."""
    out = np.zeros((q.shape[0], model.n_links))
    for i, (in_plane, _) in enumerate(model.bases):
        if in_plane.n:
            o = model.q_offsets[i]
            out[:, i] = q[:, o:o + in_plane.n] @ in_plane.shapes([0.0], 2)[:, 0]
    return out


def spatial_rows(model: SpatialModel, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """At the states x (nt, 2 nq + 2): energies (nt, 3) and each link tip's deflected and rigid
    world positions (nt, n, 3)."""
    n, rows = model.n_links, x.shape[0]
    energies = np.zeros((rows, 3))
    tips, rigid = np.zeros((rows, n, TIP_SIZE)), np.zeros((rows, n, TIP_SIZE))
    spatial_along_the_run(model.arrays, make_work(n, max(model.max_elastic, 1)),
                          np.ascontiguousarray(x), n, energies, tips, rigid)
    return energies, tips, rigid


def spatial_tip_deflections(model: SpatialModel, q) -> np.ndarray:
    """(n, 3) each link tip's deflected less rigid world position at rest at q."""
    _, tips, rigid = spatial_rows(model, np.concatenate([q, np.zeros(model.nq + 2)])[None, :])
    return tips[0] - rigid[0]


def _result(model: SpatialModel, t, x, torques, status: str) -> Result:
    nq = model.nq
    energies, tips, rigid = spatial_rows(model, x)
    curvatures = _root_curvatures(model, x[:, :nq])
    y_max = np.nan_to_num(section_y_max(model), nan=0.0)
    return Result(t=t, q=x[:, :nq], v=x[:, nq: 2 * nq], tau=torques, work=x[:, 2 * nq],
                  dissipated=x[:, 2 * nq + 1], kinetic=energies[:, 0], elastic=energies[:, 1],
                  gravitational=energies[:, 2], tip_xy=tips, tip_rigid_xy=rigid,
                  root_strain=curvatures * y_max, root_curvature=curvatures,
                  q_names=list(model.q_names), status=status, meta={"arm": model.spec.name})
