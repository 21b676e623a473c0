"""``flexarm modes``: the arm's vibration modes at a configuration, J_alpha, and the linear model's
export (:mod:`flexarm.linear`)."""

from __future__ import annotations

from flexarm.choices import JOINT_UNITS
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

Unconstrained modes (--joints free, Damaren eq. 5-7: the joints are free, the rigid modes at
zero frequency are left out) or constrained modes (--joints locked). --json prints
frequencies_hz (vibration modes, ascending), theta_rad (m for a prismatic joint, as joint_units
says), damping ratios and J_alpha, the
endpoint-node measure of Damaren eq. 33 (free joints).
"""


def register(add, arm_args) -> None:
    """Add ``modes`` to the parser."""
    p = add("modes", "vibration modes of the arm at a configuration", MODES_EPILOG, command_modes,
            docs=("linear",))
    arm_args(p)
    model_options(p)
    p.add_argument("--theta", metavar="ANGLES", default=None, help="joint coordinates, e.g. 0,90deg (m for a prismatic joint; default: initial_theta)")
    p.add_argument("--joints", choices=("free", "locked"), default="free", help="default free")
    p.add_argument("--json", action="store_true", help="print the modes as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw the mode shapes (Damaren Fig. 6)")
    p.add_argument("--export", metavar="FILE.npz|.mat",
                   help="save the linear state-space model (A, B, C, D and names) at theta")


def command_modes(args) -> int:
    from flexarm.linear import modal_summary, modes, plot_mode_shapes

    spec = load_arm_arg(args.arm, args.example)
    if spec.space == "spatial":
        return _spatial_modes(spec, args)
    if args.plot:
        check_output("--plot", args.plot)
    model = build_arm_model(spec, args.modes_per_link, args.motor_model, not args.no_stiffening)
    theta = None if args.theta is None else joint_coordinates("--theta", args.theta, model.joint_kinds)
    result = modes(model, theta, joints=args.joints)
    files = []
    if args.plot:
        with writing("--plot"):
            plot_mode_shapes(result, args.plot)
        files.append(args.plot)
    if args.export:
        _export_state_space(model, result.theta_rad, args.export)
        files.append(args.export)
    summary = {**modal_summary(result), "joint_units": [JOINT_UNITS[k] for k in model.joint_kinds]}
    if args.json:
        out(dumps_json({**summary, "files": files}))
        return 0
    at = format_joint_coordinates(result.theta_rad, model.joint_kinds)
    out(f"{spec.name or 'arm'}: {args.joints} joints at theta = ({at}), nq = {model.nq}")
    rows = [[k + 1, f, z, j] for k, (f, z, j) in enumerate(zip(
        summary["frequencies_hz"], summary["damping_ratios"], summary["j_alpha"]))]
    out(format_table(["mode", "frequency [Hz]", "damping ratio", "J_alpha"], rows))
    report_files(files)
    return 0


def _spatial_modes(spec, args) -> int:
    """A spatial arm: its frequencies linearised about theta (flexarm.linear.spatial_modes)."""
    from flexarm.engine.spatial_model import build_spatial_model
    from flexarm.linear.spatial_modes import spatial_modes

    for flag, given in (("--plot", args.plot), ("--export", args.export), ("--modes-per-link", args.modes_per_link)):
        if given:
            raise OptionError(flag, repr(given), "not available for a spatial arm yet (flexarm docs spatial)")
    model = build_spatial_model(spec, not args.no_stiffening, args.motor_model)
    theta = None if args.theta is None else joint_coordinates("--theta", args.theta, ("revolute",) * model.n_links)
    frequencies = spatial_modes(model, theta, joints=args.joints)
    at = model.spec.initial_theta if theta is None else theta
    if args.json:
        out(dumps_json({"frequencies_hz": [float(f) for f in frequencies], "joints": args.joints,
                        "theta_rad": [float(t) for t in (at if at is not None else [0.0] * model.n_links)]}))
        return 0
    out(f"{spec.name or 'arm'}: {args.joints} joints, nq = {model.nq} (spatial arm)")
    out(format_table(["mode", "frequency [Hz]"], [[k + 1, f] for k, f in enumerate(frequencies)]))
    return 0


def _export_state_space(model, theta, path) -> None:
    """Joint torques in; joint angles and rates, end effector and tip deflections out."""
    from flexarm.linear import linearize, save_mat, save_npz

    check_output("--export", path)
    lin = linearize(model, theta, outputs=("theta", "theta_dot", "end_effector", "tip_deflection"))
    with writing("--export"):
        (save_npz if path.endswith(".npz") else save_mat)(lin, path)
