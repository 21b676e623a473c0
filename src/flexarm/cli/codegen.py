"""The ``flexarm codegen`` subcommand: a generated model of the arm (C, FMU or S-function)."""

from __future__ import annotations

from flexarm.cli.options import build_arm_model, model_options
from flexarm.cli.text import dumps_json, format_table, load_arm_arg, out, report_files
from flexarm.errors import ModelError

CODEGEN_EPILOG = """\
examples:
  flexarm codegen bascetta_prototype --out gen/
  flexarm codegen damaren1998 --out gen/ --target fmu --json
  flexarm codegen my_arm.toml --out gen/ --target sfunction --motor-model approximate --no-stiffening

Derives, for the arm and its numbers, the inverse dynamics, mass matrix, bias and gravity
forces, forward dynamics (unrolled LDL^T), energy and end-effector position by the recursive
Newton-Euler formulation over symbols, simplified (common subexpressions, one sine/cosine per
relative joint angle, constants folded, zero terms dropped), and writes flexarm_model.c/.h, a
Makefile and model.json into --out. --target fmu also builds an FMI 2.0 FMU (model exchange and
co-simulation) with the system C compiler; --target sfunction writes a Simulink C MEX
S-function (build it in MATLAB with mex). Prints the operation counts per function (trig, add,
mul, div, sqrt; the rule is in flexarm docs codegen, section 4), those of the plain Euler-Lagrange expansion
(arms with up to 12 coordinates) and FLEXROB's published figures. Needs flexarm[codegen].
"""

FUNCTION_ORDER = ("inverse_dynamics", "mass_matrix", "bias_forces", "gravity_forces",
                  "forward_dynamics", "energy", "end_effector")
OP_KEYS = ("trig", "add", "mul", "div", "sqrt")


def register(add, arm_args) -> None:
    """Add ``codegen`` to the parser (``add`` and ``arm_args`` come from cli.build_parser)."""

    p = add("codegen", "generate an efficient symbolic model of the arm (C, FMU, S-function)",
            CODEGEN_EPILOG, command_codegen, docs=("codegen",))
    arm_args(p)
    model_options(p)
    p.add_argument("--out", metavar="DIR", required=True, help="folder for the generated files")
    p.add_argument("--target", choices=("c", "fmu", "sfunction"), default="c", help="default c")
    p.add_argument("--no-lagrange", action="store_true",
                   help="skip the plain Euler-Lagrange count (seconds for 3 links x 3 modes)")
    p.add_argument("--json", action="store_true", help="print files, op counts and timings as JSON")


def _ops_rows(summary: dict) -> list:
    rows = [[name, *(summary["ops"][name][k] for k in OP_KEYS)] for name in FUNCTION_ORDER]
    el = summary["plain_lagrange"]
    if el:
        rows.append(["inverse dynamics, plain Euler-Lagrange",
                     *(el["inverse_dynamics"][k] for k in OP_KEYS)])
    fr = summary["flexrob"]
    for label, key in (("FLEXROB's arm*: this generator", "generated"),
                       ("FLEXROB's arm*: plain Euler-Lagrange", "plain_lagrange"),
                       ("FLEXROB's arm*: FLEXROB (paper)", "flexrob"),
                       ("FLEXROB's arm*: plain E-L (paper)", "plain_lagrange_paper")):
        rows.append([label, *(fr[key][k] for k in OP_KEYS)])
    return rows


def command_codegen(args) -> int:
    from flexarm.codegen import generate

    spec = load_arm_arg(args.arm, args.example)
    if spec.space == "spatial":
        raise ModelError("space = 'spatial': the code generator derives planar arms only (flexarm docs codegen)")
    model = build_arm_model(spec, args.modes_per_link, args.motor_model, not args.no_stiffening)
    summary = generate(model, args.out, target=args.target, lagrange=not args.no_lagrange)
    if args.json:
        out(dumps_json(summary))
        return 0
    out(f"{summary['arm'] or 'arm'}: nq = {summary['nq']}, target {summary['target']}, "
         f"derived in {summary['derive_s']:.2f} s ({summary['total_s']:.2f} s in all)")
    out(format_table(["function", *OP_KEYS], _ops_rows(summary)))
    out(f"  * inverse dynamics of {summary['flexrob']['model']}")
    if summary["plain_lagrange"] is None and not args.no_lagrange:
        out("  (plain Euler-Lagrange count skipped: more than 12 coordinates)")
    report_files(summary["files"])
    return 0
