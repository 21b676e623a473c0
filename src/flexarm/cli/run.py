"""The ``flexarm simulate``, ``flexarm modes`` and ``flexarm demo`` subcommands (a thin layer)."""

from __future__ import annotations

import os
import sys
import time
import tomllib
from dataclasses import replace

import numpy as np

from flexarm.errors import ArmFileError, FlexarmError, OptionError
from flexarm.arm.spec import MAX_MODES, ArmSpec, validate_arm

TRAJECTORIES = ("quintic", "step", "cycloidal", "spinup", "hold")
CONTROLLERS = ("none", "torque-table", "feedforward", "joint-pd", "mu-tip")
SHAPERS = ("zv", "zvd", "ei")
RUN_FILE_KEYS = {
    "trajectory": {"profile", "from", "to", "to_xy", "duration"},
    "controller": {"kind", "mu", "kp", "kd", "bandwidth_hz", "damping", "shaper", "torque_table",
                   "gravity_compensation"},
    "integrator": {"rtol", "atol", "dt", "t_end", "method"},
}

SIMULATE_EPILOG = """\
examples:
  flexarm simulate damaren1998 --trajectory cycloidal --to 90,90deg --duration 5 --t-end 10
  flexarm simulate damaren1998 --trajectory cycloidal --to 90,90deg --duration 5 --t-end 10 \\
      --controller mu-tip --mu 0.96 --plot run.png --animate run.gif
  flexarm simulate bascetta_prototype --trajectory step --to 90,90deg --duration 1 --t-end 2 --json
  flexarm simulate damaren1998 --to 45,0deg --duration 2 --controller joint-pd --shaper zvd
  flexarm simulate my_arm.toml --run run.toml --out run.h5 --csv run.csv
  flexarm simulate damaren1998 --from 0,90deg --to-xy 0.2,0.7 --duration 3 --t-end 5 --controller mu-tip

The joints move from the file's initial_theta (zero if absent) to --to in --duration seconds
(or, with --to-xy, the end effector moves along a straight line, two-link arms)
along the profile (quintic: Bascetta PP; step: Bascetta ST, bang-bang acceleration;
cycloidal: Damaren 1998 section 5), and the run lasts --t-end seconds.

Controllers: none (no torque), torque-table (--torque-table FILE.csv with columns
t,tau1..tauN), feedforward (rigid inverse dynamics), joint-pd (feedforward + joint PD; gains
--kp/--kd or a --bandwidth with --damping, scaled by the joint inertia at the target),
mu-tip (feedforward + Damaren eq. 39 with --mu; default gains (4 rad/s)^2 and 8 rad/s times
the task-space inertia at the target). --shaper zv|zvd|ei shapes the reference with the arm's
first unconstrained mode at the target configuration. --prescribe drives the joints exactly
along the reference instead (their torque is reported).

A run file (--run FILE.toml) may hold [trajectory] profile/from/to/to_xy/duration,
[controller] kind/mu/kp/kd/bandwidth_hz/damping/shaper/torque_table/gravity_compensation and
[integrator] method/rtol/atol/dt/t_end; options on the command line win. --json prints t_end,
steps, wall_s, energy_error_rms_percent, final_tip_xy_m, max_tip_deflection_m,
max_link_deflection_ratio (each link's largest tip deflection in its own frame over its length),
warnings and more. A link bending beyond 20 % of its length, past the small-deflection model's
range, gives a warning line on stderr (in the JSON: "warnings").

Stiff loops (a PD on a light rotor, many modes) hold the explicit default to tiny steps: use
--method radau, fastest at loose tolerances (--rtol 1e-5 or 1e-4).
"""

