"""``flexarm superpose``: Morris & Madani's superposition model of a two-link manoeuvre (Fig. 8),
optionally beside the full engine (:mod:`flexarm.studies.superposition`)."""

from __future__ import annotations

import math

from flexarm.cli.options import check_output, two_link_arm
from flexarm.cli.text import (dumps_json, format_table, int_option, load_arm_arg, out, parse_angles,
                              report_files)
from flexarm.errors import OptionError

__all__ = ["register"]

SUPERPOSE_EPILOG = """\
examples:
  flexarm superpose morris_madani --to 30,-30deg --duration 1 --t-end 5
  flexarm superpose morris_madani --to 30,-30deg --duration 1 --t-end 5 --json
  flexarm superpose morris_madani --to 30,-30deg --duration 1 --t-end 5 --plot run.png
  flexarm superpose morris_madani --to 30,-30deg --duration 2 --t-end 4 --compare

Morris & Madani's superposition model (Fig. 8): a quintic joint move from the arm's
initial_theta to --to in --duration s; rigid torques (eq. 33, corrected closed form); each link's
flexible state space (three clamped modes, eq. 43-55) driven by its torque above the gravity
part (link 2 by tau1 + tau2, as the paper); Morris's correction with --sections N; link 1's tip
slope added to link 2's angle. --json prints final_tip_xy_m (end effector), link1_tip_xy_m,
link1_rotation_deg (the paper's 30.062), max_tip_deflection_m and more. --compare also runs
flexarm's coupled model along the same joint motion from its static equilibrium and reports
the difference. --plot FILE.png writes FILE.png (Figs. 10-16 in one sheet).
"""



def register(add, arm_args) -> None:
    """Add ``superpose`` to the parser."""
    p = add("superpose", "Morris & Madani's superposition model of a two-link manoeuvre (Fig. 8)",
            SUPERPOSE_EPILOG, command_superpose, docs=("morris",))
    arm_args(p)
    p.add_argument("--to", metavar="ANGLES", help="target joint angles, e.g. 30,-30deg (required)")
    p.add_argument("--duration", metavar="T", default="1", help="manoeuvre duration in s (default 1)")
    p.add_argument("--t-end", metavar="S", default=None, help="simulated time in s (default 5 x duration)")
    p.add_argument("--sections", metavar="N", default="6", help="sections of the correction (default 6)")
    p.add_argument("--dt", metavar="S", default="0.001", help="sample step in s (default 0.001)")
    p.add_argument("--compare", action="store_true", help="also run the engine along the same joint motion")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="the figures of the run (Figs. 10-16)")


def _seconds(option: str, text, low: float = 0.0, high: float = 1e4) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise OptionError(option, text, f"expected a time in s in ({low:g}, {high:g}]") from None
    if not (math.isfinite(value) and low < value <= high):
        raise OptionError(option, text, f"expected a time in s in ({low:g}, {high:g}]")
    return value


