"""``flexarm simulate``: a manoeuvre of the arm (:func:`flexarm.control.plan.plan_run` then
:func:`flexarm.sim.simulate.simulate`), its summary, files, plots and animation."""

from __future__ import annotations

import sys
import time
import warnings

from flexarm.choices import (CONTROLLER_KINDS, ENGINES, FEEDFORWARD_KINDS, METHODS, PROFILES,
                             SHAPER_KINDS, SPATIAL_TASKS, START_STATES)
from flexarm.cli.options import (Options, build_arm_model, check_output, gains, joint_coordinates,
                                 model_options, number, read_run_file, writing)
from flexarm.cli.text import dumps_json, format_table, load_arm_arg, out, report_files
from flexarm.errors import FlexarmError, OptionError

__all__ = ["register", "write_run_outputs", "shape_of", "progress_printer"]


SIMULATE_EPILOG = """\
examples:
  flexarm simulate damaren1998 --trajectory cycloidal --to 90,90deg --duration 5 --t-end 10
  flexarm simulate damaren1998 --trajectory cycloidal --to 90,90deg --duration 5 --t-end 10 \\
      --controller mu-tip --mu 0.96 --plot run.png --animate run.gif
  flexarm simulate bascetta_prototype --trajectory step --to 90,90deg --duration 1 --t-end 2 --json
  flexarm simulate damaren1998 --to 45,0deg --duration 2 --controller joint-pd --shaper zvd
  flexarm simulate my_arm.toml --run run.toml --out run.h5 --csv run.csv
  flexarm simulate damaren1998 --from 0,90deg --to-xy 0.2,0.7 --duration 3 --t-end 5 --controller mu-tip
  flexarm simulate spatial_waist --to 45,30,-30deg --duration 1 --t-end 2 --animate waist.gif
  flexarm simulate spatial_waist --to-xyz 0.3,0.3,0.5 --controller mu-tip --task pose --shaper zv

The joints move from the file's initial_theta (zero if absent) to --to in --duration seconds
(or, with --to-xy, the end effector moves along a straight line, two-link arms)
along the profile (quintic: Bascetta PP; step: Bascetta ST, bang-bang acceleration;
cycloidal: Damaren 1998 section 5), and the run lasts --t-end seconds.

Controllers: none (no torque), torque-table (--torque-table FILE.csv with columns
t,tau1..tauN), feedforward (rigid inverse dynamics), joint-pd (feedforward + joint PD; gains
--kp/--kd, or Kp = w^2 M, Kd = 2 zeta w M with M the joint inertia at the target and
w = 2 pi --bandwidth, zeta = --damping; by default the bandwidth is half the arm's first
joints-locked mode at the target, at most 2 Hz, and zeta 0.7: a PD faster than that mode
clamps the joints and leaves the links ringing; where gravity needs more (twice the
frequency at which the rigid arm would fall from the target, or the arm falls), the bandwidth
(1.5-3 x that frequency) and zeta (0.7-3) whose linearised loop, links included, decays
fastest), mu-tip (feedforward + Damaren eq. 39 with
--mu; default gains (4 rad/s)^2 and 8 rad/s times the task-space inertia at the target).
--feedforward none drops the rigid inverse dynamics from joint-pd and mu-tip: the plain PD
on the reference's angles and rates that other codes run.
--json names the controller, its feedback and its feedforward apart, and gives the gains
chosen and why ("gains": Kp, Kd, bandwidth_hz, zeta, rule); "residual_vibration_m" is the
largest distance of a link tip from its rest at the target after the move (on an arm that sags,
"residual_tip_deflection_m", from the rigid tip, includes the sag). --shaper zv|zvd|ei shapes the reference with the arm's
first unconstrained mode at the target configuration. --prescribe drives the joints exactly
along the reference instead (their torque is reported).

A run file (--run FILE.toml) may hold [trajectory] profile/from/to/to_xy/duration,
[controller] kind/mu/kp/kd/bandwidth_hz/damping/shaper/torque_table/gravity_compensation/feedforward and
[integrator] method/engine/rtol/atol/dt/t_end; options on the command line win. --json prints t_end,
steps, wall_s, energy_error_rms_percent, final_tip_xy_m, max_tip_deflection_m,
max_link_deflection_ratio (each link's largest tip deflection in its own frame over its length),
warnings and more. A link bending beyond 20 % of its length, past the small-deflection model's
range, gives a warning line on stderr (in the JSON: "warnings") that names the large-deflection
model: segments = N in the link's [[link]] table (flexarm docs large-deflection).

The default integrator (--method auto) runs Dormand-Prince and changes to Radau where the
step is held by stability (a PD on a light rotor, many modes); --method dopri5 or radau
forces one.

Spatial arms (space = "spatial", flexarm docs spatial) run the spatial engine's closed loop:
the tip positions are 3-D, mu-tip acts on the end effector's 3-D position (--kp/--kd: three
gains x, y, z) or with --task pose on its position and rotation (six gains), --to-xyz X,Y,Z
replaces --to-xy (the joints move to the rigid inverse kinematics of the point), --snapshots
and --animate draw in 3-D; --engine generated is not available yet.
"""


