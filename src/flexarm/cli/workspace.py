"""``flexarm workspace``: the reach of a two-link arm under gravity, rigid and flexible (Morris &
Madani eq. 39-42, Fig. 3; :mod:`flexarm.studies.workspace`)."""

from __future__ import annotations

import math

from flexarm.cli.options import check_output, two_link_arm
from flexarm.cli.text import dumps_json, format_table, int_option, load_arm_arg, out, report_files

__all__ = ["register"]

WORKSPACE_EPILOG = """\
examples:
  flexarm workspace morris_madani
  flexarm workspace morris_madani --sections 12 --json
  flexarm workspace morris_madani --plot workspace.png

Radius of the circle of influence of a two-link arm under gravity (Morris & Madani eq. 39-42,
Fig. 3): each link held horizontal, its reach the chord from root to deflected tip, R = L1 + L2.
Tips by linear theory (eq. 39-40; the chord exceeds the link), Morris's correction with
--sections N (eq. 5-8), the exact elastica on the same loads (outboard mass lumped at link 1's
tip), and flexarm's static equilibrium of the whole arm (engine). --plot draws the rigid circle,
the engine's reach with the arm stretched, and the eq. 42 circles.
"""


def register(add, arm_args) -> None:
    """Add ``workspace`` to the parser."""
    p = add("workspace", "workspace radius of a two-link arm under gravity (Morris & Madani eq. 39-42)",
            WORKSPACE_EPILOG, command_workspace, docs=("morris",))
    arm_args(p)
    p.add_argument("--sections", metavar="N", default="6", help="sections of the correction (default 6)")
    p.add_argument("--json", action="store_true", help="print the radii as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw the rigid and flexible reachable sets")


def command_workspace(args) -> int:
    from flexarm.sim.plot import save_figure
    from flexarm.studies.workspace import RADIUS_MODELS, plot_workspace, reachable_sets, workspace_radii

    spec = load_arm_arg(args.arm, args.example)
    two_link_arm(spec)
    sections = int_option("--sections", args.sections, 1, 10000)
    if args.plot is not None:
        check_output("--plot", args.plot)
    if args.plot is not None:
        sets = reachable_sets(spec, sections)
        radii = sets.radii
    else:
        radii = workspace_radii(spec, sections)
    dumps_json(radii.as_dict())   # the finiteness check, before any file is written
    files = [] if args.plot is None else [args.plot]
    if args.plot is not None:
        save_figure(plot_workspace(sets), args.plot, "--plot")
    if args.json:
        out(dumps_json({**radii.as_dict(), "files": files}))
        return 0
    out(f"workspace of {spec.name or spec.source} under gravity (eq. 39-42; links held horizontal, "
         f"{sections} sections)")
    out(format_table(["model", "R [m]", "L1 [m]", "L2 [m]", "R - R_rigid [mm]"],
                      [[k, radii.radius[k], radii.reach[k][0], radii.reach[k][1],
                        1e3 * (radii.radius[k] - radii.radius["rigid"])] for k in RADIUS_MODELS]))
    out("  linear: uncorrected tips (chord longer than the link); engine: whole-arm equilibrium, "
         f"theta2 = {math.degrees(radii.engine_theta2):.2f} deg holds link 2 horizontal")
    report_files(files)
    return 0
