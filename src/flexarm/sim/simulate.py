"""Time simulation of flexible arms: the Python driver over the compiled closed loop.

:func:`simulate` checks its arguments, packs the arm, controller and reference into the named
tuples of :mod:`flexarm.sim.closed_loop`, runs the compiled integrator segment by segment
(restarting where the reference jumps, at control ticks and at progress points) and returns a
:class:`flexarm.sim.results.Result`.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import replace
from datetime import datetime, timezone

import numpy as np

from flexarm import __version__
from flexarm.arm.spec import BaseMotion, dump_arm
from flexarm.choices import ENGINES, METHODS
from flexarm.engine import kinematics
from flexarm.engine.base_motion import pack_base_motion
from flexarm.engine.layout import BASE_STATE_SIZE
from flexarm.engine.dynamics import ILL_CONDITIONED, forward_dynamics, mass_matrix
from flexarm.engine.inputs import joint_angles, vector
from flexarm.engine.model import Model, make_data
from flexarm.engine.spatial_model import SpatialModel
from flexarm.errors import ModelError, OptionError
from flexarm.jit import has_disk_cache, is_compiled
from flexarm.sim import radau
from flexarm.sim.closed_loop import (GeneratedDynamics, GeneratedLaw, LoopArgs, ReferenceArgs,
                                     along_the_run, arm_rhs, integrate_arm, integrate_arm_radau,
                                     loop_dynamics, make_scratch, rhs_jacobian, torques_along)
from flexarm.sim.controller import FEEDBACKS, Controller, arm_fingerprint
from flexarm.sim.dopri5 import (STATUS_MAX_STEPS, STATUS_NONFINITE, STATUS_OK, STATUS_STIFF,
                                dopri5_workspace)
from flexarm.sim.results import Result
from flexarm.sim.segments import STATUS_DIVERGED, STATUS_WALL, one_segment_at_a_time, run_segments
from flexarm.sim.summary import deflection_ratio_map, deflection_ratios
from flexarm.sim.trajectory import MIN_DURATION, JointTrajectory

__all__ = ["Controller", "simulate", "FEEDBACKS", "METHODS", "loop_args", "state_scales",
           "default_atol", "DEFAULT_RTOL"]

MAX_OUTPUT_ROWS = 10_000_000
STATUS_SOLVER_FAILED = 9  # the SciPy path's own failure (message kept apart)

DIVERGENCE_LIMIT = 2.0
"""Default ``max_deflection``: a link's elastic tip deflection, in link lengths, past which a run
has diverged. An inextensible link's tip cannot move sideways by more than its length; a
small-deflection model that puts it at twice that describes no arm any more."""


COMPILED = {"dopri5": integrate_arm, "radau": integrate_arm_radau}

DEFAULT_RTOL = 3e-6
"""Default ``rtol``: the loosest value of the half-decade series (1 and 3 times a power of ten)
whose end-effector error against a tight run stays within a third of 1e-5 m on every bundled
case (table and rule in docs/simulation.md)."""

def state_scales(model: Model) -> np.ndarray:
    """A size per state entry of x = (q, v, W, D), (2 nq + 2,): 1 rad for a revolute joint, the
    link's length in m for a prismatic joint and for each elastic coordinate (q_e is a
    deflection in m: the modes are normalised to unit RMS), the same per second for the rates,
    1 J for the work and dissipation integrals."""
    q_scale = np.ones(model.nq)
    for body in model.bodies:
        if body.kind == "prismatic":
            q_scale[body.joint] = body.length
        q_scale[body.q_offset: body.q_offset + body.n_modes] = body.length
    return np.concatenate([q_scale, q_scale, [1.0, 1.0]])


def default_atol(model: Model, rtol: float) -> np.ndarray:
    """The default absolute tolerance (2 nq + 2,): ``rtol`` times each entry's size
    (:func:`state_scales`), so that an error of atol in any coordinate moves a link's tip by
    about rtol times a link length, however small the coordinate is at the moment."""
    return rtol * state_scales(model)


def integrator_carry(method: str, nx: int):
    """What one segment's integrator hands the next, and works in: the Radau or the
    Dormand-Prince workspace, the latter with the stiffness test on for 'auto' (SciPy's bdf
    ignores it; its warm-up compiles Dormand-Prince's kernel, as the one that holds the
    right-hand side)."""
    if method == "radau":
        return radau.radau_workspace(nx)
    return dopri5_workspace(nx, detect_stiffness=method == "auto")


class Switching:
    """Method 'auto': an integrate_arm look-alike that runs Dormand-Prince with Hairer's
    stiffness test and changes to Radau IIA for the rest of the run where the test reports the
    step held by stability (why one way only: docs/simulation.md). Radau is compiled (or
    loaded) only then.

    ``changes``: [(t, method), ...] from t = 0; ``jit_s``, ``jit_cpu_s``: seconds (wall, CPU)
    spent compiling Radau."""

    def __init__(self, dopri5=integrate_arm, radau=integrate_arm_radau):
        self.dopri5, self.radau = dopri5, radau
        self.changes: list = []
        self.jit_s = self.jit_cpu_s = 0.0
        self.workspace = None
        self.method = "dopri5"
        self.changes.append((0.0, "dopri5"))

    def _start_radau(self, args, x, t: float, rtol, atol) -> None:
        cpu, started = time.process_time(), time.perf_counter()
        wait_for_radau_aside()
        _compile_integrator(self.radau, "radau", args, x, rtol, atol)
        self.jit_s += time.perf_counter() - started
        self.jit_cpu_s += time.process_time() - cpu
        self.workspace = radau.radau_workspace(x.size)
        self.method = "radau"
        self.changes.append((float(t), "radau"))

    def __call__(self, args, x0, grids, offsets, first, last, rtol, atol, max_steps, soft_steps,
                 rows, carry, counts):
        """``carry``: Dormand-Prince's workspace, with the stiffness test on
        (:func:`integrator_carry` of 'auto'); Radau's is made when the test fires."""
        if self.method == "radau":
            return self.radau(args, x0, grids, offsets, first, last, rtol, atol, max_steps,
                              soft_steps, rows, self.workspace, counts)
        status, stopped, reached = self.dopri5(args, x0, grids, offsets, first, last, rtol, atol,
                                               max_steps, soft_steps, rows, carry, counts)
        if status != STATUS_STIFF:
            return status, stopped, reached
        # the segment again, by Radau: DP5's steps at its stability bound leave the stiff
        # components noisy at the tolerance's level, which Radau would then have to follow
        stiff = stopped
        spent, explicit = int(counts[first: stiff + 1, 1].sum()), int(counts[stiff, 1])
        start = rows[offsets[stiff]].copy()
        self._start_radau(args, start, grids[offsets[stiff]], rtol, atol)
        status, stopped, reached = self.radau(args, start, grids, offsets, stiff, last, rtol,
                                              atol, max_steps - spent, soft_steps, rows,
                                              self.workspace, counts)
        counts[stiff, 1] += explicit      # the stiff segment's steps: both methods'
        return status, stopped, reached


