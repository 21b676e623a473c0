"""``flexarm modes``: the arm's vibration modes at a configuration, J_alpha, and the linear model's
export (:mod:`flexarm.linear`)."""

from __future__ import annotations

from flexarm.choices import EQUILIBRIA, JOINT_UNITS, SPATIAL_TASKS
from flexarm.cli.options import (build_arm_model, check_output, format_joint_coordinates,
                                 joint_coordinates, model_options, writing)
from flexarm.cli.text import dumps_json, format_table, load_arm_arg, out, report_files
from flexarm.errors import OptionError

__all__ = ["register"]

MODES_EPILOG = """\
examples:
  flexarm modes damaren1998 --theta 0,90deg
  flexarm modes damaren1998 --theta 0,90deg --joints locked --json
  flexarm modes bascetta_prototype --theta 0,0 --motor-model approximate
  flexarm modes oakley_cannon --theta 0,90deg --modes-per-link 4 --plot modes.png
  flexarm modes damaren1998 --theta 0,90deg --export arm.mat     # A, B, C, D for MATLAB
  flexarm modes spatial_waist --theta 0,30deg,60deg --plot modes.png --export arm.npz
  flexarm modes spatial_waist --theta 0,30deg,60deg --equilibrium gravity --modes-per-link 4,4,2

Unconstrained modes (--joints free, Damaren eq. 5-7: the joints are free, the rigid modes at
zero frequency are left out) or constrained modes (--joints locked). --json prints
frequencies_hz (vibration modes, ascending), theta_rad (m for a prismatic joint, as joint_units
says), damping ratios and J_alpha, the
endpoint-node measure of Damaren eq. 33 (free joints). --equilibrium gravity linearises about the
static sag under gravity at theta (default: the undeformed arm, q_e = 0); --export writes the
state space about the same point. On a spatial arm J_alpha is taken on the 3-D tip position,
--plot draws the shapes in 3-D, --export writes 3-D end-effector outputs and two tip deflections
per link, and --modes-per-link N sets N bending modes in each plane (torsion as the file says) or
N,M,T the in-plane, out-of-plane and torsion modes of every flexible link (a rigid link stays
rigid; flexarm docs spatial).
"""


def register(add, arm_args) -> None:
    """Add ``modes`` to the parser."""
    p = add("modes", "vibration modes of the arm at a configuration", MODES_EPILOG, command_modes,
            docs=("linear",))
    arm_args(p)
    model_options(p)
    p.add_argument("--theta", metavar="ANGLES", default=None, help="joint coordinates, e.g. 0,90deg (m for a prismatic joint; default: initial_theta)")
    p.add_argument("--joints", choices=("free", "locked"), default="free", help="default free")
    p.add_argument("--equilibrium", choices=EQUILIBRIA, default="undeformed",
                   help="about the undeformed arm (default) or its static sag under gravity")
    p.add_argument("--json", action="store_true", help="print the modes as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw the mode shapes (Damaren Fig. 6)")
    p.add_argument("--task", choices=SPATIAL_TASKS, default=None,
                   help="spatial arms: J_alpha on the tip position (default) or its pose (position and rotation)")
    p.add_argument("--export", metavar="FILE.npz|.mat",
                   help="save the linear state-space model (A, B, C, D and names) at theta")


def command_modes(args) -> int:
    from flexarm.linear import modal_summary, save_mat, save_npz

    spec = load_arm_arg(args.arm, args.example)
    if args.plot:
        check_output("--plot", args.plot)
    if args.export:
        check_output("--export", args.export)
    model, kinds, result, plot, linearize = (_spatial_analysis if spec.space == "spatial" else _planar_analysis)(spec, args)
    files = []
    if args.plot:
        with writing("--plot"):
            plot(result, args.plot)
        files.append(args.plot)
    if args.export:
        lin = linearize(model, result.theta_rad, equilibrium=args.equilibrium,
                        outputs=("theta", "theta_dot", "end_effector", "tip_deflection"))
        with writing("--export"):
            (save_npz if args.export.endswith(".npz") else save_mat)(lin, args.export)
        files.append(args.export)
    summary = {**modal_summary(result), "joint_units": [JOINT_UNITS[k] for k in kinds]}
    if args.json:
        out(dumps_json({**summary, "files": files}))
        return 0
    at = format_joint_coordinates(result.theta_rad, kinds)
    space = ("" if spec.space != "spatial" else " (spatial arm)" if args.joints == "locked" else
             f" (spatial arm; J_alpha on the tip {args.task or 'position'})")
    about = "" if args.equilibrium == "undeformed" else ", about the static sag under gravity"
    out(f"{spec.name or 'arm'}: {args.joints} joints at theta = ({at}){about}, nq = {model.nq}{space}")
    rows = [[k + 1, f, z, j] for k, (f, z, j) in enumerate(zip(
        summary["frequencies_hz"], summary["damping_ratios"], summary["j_alpha"]))]
    out(format_table(["mode", "frequency [Hz]", "damping ratio", "J_alpha"], rows))
    report_files(files)
    return 0


def _planar_analysis(spec, args) -> tuple:
    """(model, joint kinds, ModalResult, plot function, linearize function) of a planar arm."""
    from flexarm.linear import linearize, modes, plot_mode_shapes

    if args.task:
        raise OptionError("--task", repr(args.task), "a planar arm's task follows its number of links "
                          "(flexarm docs linear); --task is for a spatial arm")
    model = build_arm_model(spec, args.modes_per_link, args.motor_model, not args.no_stiffening)
    theta = None if args.theta is None else joint_coordinates("--theta", args.theta, model.joint_kinds)
    result = modes(model, theta, joints=args.joints, equilibrium=args.equilibrium)
    return model, model.joint_kinds, result, plot_mode_shapes, linearize


def _spatial_analysis(spec, args) -> tuple:
    """The same for a spatial arm (flexarm.linear.spatial_modes, spatial_state_space)."""
    from flexarm.linear.spatial_modes import plot_spatial_mode_shapes, spatial_modal
    from flexarm.linear.spatial_state_space import spatial_linearize

    model = build_arm_model(spec, args.modes_per_link, args.motor_model, not args.no_stiffening)
    kinds = ("revolute",) * model.n_links
    theta = None if args.theta is None else joint_coordinates("--theta", args.theta, kinds)
    result = spatial_modal(model, theta, joints=args.joints, task=args.task or "position",
                           equilibrium=args.equilibrium)
    return model, kinds, result, plot_spatial_mode_shapes, spatial_linearize