def _superpose_sheet(result, comparison):
    """All the run's figures on one sheet (Figs. 10, 11, 13, 15, 16(a); the comparison)."""
    from matplotlib.figure import Figure

    rows = 4 if comparison is not None else 3
    fig = Figure(figsize=(13, 3.6 * rows))
    axes = fig.subplots(rows, 3)
    t = result.t
    for j in range(2):
        axes[0, j].plot(t, [math.degrees(a) for a in result.theta[:, j]])
        axes[0, j].set_title(f"theta{j + 1} [deg] (Fig. {10 if j == 0 else 13}a)")
        axes[1, j].plot(t, result.tau[:, j])
        axes[1, j].plot(t, result.holding[:, j], "--")
        axes[1, j].set_title(f"tau{j + 1} [N m], gravity part dashed")
        axes[2, j].plot(t, result.tip_deflection_linear[:, j], ":", label="uncorrected")
        axes[2, j].plot(t, result.tip_deflection[:, j], label=f"corrected, n = {result.sections}")
        axes[2, j].set_title(f"link {j + 1} tip deflection [m]")
        axes[2, j].legend(fontsize=7)
    axes[0, 2].plot(t, result.link1_tip_xy[:, 0], label="x")
    axes[0, 2].plot(t, result.link1_tip_xy[:, 1], label="y")
    axes[0, 2].set_title("link 1's tip [m] (Fig. 11)")
    axes[0, 2].legend(fontsize=7)
    axes[1, 2].plot(t, result.link2_tip_link1_xy[:, 0], label="x")
    axes[1, 2].plot(t, result.link2_tip_link1_xy[:, 1], label="y")
    axes[1, 2].set_title("link 2's tip from its origin, link 1 frame (Fig. 15)")
    axes[1, 2].legend(fontsize=7)
    side = axes[2, 2]
    for k in range(0, t.size, max(1, t.size // 15)):
        for link in range(2):
            pts = result.nodes_xy[k, link]
            side.plot(pts[:, 0], pts[:, 1], lw=0.7, color="C0" if link == 0 else "C3")
    side.set_aspect("equal", adjustable="datalim")
    side.set_title("side view (Fig. 16a)")
    if comparison is not None:
        for ax, (s, e, name) in zip(axes[3, :2], (
                (result.link1_tip_xy, comparison.engine_link1_tip, "link 1's tip"),
                (result.end_effector_xy, comparison.engine_end_effector, "end effector"))):
            ax.plot(*s.T, label="superposition")
            ax.plot(*e.T, "--", label="engine")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(name)
            ax.legend(fontsize=7)
        axes[3, 2].plot(comparison.t, 1e3 * comparison.error_end_effector, label="displacement")
        axes[3, 2].plot(comparison.t, 1e3 * comparison.dynamic_error_end_effector, label="vibration only")
        axes[3, 2].set_title("end-effector difference [mm]")
        axes[3, 2].legend(fontsize=7)
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def command_superpose(args) -> int:
    from flexarm.sim.plot import save_figure
    from flexarm.studies.superposition import compare_with_engine, superpose

    spec = load_arm_arg(args.arm, args.example)
    two_link_arm(spec)
    if args.to is None:
        raise OptionError("--to", "(missing)", "expected the target joint angles, e.g. 30,-30deg")
    target = parse_angles(args.to, "--to", 2)
    duration = _seconds("--duration", args.duration)
    t_end = 5.0 * duration if args.t_end is None else _seconds("--t-end", args.t_end)
    dt = _seconds("--dt", args.dt, 0.0, t_end)
    if t_end / dt > 2e5:
        raise OptionError("--dt", args.dt, f"expected at most 2e5 samples (t-end / dt = {t_end / dt:.3g})")
    sections = int_option("--sections", args.sections, 1, 1000)
    if args.plot is not None:
        check_output("--plot", args.plot)
    if args.compare:
        comparison = compare_with_engine(spec, target, duration=duration, t_end=t_end,
                                         sections=sections, dt=dt)
        result = comparison.superposition
    else:
        comparison = None
        result = superpose(spec, target, duration=duration, t_end=t_end, sections=sections, dt=dt)
    summary = result.summary()
    if comparison is not None:
        summary["engine_comparison"] = comparison.summary()
    dumps_json(summary)   # the finiteness check, before any file is written
    files = [] if args.plot is None else [args.plot]
    if args.plot is not None:
        save_figure(_superpose_sheet(result, comparison), args.plot, "--plot")
    if args.json:
        out(dumps_json({**summary, "files": files}))
        return 0
    out(f"superposition model (Morris & Madani Fig. 8) of {spec.name or spec.source}: "
         f"{args.to} in {duration:g} s, run {t_end:g} s, {sections} sections")
    rows = [["link 1's tip", summary["link1_tip_initial_xy_m"], summary["link1_tip_xy_m"]],
            ["end effector", summary["initial_tip_xy_m"], summary["final_tip_xy_m"]]]
    out(format_table(["point", "x(0) [m]", "y(0) [m]", "x(end) [m]", "y(end) [m]"],
                      [[name, a[0], a[1], b[0], b[1]] for name, a, b in rows]))
    out(f"  link 1 rotation {summary['link1_rotation_deg']:.3f} deg; max tip deflection "
         f"{summary['max_tip_deflection_m']:.4f} m; holding torques "
         f"{summary['holding_torque_initial_Nm'][0]:.3f}, {summary['holding_torque_initial_Nm'][1]:.3f} N m")
    if comparison is not None:
        c = summary["engine_comparison"]
        out(f"  against the engine (same joint motion, from its static equilibrium): largest "
             f"displacement difference {1e3 * c['max_error_end_effector_m']:.1f} mm at the end effector "
             f"({1e3 * c['max_dynamic_error_end_effector_m']:.1f} mm in the vibration alone), "
             f"{1e3 * c['max_error_link1_m']:.1f} mm at link 1's tip")
    report_files(files)
    return 0