# the read end of a pipe whose writer is a process compiling aside (at most one of each kind)
_radau_aside: list = []
_post_processing_aside: list = []


def compile_radau_aside(args, x, rtol, atol) -> bool:
    """Method 'auto' on a fresh install: compile Radau in a background process while this one
    compiles and runs Dormand-Prince, so that a run found stiff waits only for what is left of
    Radau's compilation (about half a first run's compiling, on a machine with a core free).

    The process is forked (it compiles exactly this run's types) and writes Numba's disk cache,
    from which :class:`Switching` then loads Radau; if the run is not stiff it finishes on its
    own, and the next stiff run finds Radau compiled. Nothing is forked (False) where Radau is
    compiled already, where the cache is not on disk, on a platform without fork, or in a
    process running other threads (a fork copies only the calling thread)."""
    if _radau_aside or is_compiled("closed_loop", "integrate_arm_radau"):
        return False
    return _fork_aside(_radau_aside, lambda: _compile_integrator(integrate_arm_radau, "radau",
                                                                  args, x, rtol, atol))


def compile_post_processing_aside(model: Model, args, x) -> bool:
    """A fresh install: compile the post-processing (the torques and the energies and tips
    along the run) in a background process while this one compiles and runs the integration,
    which it does on two output rows of this run's types; :func:`simulate` waits for it before
    its own post-processing, which then loads from the disk cache (about 2.8 s of a first run's
    CPU, in parallel where a core is free). Forked under the same conditions as
    :func:`compile_radau_aside`."""
    if _post_processing_aside or (is_compiled("closed_loop", "torques_along")
                                  and is_compiled("closed_loop", "along_the_run")):
        return False
    rows, times = np.vstack([x, x]), np.array([0.0, 1e-3])
    return _fork_aside(_post_processing_aside, lambda: _result(
        model, args, times, rows, _torques(times, rows, args, model.n_links), ""))


