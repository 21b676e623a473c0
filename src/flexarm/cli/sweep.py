"""``flexarm sweep``: a parameter study of modal or simulated metrics on Dask
(:mod:`flexarm.studies.sweep`, :mod:`flexarm.studies.sweep_run`)."""

from __future__ import annotations

import shlex
import sys
import time
from dataclasses import replace

from flexarm.choices import DESIGNS, SWEEP_METRICS
from flexarm.cli.options import check_output, number
from flexarm.cli.text import dumps_json, format_table, int_option, load_arm_arg, out
from flexarm.errors import OptionError

__all__ = ["register"]

SWEEP_EPILOG = """\
examples:
  flexarm sweep damaren1998 --param 'link[*].tip.mass=0.01:100:log:50' --param theta2=90deg \\
      --metric j_alpha --plot fig2.png                       # Damaren Fig. 2 from a sweep
  flexarm sweep damaren1998 --param theta1=0:90deg:100 --param theta2=1:179deg:1000 \\
      --metric frequencies,j_alpha,passivity_margin --workers 2 --out modes.parquet
  flexarm sweep damaren1998 --param mu=0:1:11 --metric peak_tip_deflection,final_error,settling_time \\
      --simulate '--trajectory cycloidal --to 90,90deg --duration 5 --t-end 10 --controller mu-tip'
  flexarm sweep bascetta_prototype --param 'link[1].motor.rotor_inertia=1e-6:1e-5' \\
      --param theta2=0:180deg --design lhs --samples 200 --metric frequencies

A parameter is NAME=SPEC. NAME: thetaK (joint K: the configuration of a modal analysis, the start
of a manoeuvre), a run option (mu, duration, t_end, bandwidth_hz, zeta) or any arm-file key
(link[2].tip.mass, link[*].motor.rotor_inertia, payload.mass; indices from 1, [*] = every link).
SPEC: LOW:HIGH:COUNT, LOW:HIGH:log:COUNT, V1,V2,... or one value; a Latin hypercube (--design lhs)
takes LOW:HIGH[:log]; 'deg' after a number makes the SPEC degrees.

Metrics: frequencies, j_alpha (Damaren eq. 33; a spatial arm's on the 3-D tip position),
passivity_margin (eq. 11 at --mu) of the unconstrained modes; peak_tip_deflection, final_error, energy_error, settling_time of the run that
--simulate describes (the options of 'flexarm simulate', in one quoted string).

A spatial arm (space = "spatial") is swept by the spatial engine: one modal analysis per point;
the keys it does not use (link[K].segments, base.*) are refused.

The points run on a local Dask cluster (--workers processes, default: the CPUs) or on the
scheduler at --scheduler ADDRESS. With --out FILE.parquet the results stream into a Parquet
folder as chunks finish; running the same command again resumes: only the missing points run.
Needs the sweep extra: pip install 'flexarm[sweep]'.
"""