MODES_EPILOG = """\
examples:
  flexarm modes damaren1998 --theta 0,90deg
  flexarm modes damaren1998 --theta 0,90deg --joints locked --json
  flexarm modes bascetta_prototype --theta 0,0 --motor-model approximate
  flexarm modes oakley_cannon --theta 0,90deg --modes-per-link 4 --plot modes.png
  flexarm modes damaren1998 --theta 0,90deg --export arm.mat     # A, B, C, D for MATLAB

Unconstrained modes (--joints free, Damaren eq. 5-7: the joints are free, the rigid modes at
zero frequency are left out) or constrained modes (--joints locked). --json prints
frequencies_hz (vibration modes, ascending), theta_rad, damping ratios and J_alpha, the
endpoint-node measure of Damaren eq. 33 (free joints).
"""

DEMO_EPILOG = """\
examples:
  flexarm demo --out demo-output

Runs flexarm on the bundled Damaren 1998 arm: checks it, analyses link 1 as a cantilever,
computes the unconstrained modes in the L shape, and simulates the L-shape manoeuvre of
section 5 (cycloidal, T = 5 s, 10 s) with mu-tip PD. Prints a summary and writes the plots
(beam.png, modes.png, run.png, snapshots.png, run.gif) and the run (run.h5) into --out.
"""


def register(add, arm_args) -> None:
    """Add the subcommands to the parser (``add`` and ``arm_args`` come from cli.build_parser)."""
    p = add("simulate", "simulate the arm through a manoeuvre", SIMULATE_EPILOG, command_simulate)
    arm_args(p)
    _model_options(p)
    p.add_argument("--trajectory", choices=TRAJECTORIES, default=None,
                   help="reference profile (default quintic)")
    p.add_argument("--from", dest="start", metavar="ANGLES",
                   help="initial joint angles (default: the file's initial_theta, or zero)")
    p.add_argument("--to", metavar="ANGLES", help="target joint angles, e.g. 90,90deg")
    p.add_argument("--to-xy", metavar="X,Y", help="two-link arms: move the end effector along a "
                   "straight line to (X, Y) m (rigid inverse kinematics, elbow as at the start)")
    p.add_argument("--duration", metavar="T", help="manoeuvre duration in s (default 1)")
    p.add_argument("--t-end", metavar="S", help="simulated time in s (default 2 x duration)")
    p.add_argument("--controller", choices=CONTROLLERS, default=None, help="default joint-pd")
    p.add_argument("--torque-table", metavar="FILE.csv", help="t,tau1..tauN table (torque-table)")
    p.add_argument("--kp", metavar="GAINS", help="joint-pd: N m/rad per joint; mu-tip: N/m (x, y)")
    p.add_argument("--kd", metavar="GAINS", help="joint-pd: N m s/rad per joint; mu-tip: N s/m")
    p.add_argument("--bandwidth", metavar="HZ", help="joint-pd default gains: bandwidth (2 Hz)")
    p.add_argument("--damping", metavar="ZETA", help="joint-pd default gains: damping ratio (0.7)")
    p.add_argument("--mu", metavar="MU", help="mu-tip: the mu of Damaren eq. 3 (default 0.96)")
    p.add_argument("--shaper", choices=SHAPERS, help="input shaper on the first mode")
    p.add_argument("--prescribe", action="store_true", help="drive the joints exactly along the reference")
    p.add_argument("--method", choices=("dopri5", "radau", "bdf"), default=None,
                   help="integrator: dopri5 = compiled explicit Dormand-Prince 5(4) (default); "
                        "radau = compiled implicit Radau IIA 5, for stiff loops (a PD on a light "
                        "rotor, many modes), fastest at loose --rtol; bdf = SciPy's BDF")
    p.add_argument("--rtol", metavar="R", help="relative tolerance (default 1e-9)")
    p.add_argument("--atol", metavar="A", help="absolute tolerance (default 1e-12)")
    p.add_argument("--dt", metavar="S", help="output sampling step in s (default 1e-3)")
    p.add_argument("--run", metavar="FILE.toml", help="run file with [trajectory], [controller], [integrator]")
    p.add_argument("--out", metavar="FILE.h5", help="save the run (HDF5, loads back losslessly)")
    p.add_argument("--csv", metavar="FILE.csv", help="export the run as CSV")
    p.add_argument("--plot", metavar="FILE.png", help="joint angles, rates, root strains, tip deflections")
    p.add_argument("--snapshots", metavar="FILE.png", help="the deformed arm at 8 instants")
    p.add_argument("--animate", metavar="FILE.gif", help="animation (GIF; MP4 where ffmpeg exists)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")

    p = add("modes", "vibration modes of the arm at a configuration", MODES_EPILOG, command_modes)
    arm_args(p)
    _model_options(p)
    p.add_argument("--theta", metavar="ANGLES", default=None, help="joint angles (default: initial_theta)")
    p.add_argument("--joints", choices=("free", "locked"), default="free", help="default free")
    p.add_argument("--json", action="store_true", help="print the modes as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw the mode shapes (Damaren Fig. 6)")
    p.add_argument("--export", metavar="FILE.npz|.mat",
                   help="save the linear state-space model (A, B, C, D and names) at theta")

    p = add("demo", "run flexarm on the bundled Damaren 1998 arm and write plots", DEMO_EPILOG,
            command_demo)
    p.add_argument("--out", metavar="DIR", default="demo-output", help="folder for the plots")