def _fork_aside(pipes: list, work) -> bool:
    """Run ``work`` in a forked background process; ``pipes`` gets the read end of a pipe that
    closes when it ends. False (nothing forked) without a disk cache, fork, or with threads."""
    if not hasattr(os, "fork") or threading.active_count() > 1 or not has_disk_cache():
        return False
    read_end, write_end = os.pipe()
    child = os.fork()
    if child == 0:      # a child that forks the compiler and leaves, so that no zombie is left
        try:
            os.close(read_end)
            if os.fork() == 0:
                _compile_aside(work)
        finally:
            os._exit(0)
    os.close(write_end)
    os.waitpid(child, 0)
    pipes.append(read_end)
    return True


def _compile_aside(work) -> None:
    """The background compiler's work (its write end of the pipe closes when it exits)."""
    try:
        devnull = os.open(os.devnull, os.O_RDWR)
        for stream in (0, 1, 2):    # no output, and no pipe of the caller's held open
            os.dup2(devnull, stream)
        work()
    finally:
        os._exit(0)


def wait_for_radau_aside() -> None:
    """Wait until the background compilation of Radau, if one runs, has written the cache."""
    _wait_for(_radau_aside)


def wait_for_post_processing_aside() -> None:
    """Wait until the background compilation of the post-processing, if one runs, has ended."""
    _wait_for(_post_processing_aside)


def _wait_for(pipes: list) -> None:
    while pipes:
        read_end = pipes.pop()
        while os.read(read_end, 1):
            pass
        os.close(read_end)


# ---------------------------------------------------------------------------------------------
# the Python driver
# ---------------------------------------------------------------------------------------------
def loop_args(model: Model, controller: Controller, trajectory: JointTrajectory,
              prescribed=None, forward_dynamics=None, control_law=None,
              base_motion=None) -> LoopArgs:
    """Everything the compiled closed loop reads, packed (``prescribed``: joint indices;
    ``forward_dynamics``, ``control_law``: None for the engine, or the generated C functions,
    :func:`generated_functions`; ``base_motion``: a BaseMotion, None: the arm file's)."""
    n, nq = model.n_links, model.nq
    mask = np.zeros(n, dtype=np.bool_)
    if prescribed is not None:
        mask[list(prescribed)] = True
    return LoopArgs(*model.kernel_args, make_data(model).work, controller.pack(n),
                    ReferenceArgs(*trajectory.kernel_args()), make_scratch(n, nq),
                    loop_dynamics(nq, mask, forward_dynamics), control_law,
                    _moving(base_motion if base_motion is not None else model.spec.base_motion))


def _moving(motion: BaseMotion | None):
    """The packed base motion the closed loop reads, None on a fixed base."""
    packed = pack_base_motion(motion)
    return packed if packed.moving else None


def generated_functions(generated) -> tuple:
    """``(forward_dynamics, control_law)`` of :func:`loop_args` for a :func:`generated_model`
    (GeneratedDynamics and GeneratedLaw: the C functions' addresses, valid while ``generated``
    lives), or (None, None) for the engine's."""
    if generated is None:
        return None, None
    return (GeneratedDynamics(generated.address("forward_dynamics")),
            GeneratedLaw(generated.address("control_law")))


def generated_model(model: Model, controller: Controller | None = None):
    """The arm's generated and compiled C model with the controller's law
    (:func:`flexarm.codegen.compiled_model`: cached per arm, options and the controller's rigid
    model); OptionError naming ``engine`` for an arm the generator refuses."""
    from flexarm.codegen import compiled_model
    try:
        return compiled_model(model, rigid=controller and controller.inverse_dynamics)
    except ModelError as exc:
        raise OptionError("engine", "generated", f"expected 'engine' for this arm ({exc})") from None


def output_times(t_end: float, dt_out: float) -> np.ndarray:
    """The output grid 0, dt_out, ... ending at t_end (also where t_end is not a multiple)."""
    t_out = np.arange(0.0, t_end + 0.5 * dt_out, dt_out)
    t_out[-1] = min(t_out[-1], t_end)
    if t_out[-1] < t_end:
        t_out = np.append(t_out, t_end)
    return t_out


