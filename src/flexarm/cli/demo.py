"""``flexarm demo``: the tour on the bundled Damaren 1998 arm (check, link 1 as a cantilever, the
unconstrained modes in the L shape, and the section 5 manoeuvre under mu-tip PD), with plots,
and with --spatial a short run of the bundled spatial arm with its 3-D animation."""

from __future__ import annotations

import os

from flexarm.cli.text import format_table, out, report_files
from flexarm.errors import OptionError

__all__ = ["register", "SPATIAL_TARGET_DEG"]

SPATIAL_TARGET_DEG = [30.0, 20.0, -20.0]
"""The demo's spatial manoeuvre: waist, shoulder and elbow targets (deg)."""

DEMO_EPILOG = """\
examples:
  flexarm demo --out demo-output
  flexarm demo --spatial            # and the bundled spatial arm

Runs flexarm on the bundled Damaren 1998 arm: checks it, analyses link 1 as a cantilever,
computes the unconstrained modes in the L shape, and simulates the L-shape manoeuvre of
section 5 (cycloidal, T = 5 s, 10 s) with mu-tip PD. Prints summaries and writes the plots
(modes.png, run.png, snapshots.png, run.gif) and the run (run.h5) into --out. With --spatial,
then a 1.5 s run of the bundled spatial arm (spatial_waist) under joint PD and its 3-D
animation (spatial.gif); on a fresh install that first compiles the spatial closed loop, about
four minutes of CPU (`flexarm warmup` does it ahead).
"""


def register(add, arm_args) -> None:
    """Add ``demo`` to the parser."""
    p = add("demo", "run flexarm on the bundled Damaren 1998 arm and write plots", DEMO_EPILOG,
            command_demo, docs=("simulation", "control"))
    p.add_argument("--out", metavar="DIR", default="demo-output", help="folder for the plots")
    p.add_argument("--spatial", action="store_true",
                   help="also run the bundled spatial arm (spatial_waist) and write spatial.gif")


def command_demo(args) -> int:
    from flexarm.arm.examples import load_example
    import numpy as np

    from flexarm.cli.simulate import write_run_outputs
    from flexarm.control.plan import plan_run
    from flexarm.engine.kinematics import end_effector
    from flexarm.engine.model import build_model
    from flexarm.linear import modes, plot_mode_shapes
    from flexarm.link.cantilever import beam_analysis
    from flexarm.sim.simulate import simulate
    from flexarm.sim.summary import run_summary

    folder = args.out
    if not os.path.isdir(folder):
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as exc:
            raise OptionError("--out", folder, f"cannot create the folder ({exc.strerror})") from None
    spec = load_example("damaren1998")
    out(f"flexarm demo: {spec.name}: {spec.n_links} links, "
        f"{' + '.join(str(n) for n in spec.n_modes)} assumed modes, tip bodies and rotors")
    beam = beam_analysis(spec, 1)
    out("\nlink 1 as a cantilever with its 1 kg tip body:")
    out(format_table(["mode", "frequency [Hz]"],
                     [[k + 1, f] for k, f in enumerate(beam["frequencies_hz"])]))
    model = build_model(spec)
    modal = modes(model, np.radians([0.0, 90.0]))
    files = [os.path.join(folder, "modes.png")]
    plot_mode_shapes(modal, files[0])
    out("\nunconstrained modes at theta = (0, 90) deg (Damaren section 5):")
    out(format_table(["mode", "frequency [Hz]", "J_alpha"],
                     [[k + 1, f, j] for k, (f, j) in enumerate(zip(modal.frequencies_hz,
                                                                   modal.j_alpha))]))
    target = np.radians([90.0, 90.0])
    plan = plan_run(model, profile="cycloidal", to=target, duration=5.0, t_end=10.0,
                    controller="mu-tip", mu=0.96, dt_out=0.004)
    result = simulate(model, plan.trajectory, plan.controller, prescribed=plan.prescribed,
                      **plan.settings)
    files += write_run_outputs(model, result, os.path.join(folder, "run.h5"), None,
                               os.path.join(folder, "run.png"), os.path.join(folder, "snapshots.png"),
                               os.path.join(folder, "run.gif"))
    summary = run_summary(model, result)
    q_target = np.concatenate([target, np.zeros(model.nq - model.n_links)])
    error = np.linalg.norm(result.end_effector_xy[-1] - end_effector(model, q_target, deflected=False))
    out("\nL-shape manoeuvre, cycloidal, T = 5 s, 10 s simulated, mu-tip PD (mu = 0.96):")
    out(format_table(["quantity", "value"], [
        ["status", summary["status"]], ["integrator steps", summary["steps"]],
        ["wall time [s]", summary["wall_s"]], ["faster than real time", summary["realtime_factor"]],
        ["energy-balance RMS error [%]", summary["energy_error_rms_percent"]],
        ["final end effector [m]", summary["final_tip_xy_m"]],
        ["final end-effector error [m]", error],
        ["largest tip deflection [m]", summary["max_tip_deflection_m"]]]))
    if args.spatial:
        files += _spatial_part(folder)
    out()
    report_files(files)
    return 0


def _spatial_part(folder: str) -> list:
    """A 1.5 s run of the bundled spatial arm (a 1 s quintic of its three joints under the
    default joint PD: about 700 steps, 1 s of CPU; a 0.5 s move rings its undamped kHz torsion
    modes and takes seven times as many), its summary and its 3-D animation; returns the files
    written. Radau from the start: 'auto' switches to it at once on this arm (its torsion modes
    are at kHz), and naming it spares a fresh install compiling the spatial Dormand-Prince."""
    import numpy as np

    from flexarm.arm.examples import load_example
    from flexarm.cli.simulate import write_run_outputs
    from flexarm.control.plan import plan_run
    from flexarm.engine.spatial_model import build_spatial_model
    from flexarm.sim.simulate import simulate
    from flexarm.sim.summary import run_summary

    model = build_spatial_model(load_example("spatial_waist"))
    plan = plan_run(model, to=np.radians(SPATIAL_TARGET_DEG), duration=1.0, t_end=1.5,
                    controller="joint-pd", method="radau", dt_out=0.01)
    result = simulate(model, plan.trajectory, plan.controller, **plan.settings)
    files = write_run_outputs(model, result, animation_file=os.path.join(folder, "spatial.gif"))
    summary = run_summary(model, result)
    out(f"\n{model.spec.name}: waist, shoulder, elbow to {SPATIAL_TARGET_DEG} deg in 1 s, "
        f"1.5 s simulated, default joint PD:")
    out(format_table(["quantity", "value"], [
        ["status", summary["status"]], ["integrator steps", summary["steps"]],
        ["wall time [s]", summary["wall_s"]],
        ["energy-balance RMS error [%]", summary["energy_error_rms_percent"]],
        ["final end effector x, y, z [m]", summary["final_tip_xy_m"]],
        ["largest link deflection / length", max(summary["max_link_deflection_ratio"])]]))
    return files