def _model_options(p) -> None:
    p.add_argument("--modes-per-link", metavar="N", help="override every link's number of modes")
    p.add_argument("--motor-model", choices=("complete", "approximate"), default="complete",
                   help="rotors with their gyroscopic coupling (complete) or Bascetta's approximation")
    p.add_argument("--no-stiffening", action="store_true",
                   help="leave out geometric stiffening (as the seed papers' models do)")


# ---------------------------------------------------------------------------------------------
# option parsing helpers
# ---------------------------------------------------------------------------------------------
def _float(option: str, text, low: float = -np.inf, high: float = np.inf, open_low=False) -> float:
    expected = f"expected a number {'>' if open_low else '>='} {low:g}" if low > -np.inf else \
        "expected a finite number"
    if high < np.inf:
        expected += f" and <= {high:g}"
    if isinstance(text, bool):
        raise OptionError(option, text, expected)
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise OptionError(option, text, expected) from None
    if not np.isfinite(value) or value < low or (open_low and value == low) or value > high:
        raise OptionError(option, text, expected)
    return value


def _gains(option: str, text, size: int) -> np.ndarray:
    """A gain list ``"20,10"`` (diagonal) or a single number for every entry."""
    items = str(text).split(",") if not isinstance(text, (list, tuple)) else list(text)
    values = [_float(option, item, 0.0) for item in items]
    if len(values) == 1:
        values *= size
    if len(values) != size:
        raise OptionError(option, text, f"expected {size} gains (or one for all)")
    return np.diag(values)


def _boolean(key: str, value) -> bool:
    if not isinstance(value, bool):
        raise OptionError(f"controller.{key}", repr(value), "expected true or false")
    return value


def build_arm_model(spec: ArmSpec, args):
    """The dynamics model with the command line's --modes-per-link, --motor-model, --no-stiffening."""
    from flexarm.cli.main import int_option
    from flexarm.engine.model import build_model

    if args.modes_per_link is not None:
        n = int_option("--modes-per-link", args.modes_per_link, 0, MAX_MODES)
        spec = validate_arm(replace(spec, links=tuple(
            replace(link, modes=min(n, 1) if link.mode_kind == "linear" else n)
            for link in spec.links)))
    return build_model(spec, geometric_stiffening=not args.no_stiffening,
                       motor_model=args.motor_model)