def simulate(model: Model, trajectory: JointTrajectory | None = None,
             controller: Controller | None = None, t_end: float = 1.0, dt_out: float = 1e-3,
             q0=None, v0=None, rtol: float | None = None, atol: float | None = None,
             prescribed=None, max_steps: int = 10_000_000, progress=None, method: str = "auto",
             callback=None, control_rate: float = 1000.0,
             max_deflection: float | None = DIVERGENCE_LIMIT, max_wall_s: float = 3600.0,
             engine: str = "engine", base_motion: BaseMotion | None = None) -> Result:
    """Simulate the arm from (q0, v0) to ``t_end`` and sample the run every ``dt_out`` seconds.

    Parameters
    ----------
    model : the arm (``build_model``), or a spatial arm (``build_spatial_model``: run by
        :func:`flexarm.sim.spatial_simulate.simulate_spatial`)
    trajectory : joint reference for the controller and for prescribed joints (hold q0 if None)
    controller : torques; default: no torque
    q0, v0 : (nq,) initial state; default: the file's ``initial_theta`` (or zero), at rest
    rtol, atol : integrator tolerances (per step, RMS norm). None: ``rtol`` =
        :data:`DEFAULT_RTOL` (3e-6), ``atol`` = rtol times each state entry's size
        (:func:`default_atol`); a number given for ``atol`` applies to every state entry
    prescribed : joint indices (0-based) driven exactly along the trajectory (e.g. the spin-up
        beam); the torque they need is reported in ``Result.tau``
    progress : optional callable ``progress(fraction)`` called with 0 when the integration
        starts (after compilation) and between segments
    method : 'auto' (the default: Dormand-Prince with Hairer's stiffness test, Radau from where
        the test finds the step held by stability, :class:`Switching`), 'dopri5' (compiled
        explicit Dormand-Prince 5(4)), 'radau' (compiled implicit Radau IIA of order 5,
        :mod:`flexarm.sim.radau`, for stiff arms: many modes, stiff feedback) or 'bdf' (SciPy's
        solve_ivp, driven from Python per step with the compiled right-hand side and
        finite-difference Jacobian)
    callback : optional Python controller ``callback(t, q, v) -> tau (n,)`` run at
        ``control_rate`` Hz with zero-order hold (a digital controller); its torque adds to the
        controller's (the integrator restarts at every control tick); ``Result.tau`` at a
        tick shows the torque held before it
    max_deflection : a link's elastic tip deflection (in its own length) past which the run
        stops as diverged (checked on the output rows; None: never)
    max_wall_s : wall-clock budget in s (checked between segments; the run stops when spent)
    engine : 'engine' (the compiled recursive kernels, the default) or 'generated' (the arm's
        generated C forward dynamics and controller law, :func:`generated_model`; prescribed
        joints and the post-processing stay on the engine's kernels; revolute chains on a
        fixed base only)
    base_motion : the prescribed motion of the base frame (a vehicle), a
        :class:`flexarm.arm.spec.BaseMotion`; None: the arm file's ``[base.motion]`` (or a fixed
        base). q, v and the controller live in the base frame; energies and tips in
        ``Result`` are the world's, and ``Result.work`` includes the work of the ground on the
        arm, so that E(t) - E(0) = work - dissipated still holds (docs/dynamics.md section 13)

    Returns
    -------
    Result with status 'ok'; 'diverged at t = ... s: ...' (a link's deflection passed
    ``max_deflection``, the rows up to the first one beyond are kept); or 'stopped at t = ...
    s: ...' naming what failed (non-finite state, step or wall-clock budget; the rows up to
    that time are kept).
    """
    if isinstance(model, SpatialModel):
        from flexarm.sim.spatial_simulate import simulate_spatial
        return simulate_spatial(model, trajectory, controller, t_end=t_end, dt_out=dt_out, q0=q0,
                                v0=v0, rtol=rtol, atol=atol, prescribed=prescribed,
                                max_steps=max_steps, progress=progress, method=method,
                                callback=callback, control_rate=control_rate,
                                max_deflection=max_deflection, max_wall_s=max_wall_s,
                                engine=engine, base_motion=base_motion)
    _check_kinds(model, trajectory, controller)
    n = model.n_links
    if not (np.isfinite(t_end) and t_end >= MIN_DURATION):
        raise OptionError("t_end", t_end, f"expected a finite end time >= {MIN_DURATION:g} s")
    if not (np.isfinite(dt_out) and 0 < dt_out <= t_end):
        raise OptionError("dt_out", dt_out, f"expected an output step in (0, {t_end}] s")
    rtol = DEFAULT_RTOL if rtol is None else rtol
    for name, tol in (("rtol", rtol), ("atol", atol)):
        if tol is not None and not (np.isfinite(tol) and 0 < tol < 1):
            raise OptionError(name, tol, "expected a tolerance in (0, 1)")
    if method not in METHODS:
        raise OptionError("method", method, f"expected one of {', '.join(METHODS)}")
    if engine not in ENGINES:
        raise OptionError("engine", engine, f"expected one of {', '.join(ENGINES)}")
    _check_budgets(max_deflection, max_wall_s)
    if t_end / dt_out > MAX_OUTPUT_ROWS:
        raise OptionError("dt_out", dt_out, f"expected at most {MAX_OUTPUT_ROWS:.0e} output rows "
                                          f"(t_end / dt = {t_end / dt_out:.3g}); raise the step")
    q0 = _initial_q(model, q0)
    v0 = _initial_vector(model, v0, "v0")
    controller = _with_callback_table(controller or Controller(), callback, control_rate, n)
    trajectory = trajectory or JointTrajectory("hold", q0[:n], q0[:n], 1.0)
    _check_trajectory(trajectory, n)
    prescribed = _check_prescribed(prescribed, n)
    base_motion = _check_base_motion(model, base_motion, engine)
    generated = generated_model(model, controller) if engine == "generated" else None  # alive
    args = loop_args(model, controller, trajectory, prescribed, *generated_functions(generated),
                     base_motion)
    t_out = output_times(t_end, dt_out)
    x = np.concatenate([q0, v0, [0.0, 0.0]])
    if not np.all(np.isfinite(x)):
        raise ModelError("initial state: expected finite q0 and v0")
    _check_mass_matrix(model, q0)
    atol_entries = default_atol(model, rtol) if atol is None else np.full(x.size, float(atol))
    compile_post_processing_aside(model, args, x)
    if method == "auto":
        compile_radau_aside(args, x, rtol, atol_entries)
    check = _divergence_check(model, max_deflection, x)
    jit_s = _warm_up(COMPILED.get(method, integrate_arm), method, args, x, rtol, atol_entries)
    failures: list = []
    integrate = Switching() if method == "auto" else COMPILED.get(method) or _bdf_integrator(failures)
    run = run_segments(integrate, args, x, t_out, trajectory.breakpoints, rtol, atol_entries,
                       max_steps, integrator_carry(method, x.size), check, progress, max_wall_s,
                       **_digital_controller(callback, control_rate, t_end, model, args))
    x_all, steps, status, reached, beyond = run.rows, run.steps, run.status, run.reached, run.beyond
    t_all = t_out[: x_all.shape[0]]
    wait_for_post_processing_aside()
    torques = np.concatenate(run.torques) if callback is not None else _torques(t_all, x_all, args, n)
    message = _status_message(model, status, reached, x_all, failures, method, beyond,
                              max_deflection, max_wall_s)
    result = _result(model, args, t_all, x_all, torques, message)
    # steps: accepted + rejected steps; for bdf, SciPy's right-hand-side evaluations
    # atol: the number given, or the entries of the default (state order q, v, W, D)
    atol_record = float(atol) if atol is not None else atol_entries.tolist()
    result.meta.update(steps=int(steps), wall_s=run.wall_s, cpu_s=run.cpu_s, jit_s=jit_s + run.jit_s,
                       rtol=rtol, atol=atol_record,
                       t_end=float(t_end), method=method, engine=engine,
                       method_changes=[list(c) for c in getattr(integrate, "changes", [(0.0, method)])],
                       controller=controller.name,
                       feedback=controller.feedback, feedforward=controller.feedforward_kind,
                       gains=controller.gains,
                       trajectory=trajectory.profile, max_deflection=max_deflection,
                       max_wall_s=float(max_wall_s),
                       arm_file=dump_arm(replace(model.spec, base_motion=base_motion)),
                       flexarm_version=__version__,
                       date=datetime.now(timezone.utc).isoformat(timespec="seconds"),
                       options=_options_record(trajectory, controller, dict(
                           method=method, engine=engine, rtol=rtol, atol=atol, t_end=float(t_end),
                           dt_out=float(dt_out), max_steps=int(max_steps),
                           max_deflection=max_deflection, max_wall_s=float(max_wall_s)),
                           q0, v0, prescribed, callback, control_rate),
                       move_end_s=float(max(trajectory.breakpoints, default=0.0)))
    return result