def register(add, arm_args) -> None:
    """Add ``sweep`` to the parser."""
    p = add("sweep", "parameter study of modal or simulated metrics (on Dask)", SWEEP_EPILOG, command_sweep,
            docs=("sweep", "linear"))
    arm_args(p)
    p.add_argument("--param", action="append", metavar="NAME=SPEC", default=[],
                   help="a swept parameter (repeat for more)")
    p.add_argument("--metric", action="append", metavar="NAME", default=[],
                   help=f"metrics, comma-separated or repeated: {', '.join(SWEEP_METRICS)}")
    p.add_argument("--simulate", metavar="OPTIONS", help="the run of the run metrics: "
                   "'flexarm simulate' options in one string")
    p.add_argument("--design", choices=DESIGNS, default="grid", help="grid (default) or lhs")
    p.add_argument("--samples", metavar="N", help="points of a Latin hypercube")
    p.add_argument("--seed", metavar="N", default="0", help="random seed of a Latin hypercube (0)")
    p.add_argument("--mu", metavar="MU", default="0.96", help="mu of the passivity margin (0.96)")
    p.add_argument("--motor-model", choices=("complete", "approximate"), default="complete")
    p.add_argument("--no-stiffening", action="store_true", help="leave out geometric stiffening")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (tcp://host:8786)")
    p.add_argument("--workers", metavar="N", help="local worker processes (default: the CPUs)")
    p.add_argument("--chunk", metavar="N", help="points per task (default: a few tasks per worker)")
    p.add_argument("--out", metavar="FILE.parquet", help="Parquet store; resumed if it exists")
    p.add_argument("--plot", metavar="FILE.png", help="lines (one parameter) or a heat map (two)")
    p.add_argument("--json", action="store_true", help="print the table as JSON records")


def _metrics(args) -> list:
    names = [name.strip() for item in args.metric for name in item.split(",") if name.strip()]
    if not names:
        raise OptionError("--metric", "(none)", f"expected one or more of {', '.join(SWEEP_METRICS)}")
    return names


def _run_options(spec, text: str | None, stiffening: bool, motor_model: str) -> dict | None:
    """plan_run's keyword arguments from the --simulate string, parsed as 'flexarm simulate'
    parses its own flags (an error names the flag inside --simulate)."""
    if text is None:
        return None
    from flexarm.cli.main import build_parser
    from flexarm.cli.options import Options, build_arm_model
    from flexarm.cli.simulate import run_options
    from flexarm.cli.text import UsageError

    try:
        words = shlex.split(text)
        args = build_parser().parse_args(["simulate", "-", *words])
    except (ValueError, UsageError) as error:
        raise OptionError("--simulate", repr(text), f"expected 'flexarm simulate' options ({error})") from None
    model = build_arm_model(spec, None, motor_model, stiffening)
    try:
        return run_options(model, Options(args, {}))
    except OptionError as error:
        raise OptionError("--simulate", f"{error.option} {error.value}", error.expected) from None


def progress_bar(stream=None, clock=time.perf_counter):
    """A progress bar on stderr: redrawn in place on a terminal, elsewhere a line per 10 %."""
    stream = sys.stderr if stream is None else stream
    terminal = stream.isatty()
    state = {"start": clock(), "shown": -1}

    def show(done: int, total: int) -> None:
        fraction = done / max(total, 1)
        elapsed = clock() - state["start"]
        if terminal:
            bar = "#" * int(30 * fraction)
            stream.write(f"\r  sweep [{bar:<30}] {done}/{total} points  {elapsed:6.1f} s"
                         + ("\n" if done >= total else ""))
        elif int(10 * fraction) > state["shown"]:
            state["shown"] = int(10 * fraction)
            stream.write(f"flexarm: sweep: {done}/{total} points after {elapsed:.1f} s\n")
        stream.flush()

    return show


def command_sweep(args) -> int:
    from flexarm.studies.sweep import make_sweep, metric_columns
    from flexarm.studies.sweep_run import run_sweep

    spec = load_arm_arg(args.arm, args.example)
    if args.plot:
        check_output("--plot", args.plot)
    if args.out and not args.out.endswith(".parquet"):
        raise OptionError("--out", args.out, "expected a name ending in .parquet (a Parquet folder)")
    metrics = _metrics(args)
    stiffening = not args.no_stiffening
    sweep = make_sweep(spec, args.param, metrics,
                       run=_run_options(spec, args.simulate, stiffening, args.motor_model),
                       design=args.design,
                       samples=int_option("--samples", args.samples, 1, 10_000_000) if args.samples else 0,
                       seed=int_option("--seed", args.seed, 0, 2**32 - 1),
                       motor_model=args.motor_model, geometric_stiffening=stiffening,
                       mu=number("--mu", args.mu))
    workers = int_option("--workers", args.workers, 1, 1024) if args.workers else None
    chunk = int_option("--chunk", args.chunk, 1, 10_000_000) if args.chunk else None
    table = run_sweep(sweep, out=args.out, scheduler=args.scheduler, workers=workers, chunk=chunk,
                      progress=progress_bar())
    columns = metric_columns(sweep)
    if args.plot:
        from flexarm.studies.sweep_plot import default_plot

        default_plot(table, sweep.names, metric_columns(replace(sweep, metrics=sweep.metrics[:1])), args.plot)
    if args.json:
        out(dumps_json({"arm": spec.name, "points": len(table), "store": args.out,
                        "rows": _records(table)}))
        return 0
    _print_summary(sweep, table, columns, args.out)
    return 0


def _records(table) -> list:
    """The rows as JSON records (a NaN metric, where a point has none, as null)."""
    flat = table.reset_index()
    return flat.astype(object).where(flat.notna(), None).to_dict(orient="records")


def _print_summary(sweep, table, columns, store) -> None:
    """The range of each metric, the points that failed, and where the table is."""
    ok = table["status"] == "ok"
    out(f"{sweep.arm_name or 'arm'}: {len(table)} points ({int(ok.sum())} ok), parameters "
        + ", ".join(sweep.names))
    rows = [[c, table[c].min(), table[c].max()] for c in columns]
    out(format_table(["metric", "min", "max"], rows))
    for status, count in table.loc[~ok, "status"].value_counts().items():
        first = table.loc[table["status"] == status, "message"].iloc[0]
        out(f"  {count} points: {status}: {first}")
    if store:
        out(f"table: {store} (pandas.read_parquet)")