def register(add, arm_args) -> None:
    """Add ``simulate`` to the parser."""
    p = add("simulate", "simulate the arm through a manoeuvre", SIMULATE_EPILOG, command_simulate,
            docs=("simulation", "control", "large-deflection", "codegen"))
    arm_args(p)
    model_options(p)
    p.add_argument("--trajectory", choices=[p for p in PROFILES if p != "table"], default=None,
                   help="reference profile (default quintic)")
    p.add_argument("--from", dest="start", metavar="ANGLES",
                   help="initial joint coordinates (default: the file's initial_theta, or zero)")
    p.add_argument("--to", metavar="ANGLES", help="target joint coordinates, e.g. 90,90deg (m for a prismatic joint: 0.3m)")
    p.add_argument("--to-xy", metavar="X,Y", help="two-link arms: move the end effector along a "
                   "straight line to (X, Y) m (rigid inverse kinematics, elbow as at the start)")
    p.add_argument("--to-xyz", metavar="X,Y,Z", help="spatial arms: move the joints to where the "
                   "rigid arm's end effector is at (X, Y, Z) m (inverse kinematics nearest the "
                   "start; a joint-space move)")
    p.add_argument("--duration", metavar="T", help="manoeuvre duration in s (default 1)")
    p.add_argument("--t-end", metavar="S", help="simulated time in s (default 2 x duration)")
    p.add_argument("--controller", choices=CONTROLLER_KINDS, default=None, help="default joint-pd")
    p.add_argument("--torque-table", metavar="FILE.csv", help="t,tau1..tauN table (torque-table)")
    p.add_argument("--feedforward", choices=FEEDFORWARD_KINDS, default=None,
                   help="joint-pd, mu-tip: rigid = the rigid arm's inverse dynamics along the "
                        "reference (default); none = plain feedback (the PD other codes run)")
    p.add_argument("--kp", metavar="GAINS", help="joint-pd: N m/rad per joint; mu-tip: N/m (x, y)")
    p.add_argument("--kd", metavar="GAINS", help="joint-pd: N m s/rad per joint; mu-tip: N s/m")
    p.add_argument("--bandwidth", metavar="HZ", help="joint-pd gains: bandwidth (default: half "
                   "the first joints-locked mode, at most 2 Hz; under gravity at least 1.5x "
                   "the arm's gravity frequency, see above)")
    p.add_argument("--damping", metavar="ZETA", help="joint-pd gains: damping ratio (0.7; "
                   "under gravity see above)")
    p.add_argument("--mu", metavar="MU", help="mu-tip: the mu of Damaren eq. 3 (default: the one "
                   "whose linearised loop decays fastest; 0.96 on Damaren's arm)")
    p.add_argument("--task", choices=SPATIAL_TASKS, default=None,
                   help="mu-tip on a spatial arm: position = the 3-D tip (default); pose = its "
                        "position and rotation (--kp/--kd: six gains)")
    p.add_argument("--shaper", choices=SHAPER_KINDS, help="input shaper on the first mode")
    p.add_argument("--start", dest="start_state", choices=START_STATES, default="equilibrium",
                   help="equilibrium: the links start in their static sag under gravity and the "
                        "feedforward holds the flexible arm (default); undeformed: straight links")
    p.add_argument("--prescribe", action="store_true", help="drive the joints exactly along the reference")
    p.add_argument("--method", choices=METHODS, default=None,
                   help="integrator: auto = Dormand-Prince that switches to Radau where it "
                        "detects stiffness (default); dopri5 = compiled explicit Dormand-Prince "
                        "5(4); radau = compiled implicit Radau IIA 5, for stiff loops (a PD on a "
                        "light rotor, many modes); bdf = SciPy's BDF")
    p.add_argument("--engine", choices=ENGINES, default=None,
                   help="closed loop: engine = the compiled recursive kernels (default); "
                        "generated = the arm's generated C model and controller law (flexarm "
                        "codegen; generated and compiled once per arm, then cached; revolute "
                        "chains on a fixed base)")
    p.add_argument("--rtol", metavar="R", help="relative tolerance (default 3e-6: end effector "
                   "within 2.5e-6 m of a tight run on the bundled cases, flexarm docs simulation)")
    p.add_argument("--atol", metavar="A", help="absolute tolerance, every state entry (default: "
                   "rtol x 1 rad per joint angle, rtol x the link length per elastic coordinate)")
    p.add_argument("--dt", metavar="S", help="output sampling step in s (default 1e-3)")
    p.add_argument("--max-wall", metavar="S", default="3600",
                   help="wall-clock budget in s: the run stops (its rows kept) when spent (3600)")
    p.add_argument("--run", metavar="FILE.toml", help="run file with [trajectory], [controller], [integrator]")
    p.add_argument("--out", metavar="FILE.h5", help="save the run (HDF5, loads back losslessly)")
    p.add_argument("--csv", metavar="FILE.csv", help="export the run as CSV")
    p.add_argument("--plot", metavar="FILE.png", help="joint angles, rates, root strains, tip deflections")
    p.add_argument("--snapshots", metavar="FILE.png", help="the deformed arm at 8 instants")
    p.add_argument("--animate", metavar="FILE.gif", help="animation (GIF; MP4 where ffmpeg exists)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def _read_torque_table(option: str, path: str, n: int):
    """(times, torques) from a CSV file of rows t,tau1..tauN."""
    import numpy as np   # deferred (start-up of the commands that need no NumPy)

    try:
        with warnings.catch_warnings():   # an empty file: reported below, not as a UserWarning
            warnings.simplefilter("ignore", UserWarning)
            table = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
    except FileNotFoundError:
        raise OptionError(option, path, "no such file") from None
    except (OSError, ValueError) as exc:
        raise OptionError(option, path, f"expected numeric CSV rows t,tau1..tau{n} "
                                                  f"({str(exc).splitlines()[0]})") from None
    if table.size == 0:
        raise OptionError(option, path, f"expected rows t,tau1..tau{n}; the file has none")
    if table.shape[1] != n + 1:
        raise OptionError(option, path, f"expected {n + 1} columns t,tau1..tau{n}, "
                                                  f"got {table.shape[1]}")
    if not np.all(np.isfinite(table)) or np.any(np.diff(table[:, 0]) <= 0):
        raise OptionError(option, path, "expected finite values and increasing times")
    return table[:, 0], table[:, 1:]


def progress_printer(stream=None, clock=time.perf_counter, quiet_s: float = 5.0,
                     every_s: float = 5.0):
    """Progress of a long run on ``stream`` (stderr): a bar redrawn in place on a terminal,
    elsewhere (a log, a pipe) one line every ``every_s`` seconds; nothing for a run that ends
    within ``quiet_s`` seconds. The clock starts at the first call (``simulate`` calls it with 0
    once compiled, when the integration starts)."""
    stream = sys.stderr if stream is None else stream
    terminal = stream.isatty()
    started, last_line = [], [None]

    def show(fraction: float) -> None:
        started[:] = started or [clock()]
        elapsed = clock() - started[0]
        if elapsed < quiet_s and last_line[0] is None:
            return
        if terminal:
            bar = "#" * int(30 * fraction)
            stream.write(f"\r  simulating [{bar:<30}] {100 * fraction:5.1f} %  {elapsed:6.1f} s"
                         + ("\n" if fraction >= 1.0 else ""))
        elif last_line[0] is None or elapsed - last_line[0] >= every_s or fraction >= 1.0:
            stream.write(f"flexarm: simulating: {100 * fraction:.0f} % after {elapsed:.0f} s\n")
        else:
            return
        last_line[0] = elapsed
        stream.flush()

    return show


def run_options(model, options: Options) -> dict:
    """The keyword arguments of :func:`flexarm.control.plan.plan_run` from the command line and
    the run file, parsed (a bad value names the flag or the run-file key it came from)."""
    n = model.n_links
    o = options.origin
    get = options.get
    kind = get("--controller", "controller", "kind", "joint-pd")
    task = get("--task", "controller", "task", "position")
    size = _mu_tip_size(model, task) if kind == "mu-tip" else n
    duration = number(o("--duration"), get("--duration", "trajectory", "duration", 1.0), 0.0,
                      open_low=True)
    t_end = number(o("--t-end"), get("--t-end", "integrator", "t_end", 2 * duration), 0.0, 1e6,
                   open_low=True)
    start, to, to_xy = (get("--from", "trajectory", "from"), get("--to", "trajectory", "to"),
                        get("--to-xy", "trajectory", "to_xy"))
    to_xyz = get("--to-xyz", "trajectory", "to_xyz")
    kp, kd = get("--kp", "controller", "kp"), get("--kd", "controller", "kd")
    table = get("--torque-table", "controller", "torque_table")
    feedforward = get("--feedforward", "controller", "feedforward", "rigid")
    if feedforward not in FEEDFORWARD_KINDS:
        raise OptionError(o("--feedforward"), repr(feedforward),
                          f"expected one of {', '.join(FEEDFORWARD_KINDS)}")
    compensate = get("--gravity-compensation", "controller", "gravity_compensation", False)
    if not isinstance(compensate, bool):
        raise OptionError(o("--gravity-compensation"), repr(compensate), "expected true or false")
    dt = get("--dt", "integrator", "dt")
    mu = get("--mu", "controller", "mu")
    bandwidth = get("--bandwidth", "controller", "bandwidth_hz")
    damping = get("--damping", "controller", "damping")
    return dict(
        profile=get("--trajectory", "trajectory", "profile", "quintic"),
        start=None if start is None else joint_coordinates(o("--from"), start, model.joint_kinds),
        to=None if to is None else joint_coordinates(o("--to"), to, model.joint_kinds),
        to_xy=None if to_xy is None else _point(o("--to-xy"), to_xy),
        to_xyz=None if to_xyz is None else _point(o("--to-xyz"), to_xyz, 3), task=task,
        duration=duration, t_end=t_end, controller=kind,
        mu=None if mu is None else number(o("--mu"), mu, 0.0, 1.0),
        kp=None if kp is None else gains(o("--kp"), kp, size),
        kd=None if kd is None else gains(o("--kd"), kd, size),
        bandwidth_hz=None if bandwidth is None else number(o("--bandwidth"), bandwidth, 0.0, 1e4,
                                                           True),
        zeta=None if damping is None else number(o("--damping"), damping, 0.0, 10.0),
        gravity_compensation=compensate, rigid_feedforward=feedforward == "rigid", shaper=get("--shaper", "controller", "shaper"),
        torque_table=None if table is None else _read_torque_table(o("--torque-table"), table, n),
        prescribe=bool(get("--prescribe")),
        rtol=_tolerance(o("--rtol"), get("--rtol", "integrator", "rtol")),
        atol=_tolerance(o("--atol"), get("--atol", "integrator", "atol")),
        dt_out=None if dt is None else number(o("--dt"), dt, 0.0, t_end, True),
        method=get("--method", "integrator", "method", "auto"),
        start_state=get("--start"))


def _tolerance(option: str, value):
    """A tolerance in (0, 0.1], or None for simulate's default."""
    return None if value is None else number(option, value, 0.0, 0.1, True)


def _run_engine(options: Options) -> str:
    """The closed loop's engine (``simulate(engine=)``) from --engine or the run file's
    [integrator] engine."""
    engine = options.get("--engine", "integrator", "engine", "engine")
    if engine not in ENGINES:
        raise OptionError(options.origin("--engine"), repr(engine),
                          f"expected one of {', '.join(ENGINES)}")
    return engine


def _first_run_notice(method: str, spatial: bool = False) -> None:
    """Say so on a terminal when this run must compile the closed loop (the spatial one for a
    spatial arm) first (a fresh install; off a terminal the JSON's jit_s tells)."""
    from flexarm.jit import is_compiled

    if not sys.stderr.isatty():
        return
    module, loop = ("spatial_loop", "integrate_spatial") if spatial else ("closed_loop", "integrate_arm")
    loop += "_radau" if method == "radau" else ""
    if method != "bdf" and not is_compiled(module, loop):
        sys.stderr.write("flexarm: compiling the simulation kernels for this installation (once; "
                         "about 40 s of CPU; method auto compiles Radau alongside, in a second "
                         "process; 'flexarm warmup' does it ahead)\n")
        sys.stderr.flush()


def _recorded(chosen: dict, options: Options, args) -> dict:
    """The run's options as the user gave them (JSON-able, for the result file's meta)."""
    import numpy as np

    record = {key: value.tolist() if isinstance(value, np.ndarray) else value
              for key, value in chosen.items() if key != "torque_table"}
    record.update(torque_table=options.get("--torque-table", "controller", "torque_table"),
                  run_file=args.run, modes_per_link=args.modes_per_link,
                  motor_model=args.motor_model, stiffening=not args.no_stiffening,
                  max_wall_s=float(args.max_wall))
    return record


def _point(option: str, value, size: int = 2) -> list:
    items = str(value).split(",") if not isinstance(value, (list, tuple)) else list(value)
    if len(items) != size:
        raise OptionError(option, value, "expected " + ("two numbers X,Y" if size == 2 else
                                                        "three numbers X,Y,Z") + " in metres")
    return [number(option, item) for item in items]


def _mu_tip_size(model, task) -> int:
    """The number of mu-tip gains: 2 on a planar arm, 3 (position) or 6 (pose) on a spatial one."""
    if model.spec.space != "spatial":
        return 2
    return 6 if task == "pose" else 3


def _check_outputs(args) -> None:
    """Refuse unwritable output paths and wrong file kinds before the run, not after it."""
    for option in ("--out", "--csv", "--plot", "--snapshots", "--animate"):
        path = getattr(args, option.lstrip("-"))
        if path is not None:
            check_output(option, path)
    if args.animate is not None:     # an .mp4 needs ffmpeg: found now, before the run
        from flexarm.sim.plot import check_animation_path
        check_animation_path(args.animate, "--animate")


def _arm_model(spec, args):
    """The planar model (build_arm_model), or the spatial one for ``space = "spatial"``."""
    return build_arm_model(spec, args.modes_per_link, args.motor_model, not args.no_stiffening)


def command_simulate(args) -> int:
    from flexarm.control.plan import plan_run
    from flexarm.sim.simulate import simulate
    from flexarm.sim.summary import run_summary

    spec = load_arm_arg(args.arm, args.example)
    options = Options(args, read_run_file(args.run) if args.run else {}, args.run)
    _check_outputs(args)
    model = _arm_model(spec, args)
    try:
        chosen = run_options(model, options)
        plan = plan_run(model, **chosen)
        engine = _run_engine(options)
    except OptionError as error:
        raise options.renamed(error) from None
    if args.run:     # the run file's values the command line overrode are checked too
        in_file = options.file_only()
        try:
            run_options(model, in_file)
            _run_engine(in_file)
        except OptionError as error:
            raise in_file.renamed(error) from None
    progress = None if args.json and sys.stderr.isatty() else progress_printer()
    _first_run_notice(plan.settings["method"], spec.space == "spatial")
    result = simulate(model, plan.trajectory, plan.controller, prescribed=plan.prescribed,
                      progress=progress, max_wall_s=number("--max-wall", args.max_wall, 0.0,
                                                           open_low=True), engine=engine,
                      **plan.settings)
    result.meta["run_options"] = {**_recorded(chosen, options, args), "engine": engine}
    files = write_run_outputs(model, result, args.out, args.csv, args.plot, args.snapshots,
                              args.animate)
    summary = run_summary(model, result, plan.rest)
    if args.json:
        out(dumps_json({**summary, "files": files}))
    else:
        rows = [[key, value] for key, value in summary.items() if key != "warnings"]
        out(format_table(["quantity", "value"], rows))
        report_files(files)
        for warning in summary["warnings"]:
            sys.stderr.write(f"flexarm: warning: {warning}\n")
    if result.status != "ok":
        raise FlexarmError(f"simulate: {result.status}"
                           + (f" (the run up to then is in {args.out})" if args.out else ""))
    return 0


def write_run_outputs(model, result, results_file=None, csv_file=None, plot_file=None,
                      snapshots_file=None, animation_file=None) -> list[str]:
    """Save the run (HDF5, CSV) and draw it (plot, snapshots, animation) where paths are given;
    returns the paths written, in order."""
    title = f"{model.spec.name or 'arm'}: {result.meta['trajectory']}, {result.meta['controller']}"
    writers = (("--out", results_file, lambda path: _results().save_result(result, path)),
               ("--csv", csv_file, lambda path: _results().export_csv(result, path)),
               ("--plot", plot_file, lambda path: _plots().plot_run(result, path, title, model=model)),
               ("--snapshots", snapshots_file,
                lambda path: _snapshots(model, result, path, title)),
               ("--animate", animation_file, lambda path: _animate(model, result, path)))
    written = []
    for option, path, write in writers:
        if path:
            with writing(option):
                write(path)
            written.append(path)
    return written


def _results():
    """flexarm.sim.results, imported when a file is to be written."""
    from flexarm.sim import results

    return results


def _plots():
    """flexarm.sim.plot, imported when a picture is to be drawn."""
    from flexarm.sim import plot

    return plot


def _snapshots(model, result, path: str, title: str):
    """The planar snapshots, or the 3-D ones of a spatial arm."""
    if model.spec.space == "spatial":
        from flexarm.sim.spatial_plot import plot_spatial_snapshots
        return plot_spatial_snapshots(model, result, path, title=title)
    return _plots().plot_snapshots(result, shape_of(model), path, title=title)


def _animate(model, result, path: str) -> str:
    """The planar animation, or the 3-D one of a spatial arm."""
    from flexarm.sim.plot import animate_run

    if model.spec.space == "spatial":
        from flexarm.sim.spatial_plot import animate_spatial_run
        return animate_spatial_run(model, result, path)
    return animate_run(result, shape_of(model), path)


def shape_of(model):
    from flexarm.engine.kinematics import chain_polylines

    return lambda q: chain_polylines(model, q)