def _options_record(trajectory, controller, integrator, q0, v0, prescribed, callback,
                    control_rate) -> dict:
    """Every option of the run, JSON-able (``Result.meta['options']``)."""
    def listed(value):
        return None if value is None else np.asarray(value, float).tolist()

    return {
        "trajectory": {"profile": trajectory.profile, "theta0": listed(trajectory.theta0),
                       "theta1": listed(trajectory.theta1), "duration": float(trajectory.duration),
                       **{key: listed(getattr(trajectory, key))
                          for key in ("times", "values", "rates", "accels")}},
        "controller": {"kind": controller.name, "feedback": controller.feedback,
                       "Kp": listed(controller.Kp), "Kd": listed(controller.Kd),
                       "mu": float(controller.mu),
                       "gravity_compensation": bool(controller.gravity_compensation),
                       "feedforward": controller.feedforward_kind, "arm": controller.arm,
                       "callback": callback is not None,
                       "control_rate_hz": float(control_rate) if callback is not None else None},
        "integrator": integrator,
        "initial": {"q0": listed(q0), "v0": listed(v0),
                    "prescribed": None if prescribed is None else list(map(int, prescribed))},
    }


def _bdf_integrator(failures: list, rhs=arm_rhs, difference_jacobian=rhs_jacobian):
    """A batched integrator over scipy.integrate.solve_ivp's BDF on the compiled
    right-hand side ``rhs`` and its ``difference_jacobian`` (the planar loop's by default).

    Its step count is SciPy's number of right-hand-side evaluations (SciPy reports no step
    count), and the budget ``max_steps`` is not enforced; a solver failure's message is appended
    to ``failures``."""
    from scipy.integrate import solve_ivp

    def integrate(args, x0, grid, rtol, atol, max_steps, x_out, carry):
        f0 = np.empty(x0.size)
        jac = np.empty((x0.size, x0.size))

        def fun(t, x):
            out = np.empty(x.size)
            rhs(t, x, args, out)
            return out

        def jacobian(t, x):
            rhs(t, x, args, f0)
            difference_jacobian(t, x.copy(), args, f0, jac)   # (it moves x's entries in place)
            return jac

        solution = solve_ivp(fun, (grid[0], grid[-1]), x0, method="BDF", t_eval=grid, rtol=rtol,
                             atol=atol, jac=jacobian)
        written = solution.y.shape[1]
        x_out[:written] = solution.y.T
        finite = np.all(np.isfinite(x_out[:written]), axis=1)
        if not finite.all():
            written = int(np.argmin(finite))
        reached = float(grid[max(written, 1) - 1])
        if solution.status == 0 and written == grid.size:
            return STATUS_OK, written, int(solution.nfev), 0, reached
        failures.append(solution.message if finite.all() else "the state became non-finite")
        return STATUS_SOLVER_FAILED, max(written, 1), int(solution.nfev), 0, reached

    return one_segment_at_a_time(integrate)