def _read_run_file(path: str) -> dict:
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ArmFileError(path, None, "no such run file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ArmFileError(path, None, f"cannot read the run file ({exc.__class__.__name__})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ArmFileError(path, None, f"TOML syntax error: {exc}") from None
    for section, value in data.items():
        if section not in RUN_FILE_KEYS or not isinstance(value, dict):
            raise ArmFileError(path, section, f"expected one of the sections "
                                              f"{', '.join(f'[{s}]' for s in RUN_FILE_KEYS)}")
        for key in value:
            if key not in RUN_FILE_KEYS[section]:
                raise ArmFileError(path, f"{section}.{key}", "unknown key; expected one of "
                                   + ", ".join(sorted(RUN_FILE_KEYS[section])))
    return data


def _pick(cli_value, run: dict, section: str, key: str, default=None):
    """The command line wins over the run file, which wins over the default."""
    if cli_value is not None:
        return cli_value
    return run.get(section, {}).get(key, default)


def _angles_option(option: str, value, count: int) -> np.ndarray:
    from flexarm.cli.main import parse_angles

    if isinstance(value, (list, tuple)):
        return np.array([_float(option, v) for v in value]) if len(value) == count else \
            np.array(parse_angles(",".join(map(str, value)), option, count))
    return np.array(parse_angles(str(value), option, count))


# ---------------------------------------------------------------------------------------------
# flexarm simulate
# ---------------------------------------------------------------------------------------------
def _read_torque_table(path: str, n: int):
    try:
        table = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
    except FileNotFoundError:
        raise OptionError("--torque-table", path, "no such file") from None
    except (OSError, ValueError) as exc:
        raise OptionError("--torque-table", path, f"expected numeric CSV rows t,tau1..tau{n} "
                                                  f"({str(exc).splitlines()[0]})") from None
    if table.shape[1] != n + 1 or table.shape[0] < 1:
        raise OptionError("--torque-table", path, f"expected {n + 1} columns t,tau1..tau{n}, "
                                                  f"got {table.shape[1]}")
    if not np.all(np.isfinite(table)) or np.any(np.diff(table[:, 0]) <= 0):
        raise OptionError("--torque-table", path, "expected finite values and increasing times")
    return table[:, 0], table[:, 1:]


def _progress_printer():
    """A text progress bar on stderr (a terminal) for runs that take more than about two seconds."""
    started = time.perf_counter()
    shown = [False]

    def show(fraction: float) -> None:
        elapsed = time.perf_counter() - started
        if elapsed < 2.0 and not shown[0]:
            return
        shown[0] = True
        bar = "#" * int(30 * fraction)
        sys.stderr.write(f"\r  simulating [{bar:<30}] {100 * fraction:5.1f} %  {elapsed:6.1f} s")
        if fraction >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def plan_run(model, args, run: dict):
    """Trajectory, controller and integrator settings from the options (and run file)."""
    from flexarm.sim.trajectory import JointTrajectory

    n = model.n_links
    start = np.zeros(n) if model.spec.initial_theta is None else np.array(model.spec.initial_theta)
    if _pick(args.start, run, "trajectory", "from") is not None:
        start = _angles_option("--from", _pick(args.start, run, "trajectory", "from"), n)
    profile = _pick(args.trajectory, run, "trajectory", "profile", "quintic")
    if profile not in TRAJECTORIES:
        raise OptionError("--trajectory", profile, f"expected one of {', '.join(TRAJECTORIES)}")
    to = _pick(args.to, run, "trajectory", "to")
    target = start.copy() if to is None else _angles_option("--to", to, n)
    duration = _float("--duration", _pick(args.duration, run, "trajectory", "duration", 1.0), 0.0,
                      open_low=True)
    t_end = _float("--t-end", _pick(args.t_end, run, "integrator", "t_end", 2 * duration), 0.0,
                   1e6, open_low=True)
    to_xy = _pick(args.to_xy, run, "trajectory", "to_xy")
    if to_xy is not None:
        if to is not None:
            raise OptionError("--to-xy", to_xy, "give either --to (joint angles) or --to-xy, not both")
        trajectory = _line_to(model, start, to_xy, duration, profile)
    else:
        trajectory = JointTrajectory(profile, start, target, duration)
    kind = _pick(args.controller, run, "controller", "kind", "joint-pd")
    if kind not in CONTROLLERS:
        raise OptionError("--controller", kind, f"expected one of {', '.join(CONTROLLERS)}")
    shaper = _pick(args.shaper, run, "controller", "shaper")
    if shaper is not None:
        if shaper not in SHAPERS:
            raise OptionError("--shaper", shaper, f"expected one of {', '.join(SHAPERS)}")
        from flexarm.control import arm_shaper, shape_trajectory

        trajectory = shape_trajectory(trajectory, arm_shaper(model, shaper, trajectory, at="target"))
    settings = dict(
        rtol=_float("--rtol", _pick(args.rtol, run, "integrator", "rtol", 1e-9), 0.0, 0.1, True),
        atol=_float("--atol", _pick(args.atol, run, "integrator", "atol", 1e-12), 0.0, 0.1, True),
        dt_out=_float("--dt", _pick(args.dt, run, "integrator", "dt", min(1e-3, t_end)), 0.0,
                      t_end, True),
        t_end=t_end, method=_pick(args.method, run, "integrator", "method", "dopri5"),
        q0=np.concatenate([start, np.zeros(model.nq - n)]))
    prescribed = list(range(n)) if args.prescribe else None
    controller = _controller(model, trajectory, kind, args, run)
    return trajectory, controller, prescribed, settings


def _line_to(model, start, to_xy, duration, profile):
    """The straight end-effector line from the start configuration to (x, y)."""
    from flexarm.control import end_effector_line
    from flexarm.engine.kinematics import end_effector

    items = str(to_xy).split(",") if not isinstance(to_xy, (list, tuple)) else list(to_xy)
    if len(items) != 2:
        raise OptionError("--to-xy", to_xy, "expected two numbers X,Y in metres")
    goal = [_float("--to-xy", item) for item in items]
    if profile not in ("quintic", "step", "cycloidal"):
        raise OptionError("--trajectory", profile, "a --to-xy line is timed by quintic, step or cycloidal")
    q = np.zeros(model.nq)
    q[: model.n_links] = start
    return end_effector_line(model, end_effector(model, q, deflected=False), goal, duration,
                             profile, elbow_up=model.n_links != 2 or start[1] >= 0)


def _controller(model, trajectory, kind, args, run):
    from flexarm.sim.simulate import Controller

    n = model.n_links
    if kind == "none":
        return Controller()
    if kind == "torque-table":
        path = _pick(args.torque_table, run, "controller", "torque_table")
        if path is None:
            raise OptionError("--torque-table", "(missing)", "expected a CSV file for --controller torque-table")
        return Controller(feedforward=_read_torque_table(path, n))
    from flexarm.control import make_controller

    kp, kd = _pick(args.kp, run, "controller", "kp"), _pick(args.kd, run, "controller", "kd")
    mu = _float("--mu", _pick(args.mu, run, "controller", "mu", 0.96), 0.0, 1.0)
    size = 2 if kind == "mu-tip" else n
    options = dict(
        bandwidth_hz=_float("--bandwidth", _pick(args.bandwidth, run, "controller", "bandwidth_hz",
                                                 2.0), 0.0, 1e4, True),
        zeta=_float("--damping", _pick(args.damping, run, "controller", "damping", 0.7), 0.0, 10.0),
        gravity_compensation=_boolean("gravity_compensation",
                                      _pick(None, run, "controller", "gravity_compensation", False)))
    if kind != "feedforward":
        options.update(kp=None if kp is None else _gains("--kp", kp, size),
                       kd=None if kd is None else _gains("--kd", kd, size))
    return make_controller(model, trajectory, kind, mu=mu, **options)


def run_summary(model, result) -> dict:
    """The JSON summary of a run (what ``flexarm simulate --json`` prints)."""
    audit = result.audit()
    finite = np.all(np.isfinite(result.tip_xy))
    ratios = link_deflection_ratios(model, result) if finite else None
    return {
        "arm": model.spec.name,
        "status": result.status,
        "t_end": float(result.t[-1]),
        "steps": int(result.meta["steps"]),
        "wall_s": float(result.meta["wall_s"]),
        "jit_s": float(result.meta["jit_s"]),
        "realtime_factor": float(result.t[-1] / max(result.meta["wall_s"], 1e-12)),
        "energy_error_rms_percent": float(audit.rms_percent),
        "energy_error_max_percent": float(audit.max_percent),
        "final_theta_rad": result.theta[-1].tolist(),
        "final_tip_xy_m": result.end_effector_xy[-1].tolist() if finite else None,
        "final_rigid_tip_xy_m": result.tip_rigid_xy[-1, -1].tolist() if finite else None,
        "max_tip_deflection_m": float(np.max(result.tip_deflection)) if finite else None,
        "residual_tip_deflection_m": _residual(result) if finite else None,
        "peak_torque_Nm": np.max(np.abs(result.tau), axis=0).tolist(),
        "work_J": float(result.work[-1]),
        "controller": result.meta["controller"],
        "trajectory": result.meta["trajectory"],
        "max_link_deflection_ratio": ratios,
        "warnings": _deflection_warnings(ratios or []),
    }


# beyond this tip deflection (a fraction of the link's length) the small-deflection model's
# error grows past a few percent: against the exact elastica its static sag is off by ~0.4 % at
# 4 % and ~10 % at 35 % (tests/test_equilibrium.py); Damaren's section 5 run reaches 15 %
SMALL_DEFLECTION_LIMIT = 0.2


def link_deflection_ratios(model, result) -> list:
    """max over the run of |w_i(l_i)| / l_i: each link's elastic tip deflection in its own frame
    as a fraction of its length (0 for a rigid link)."""
    ratios = []
    for i, (basis, link) in enumerate(zip(model.bases, model.spec.links)):
        if not basis.n:
            ratios.append(0.0)
            continue
        tip = result.q[:, model.elastic_slice(i)] @ basis.shapes([link.length], 0)[:, 0]
        ratios.append(float(np.max(np.abs(tip)) / link.length))
    return ratios


def _deflection_warnings(ratios) -> list:
    return [f"link {i + 1}'s tip deflects up to {100 * r:.0f} % of its length, beyond the "
            f"small-deflection model's range (against the exact elastica its error is ~0.4 % at "
            f"4 %, ~10 % at 35 %): read this run as qualitative"
            for i, r in enumerate(ratios) if r > SMALL_DEFLECTION_LIMIT]


def _residual(result):
    """Largest tip deflection after the reference has stopped (the residual vibration)."""
    after = result.t > result.meta["move_end_s"]
    return float(np.max(result.tip_deflection[after])) if np.any(after) else None


def _shape_of(model):
    from flexarm.engine.kinematics import point_position

    stations = [np.linspace(0.0, link.length, 25) for link in model.spec.links]

    def shape(q):
        return [point_position(model, q, i, x) for i, x in enumerate(stations)]

    return shape


OUTPUT_SUFFIXES = {"--out": (".h5", ".hdf5"), "--csv": (".csv",),
                   "--plot": (".png", ".pdf", ".svg"), "--snapshots": (".png", ".pdf", ".svg"),
                   "--animate": (".gif", ".mp4")}


def _check_outputs(args) -> None:
    """Refuse unwritable output paths and wrong file kinds before the run, not after it."""
    for option, path in (("--out", args.out), ("--csv", args.csv), ("--plot", args.plot),
                         ("--snapshots", args.snapshots), ("--animate", args.animate)):
        if path is not None:
            _check_output(option, path, OUTPUT_SUFFIXES[option])


def _check_output(option: str, path: str, suffixes) -> None:
    if not os.path.isdir(os.path.dirname(os.path.abspath(path))):
        raise OptionError(option, path, "expected a file in an existing folder")
    if os.path.isdir(path):
        raise OptionError(option, path, "expected a file name, not a folder")
    if not path.lower().endswith(suffixes):
        raise OptionError(option, path, f"expected a name ending in {' or '.join(suffixes)}")


def command_simulate(args) -> int:
    from flexarm.cli.main import _out, dumps_json, format_table, load_arm_arg
    from flexarm.sim.simulate import simulate

    spec = load_arm_arg(args.arm, args.example)
    run = _read_run_file(args.run) if args.run else {}
    _check_outputs(args)
    model = build_arm_model(spec, args)
    trajectory, controller, prescribed, settings = plan_run(model, args, run)
    progress = _progress_printer() if sys.stderr.isatty() and not args.json else None
    result = simulate(model, trajectory, controller, prescribed=prescribed, progress=progress,
                      **settings)
    write_run_outputs(model, result, args)
    summary = run_summary(model, result)
    if args.json:
        _out(dumps_json(summary))
    else:
        rows = [[key, value] for key, value in summary.items() if key != "warnings"]
        _out(format_table(["quantity", "value"], rows))
        for warning in summary["warnings"]:
            sys.stderr.write(f"flexarm: warning: {warning}\n")
    if result.status != "ok":
        raise FlexarmError(f"simulate: {result.status}"
                           + (f" (the run up to then is in {args.out})" if args.out else ""))
    return 0


def write_run_outputs(model, result, args) -> None:
    from flexarm.sim.plot import animate_run, plot_run, plot_snapshots
    from flexarm.sim.results import export_csv, save_result

    title = f"{model.spec.name or 'arm'}: {result.meta['trajectory']}, {result.meta['controller']}"
    if args.out:
        save_result(result, args.out)
    if args.csv:
        export_csv(result, args.csv)
    if args.plot:
        plot_run(result, args.plot, title)
    if args.snapshots:
        plot_snapshots(result, _shape_of(model), args.snapshots, title=title)
    if args.animate:
        animate_run(result, _shape_of(model), args.animate)


# ---------------------------------------------------------------------------------------------
# flexarm modes
# ---------------------------------------------------------------------------------------------
def modes_summary(result) -> dict:
    return {
        "arm": result.name,
        "joints": result.joints,
        "theta_rad": result.theta_rad.tolist(),
        "frequencies_hz": result.frequencies_hz.tolist(),
        "damping_ratios": [None if not np.isfinite(z) else float(z) for z in result.damping_ratios],
        "j_alpha": [None if not np.isfinite(j) else float(j) for j in result.j_alpha],
        "rigid_frequencies_hz": result.rigid_frequencies_hz.tolist(),
    }


def command_modes(args) -> int:
    from flexarm.cli.main import _out, dumps_json, format_table, load_arm_arg
    from flexarm.linear import modes, plot_mode_shapes

    spec = load_arm_arg(args.arm, args.example)
    if args.plot:
        _check_output("--plot", args.plot, OUTPUT_SUFFIXES["--plot"])
    model = build_arm_model(spec, args)
    theta = None if args.theta is None else _angles_option("--theta", args.theta, model.n_links)
    result = modes(model, theta, joints=args.joints)
    if args.plot:
        plot_mode_shapes(result, args.plot)
    if args.export:
        _export_state_space(model, result.theta_rad, args.export)
    summary = modes_summary(result)
    if args.json:
        _out(dumps_json(summary))
        return 0
    degrees = ", ".join(f"{np.degrees(t):.1f}" for t in result.theta_rad)
    _out(f"{spec.name or 'arm'}: {args.joints} joints at theta = ({degrees}) deg, nq = {model.nq}")
    rows = [[k + 1, f, z, j] for k, (f, z, j) in enumerate(zip(
        summary["frequencies_hz"], summary["damping_ratios"], summary["j_alpha"]))]
    _out(format_table(["mode", "frequency [Hz]", "damping ratio", "J_alpha"], rows))
    return 0


def _export_state_space(model, theta, path) -> None:
    """Joint torques in; joint angles and rates, end effector and tip deflections out."""
    from flexarm.linear import linearize, save_mat, save_npz

    _check_output("--export", path, (".npz", ".mat"))
    lin = linearize(model, theta, outputs=("theta", "theta_dot", "end_effector", "tip_deflection"))
    (save_npz if path.endswith(".npz") else save_mat)(lin, path)


# ---------------------------------------------------------------------------------------------
# flexarm demo
# ---------------------------------------------------------------------------------------------
def command_demo(args) -> int:
    from types import SimpleNamespace

    from flexarm.cli.main import _out, beam_analysis, format_table
    from flexarm.arm.examples import load_example
    from flexarm.linear import modes, plot_mode_shapes
    from flexarm.sim.simulate import simulate

    out = args.out
    if not os.path.isdir(out):
        try:
            os.makedirs(out, exist_ok=True)
        except OSError as exc:
            raise OptionError("--out", out, f"cannot create the folder ({exc.strerror})") from None
    spec = load_example("damaren1998")
    _out(f"flexarm demo: {spec.name}: {spec.n_links} links, "
         f"{' + '.join(str(n) for n in spec.n_modes)} assumed modes, tip bodies and rotors")
    beam = beam_analysis(spec, 1)
    _out("\nlink 1 as a cantilever with its 1 kg tip body:")
    _out(format_table(["mode", "frequency [Hz]"],
                      [[k + 1, f] for k, f in enumerate(beam["frequencies_hz"])]))
    model_opts = SimpleNamespace(modes_per_link=None, motor_model="complete", no_stiffening=False)
    model = build_arm_model(spec, model_opts)
    modal = modes(model, np.radians([0.0, 90.0]))
    plot_mode_shapes(modal, os.path.join(out, "modes.png"))
    _out("\nunconstrained modes at theta = (0, 90) deg (Damaren section 5):")
    _out(format_table(["mode", "frequency [Hz]", "J_alpha"],
                      [[k + 1, f, j] for k, (f, j) in enumerate(zip(modal.frequencies_hz,
                                                                    modal.j_alpha))]))
    run_args = SimpleNamespace(trajectory="cycloidal", start=None, to="90,90deg", to_xy=None,
                               duration="5",
                               t_end="10",
                               controller="mu-tip", torque_table=None, kp=None, kd=None,
                               bandwidth=None, damping=None, mu="0.96", shaper=None, prescribe=False,
                               rtol=None, atol=None, dt="0.004", method=None)
    trajectory, controller, prescribed, settings = plan_run(model, run_args, {})
    result = simulate(model, trajectory, controller, prescribed=prescribed, **settings)
    files = SimpleNamespace(out=os.path.join(out, "run.h5"), csv=None,
                            plot=os.path.join(out, "run.png"),
                            snapshots=os.path.join(out, "snapshots.png"),
                            animate=os.path.join(out, "run.gif"))
    write_run_outputs(model, result, files)
    summary = run_summary(model, result)
    from flexarm.engine.kinematics import end_effector

    target = np.zeros(model.nq)
    target[: model.n_links] = np.radians([90.0, 90.0])
    error = np.linalg.norm(result.end_effector_xy[-1] - end_effector(model, target, deflected=False))
    _out("\nL-shape manoeuvre, cycloidal, T = 5 s, 10 s simulated, mu-tip PD (mu = 0.96):")
    _out(format_table(["quantity", "value"], [
        ["status", summary["status"]], ["integrator steps", summary["steps"]],
        ["wall time [s]", summary["wall_s"]], ["faster than real time", summary["realtime_factor"]],
        ["energy-balance RMS error [%]", summary["energy_error_rms_percent"]],
        ["final end effector [m]", summary["final_tip_xy_m"]],
        ["final end-effector error [m]", error],
        ["largest tip deflection [m]", summary["max_tip_deflection_m"]]]))
    _out(f"\nwrote {', '.join(sorted(os.listdir(out)))} into {os.path.abspath(out)}")
    return 0