def _with_callback_table(controller: Controller, callback, control_rate: float,
                         n: int) -> Controller:
    """The controller with a one-row feedforward table that holds the callback's torque (as it
    is, without a callback)."""
    if callback is None:
        return controller
    if not (np.isfinite(control_rate) and control_rate > 0):
        raise OptionError("control_rate", control_rate, "expected a rate > 0 Hz")
    if controller.feedforward is not None:
        raise OptionError("callback", "with a feedforward table",
                          "expected one of them: the callback's torque is held in the table")
    return replace(controller, feedforward=(np.zeros(1), np.zeros((1, n))))


def _digital_controller(callback, control_rate: float, t_end: float, model, args,
                        along=torques_along) -> dict:
    """:func:`flexarm.sim.segments.run_segments`' keywords for the Python controller
    ``callback`` (none without one): its ticks, the hold of its torque, its torques' rows."""
    if callback is None:
        return {}
    n = args.scratch.tau.size
    return dict(ticks=_control_ticks(t_end, control_rate),
                hold=lambda t, x: _hold_callback_torque(callback, t, x, model, args),
                torques_at=lambda times, rows: _torques(times, rows, args, n, along))


def _control_ticks(t_end: float, control_rate: float) -> tuple:
    count = int(np.floor(t_end * control_rate + 1e-9))
    return tuple(np.arange(1, count + 1) / control_rate)


def _hold_callback_torque(callback, t: float, x: np.ndarray, model: Model, args) -> None:
    """Call the user's controller at a tick and hold its torque in the feedforward table."""
    nq, n = model.nq, model.n_links
    tau = np.asarray(callback(float(t), x[:nq].copy(), x[nq: 2 * nq].copy()), dtype=float)
    if tau.shape != (n,) or not np.all(np.isfinite(tau)):
        raise ModelError(f"controller callback at t = {t:.6g} s returned {tau.tolist()!r}: "
                         f"expected {n} finite joint torques")
    args.control.ff_torques[0, :] = tau   # held in the feedforward table (1, n)


def _warm_up(integrate, method, args, x0, rtol, atol, along=torques_along) -> float:
    """Compile (or load from the disk cache) the integrator and ``along``, the torques at the
    output rows; returns the seconds, so that ``wall_s`` measures the run alone."""
    started = time.perf_counter()
    _compile_integrator(integrate, method, args, x0, rtol, atol)
    _torques(np.zeros(1), x0[None, :], args, args.scratch.tau.size, along)
    return time.perf_counter() - started


def _compile_integrator(integrate, method, args, x0, rtol, atol) -> None:
    """Compile (or load) the integrator for these arguments' types with one step."""
    integrate(args, x0.copy(), np.array([0.0, 1e-9]), np.array([0, 2], dtype=np.int64), 0, 1,
              rtol, atol, 1, 1, np.empty((2, x0.size)), integrator_carry(method, x0.size),
              np.zeros((1, 2), dtype=np.int64))


def _initial_vector(model: Model, value, name: str) -> np.ndarray:
    return np.zeros(model.nq) if value is None else vector(model, value, name).copy()


def _initial_q(model: Model, q0) -> np.ndarray:
    if q0 is not None:
        return _initial_vector(model, q0, "q0")
    return np.concatenate([joint_angles(model, None), np.zeros(model.nq - model.n_links)])


def _check_trajectory(trajectory: JointTrajectory, n: int) -> None:
    """The compiled loop writes one reference per joint: the sizes must agree."""
    sizes = {trajectory.theta0.size, trajectory.theta1.size}
    for table in (trajectory.values, trajectory.rates, trajectory.accels):
        if table is not None:
            sizes.add(np.shape(table)[1] if np.ndim(table) == 2 else -1)
    if sizes != {n}:
        raise OptionError("trajectory", f"{trajectory.theta0.size} joints",
                          f"expected {n} (one reference per joint of the arm)")


def _check_prescribed(prescribed, n: int):
    if prescribed is None:
        return None
    joints = list(prescribed)
    if not all(isinstance(j, (int, np.integer)) and not isinstance(j, bool) and 0 <= j < n
               for j in joints):
        raise OptionError("prescribed", joints, f"expected joint indices 0..{n - 1}")
    return joints


def _check_kinds(model, trajectory, controller) -> None:
    """The model, reference and controller are flexarm objects, the controller for this arm."""
    if not isinstance(model, Model):
        raise OptionError("model", type(model).__name__,
                          "expected a Model (flexarm.engine.model.build_model(spec))")
    if trajectory is not None and not isinstance(trajectory, JointTrajectory):
        raise OptionError("trajectory", type(trajectory).__name__,
                          "expected a JointTrajectory (flexarm.sim.trajectory) or None")
    if controller is not None and not isinstance(controller, Controller):
        raise OptionError("controller", repr(controller), "expected a Controller: build one with "
                          "flexarm.control.make_controller(model, trajectory, kind)")
    if controller is not None and controller.arm and controller.arm != arm_fingerprint(model):
        raise OptionError("controller", f"designed for {controller.arm}",
                          f"expected a controller for this arm ({arm_fingerprint(model)}): build "
                          f"it with make_controller(model, ...) for the model you simulate")


def _check_base_motion(model: Model, base_motion, engine: str) -> BaseMotion | None:
    """The base motion of the run: the argument, else the arm file's; refused with the
    generated engine (its C code knows a fixed base only)."""
    if base_motion is not None and not isinstance(base_motion, BaseMotion):
        raise OptionError("base_motion", repr(base_motion),
                          "expected a flexarm.arm.spec.BaseMotion or None (the arm file's)")
    motion = base_motion if base_motion is not None else model.spec.base_motion
    if engine == "generated" and pack_base_motion(motion).moving:
        raise OptionError("engine", engine, "expected 'engine' for an arm on a moving base "
                          "(the generated C code has a fixed base)")
    return motion


def _check_budgets(max_deflection, max_wall_s) -> None:
    if max_deflection is not None and not (np.isfinite(max_deflection) and max_deflection > 0):
        raise OptionError("max_deflection", max_deflection,
                          "expected a finite number of link lengths > 0 (or None: never stop)")
    if not (max_wall_s > 0):   # inf is allowed: no budget
        raise OptionError("max_wall_s", max_wall_s, "expected a wall-clock budget > 0 s")


def _check_mass_matrix(model: Model, q0: np.ndarray) -> None:
    """Refuse an arm whose mass matrix at q0 is too ill-conditioned to factor (a link of 1e9 kg
    beside one of 0.1 kg), with its condition number, before the run fails at t = 0."""
    data = make_data(model)
    if np.linalg.cond(mass_matrix(model, data, q0)) > ILL_CONDITIONED:
        zeros = np.zeros(model.nq)
        forward_dynamics(model, data, q0, zeros, zeros[: model.n_links])  # raises if it fails


def _divergence_check(model, limit, x0: np.ndarray):
    """``check(times, rows)``: (time, link, ratio, row) of the first row where a link's tip
    deflection passes ``limit`` link lengths, or None; already run once (on x0, the result
    unused) so that what it loads is loaded before the run's clock starts."""
    linear = deflection_ratio_map(model, x0.size)   # a product per row where the map is linear

    def check(times, rows):
        if limit is None or rows.shape[0] == 0:
            return None
        ratios = np.abs(rows @ linear if linear is not None
                        else deflection_ratios(model, rows[:, : model.nq]))
        over = np.flatnonzero(ratios.ravel() > limit)    # (a flat test: cheaper than any(axis=1))
        if over.size == 0:
            return None
        row = int(over[0]) // ratios.shape[1]
        link = int(np.argmax(ratios[row]))
        return float(times[row]), link, float(ratios[row, link]), row
    check(np.zeros(1), x0[None, :])
    return check


def _status_message(model: Model, status: int, reached: float, x_all: np.ndarray,
                    failures: list, method: str, beyond=None, max_deflection=None,
                    max_wall_s=None) -> str:
    if status == STATUS_OK:
        return "ok"
    if status == STATUS_DIVERGED:
        t, link, ratio, _ = beyond
        return (f"diverged at t = {t:.6g} s: link {link + 1}'s tip deflection reached "
                f"{ratio:.4g} times its length, past the limit of {max_deflection:g} (an "
                f"inextensible link cannot deflect by more than its length): the run left the "
                f"model's range")
    if status == STATUS_WALL:
        return f"stopped at t = {reached:.6g} s: wall-clock budget of {max_wall_s:g} s spent"
    if status == STATUS_SOLVER_FAILED:
        return f"stopped at t = {reached:.6g} s: the implicit solver failed: {failures[-1]}"
    if status == STATUS_MAX_STEPS:
        advice = "the arm may be too stiff for the explicit integrator: try method 'radau', " \
            "a looser rtol or fewer modes" if method == "dopri5" else "try a looser rtol or fewer modes"
        return f"stopped at t = {reached:.6g} s: step budget spent ({advice})"
    last = x_all[-1]
    nq = model.nq
    worst = int(np.argmax(np.abs(last[:nq] / (1.0 + np.abs(x_all[0, :nq])))))
    what = "the state became non-finite" if status == STATUS_NONFINITE else "the step size collapsed"
    return (f"stopped at t = {reached:.6g} s: {what}; the largest coordinate was "
            f"{model.q_names[worst]} = {last[worst]:.4g}" + _conditioning_note(model, last[:nq]))


def _conditioning_note(model: Model, q: np.ndarray) -> str:
    """Why a run may have failed: the mass matrix at its last state is too ill-conditioned
    (nothing said for a spatial arm)."""
    if not isinstance(model, Model):
        return ""
    try:
        condition = np.linalg.cond(mass_matrix(model, make_data(model), q))
    except (ModelError, np.linalg.LinAlgError):
        return ""
    if not condition > ILL_CONDITIONED:
        return ""
    return (f"; the mass matrix there has condition number {condition:.2g} (above "
            f"{ILL_CONDITIONED:.0e}), too ill-conditioned to factor in double precision")


def _torques(t, x, args, n, along=torques_along) -> np.ndarray:
    out = np.zeros((t.size, n))
    along(t, x, args, out)
    return out


def _result(model: Model, args, t, x, torques, status: str) -> Result:
    n, nq = model.n_links, model.nq
    q, v = x[:, :nq], x[:, nq: 2 * nq]
    energies, tips, rigid = np.zeros((t.size, 3)), np.zeros((t.size, n, 4)), np.zeros((t.size, n, 4))
    along_the_run(*model.kernel_args, args.base, t, x, energies, tips, rigid,
                  np.zeros(BASE_STATE_SIZE))
    y_max = kinematics.section_y_max(model)
    y_max = np.where(np.isfinite(y_max), y_max, 0.0)
    curvatures = kinematics.root_curvatures(model, q)
    return Result(t=t, q=q, v=v, tau=torques, work=x[:, 2 * nq], dissipated=x[:, 2 * nq + 1],
                  kinetic=energies[:, 0], elastic=energies[:, 1], gravitational=energies[:, 2],
                  tip_xy=tips[:, :, :2].copy(), tip_rigid_xy=rigid[:, :, :2].copy(),
                  root_strain=curvatures * y_max, root_curvature=curvatures, q_names=list(model.q_names),
                  status=status, meta={"arm": model.spec.name})
