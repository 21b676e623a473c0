"""``flexarm beam``: one link as a cantilever (:func:`flexarm.link.cantilever.beam_analysis`)."""

from __future__ import annotations

import math
import os

from flexarm.arm.spec import MAX_MODES
from flexarm.cli.text import (dumps_json, fmt, format_table, int_option, load_arm_arg, out,
                              report_files)
from flexarm.errors import OptionError
from flexarm.link.cantilever import TIP_CHOICES, beam_analysis

__all__ = ["register"]

BEAM_EPILOG = """\
examples:
  flexarm beam damaren1998 --link 2
  flexarm beam bascetta_prototype --link 1 --modes 4 --json
  flexarm beam morris_madani --link 1 --tip total --sections 6 --plot link1.png
  flexarm beam damaren1998 --link 1 --gravity 9.81

Link K is clamped at its root and analysed alone:
  * frequencies_hz: Euler-Bernoulli modes with the tip body (--tip own: the link's
    [link.tip]; --tip total: plus the next joint's stator, or the payload for the last link;
    --tip outboard: the total inertia, and all outboard mass lumped at the tip, as Morris &
    Madani eq. 40 and 47);
  * frequencies_shear_corrected_hz (Morris & Madani eq. 29 applied to frequencies_hz) and
    frequencies_timoshenko_hz (exact Timoshenko cantilever with rotary inertia, without the
    tip body): need shear_modulus and a [link.section] (null otherwise);
  * out_of_plane_frequencies_hz (bending out of the plane, E I_out, with the tip mass; needs
    a section and E) and torsion_frequencies_hz (the clamped-free shaft (2k-1)/(4l)
    sqrt(G J / (rho I_p)), Saint-Venant J; needs a section, density and shear_modulus);
  * static: the link held along the world x axis in the arm's gravity (or --gravity G,
    perpendicular to the link): tip deflection (along gravity), tip slope (counter-clockwise)
    and tip position by linear theory (eq. 1-4), Morris's correction with --sections N
    (eq. 5-8) and the exact elastica; horizontal_m is the exact tip's x coordinate.
"""



def _plot_beam(result: dict, path: str) -> None:
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flexarm.sim.plot import save_figure   # atomic: temporary file in the same folder, then os.replace
    fb, n, mu, iota = result["_curves"]["basis"]
    l = result["length_m"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 7))
    if n:
        basis = fb.make_basis("clamped-tip", n, l, mu, iota)
        x = np.linspace(0.0, l, 201)
        for j, (phi, f) in enumerate(zip(basis.shapes(x), result["frequencies_hz"]), start=1):
            ax1.plot(x, phi, label=f"mode {j}: {f:.4g} Hz")
        ax1.legend(fontsize=8)
    ax1.set_xlabel("x [m]")
    ax1.set_ylabel("phi (normalised)")
    ax1.set_title(f"link {result['link']} as a cantilever: mode shapes (tip body {result['tip']})")
    ax1.grid(alpha=0.3)
    for key, style in (("linear", "--"), ("corrected", "o-"), ("exact", "-")):
        xs, ys = result["_curves"][key]
        ax2.plot(xs, ys, style, label=key)
    ax2.plot([0, l], [0, 0], "k:", lw=1, label="undeformed")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    ax2.set_title(f"static deflection, g = {result['static']['gravity_mps2']:g} m/s^2")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, "--plot")


def _check_plot_target(path: str) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise OptionError("--plot", path, f"expected a file in an existing folder ({folder} does not exist)")
    if not path.lower().endswith((".png", ".pdf", ".svg")):
        raise OptionError("--plot", path, "expected a file name ending in .png, .pdf or .svg")


def _cmd_beam(args) -> int:
    spec = load_arm_arg(args.arm, args.example)
    k = int_option("--link", args.link, 1, spec.n_links, f"the arm has {spec.n_links} link"
                                                         f"{'s' if spec.n_links != 1 else ''}")
    modes = None if args.modes is None else int_option("--modes", args.modes, 1, MAX_MODES)
    sections = int_option("--sections", args.sections, 1, 10000)
    gravity = None
    if args.gravity is not None:
        try:
            gravity = float(args.gravity)
        except ValueError:
            raise OptionError("--gravity", args.gravity, "expected a finite number >= 0 (m/s^2)") from None
        if not (math.isfinite(gravity) and 0.0 <= gravity <= 1e3):
            raise OptionError("--gravity", args.gravity, "expected a finite number in [0, 1000] (m/s^2)")
    if args.plot is not None:
        _check_plot_target(args.plot)
    import numpy as np

    with np.errstate(all="ignore"):   # an overflow shows up as a non-finite number: ModelError below
        result = beam_analysis(spec, k, modes=modes, sections=sections, tip=args.tip, gravity=gravity)
    public = {key: value for key, value in result.items() if not key.startswith("_")}
    dumps_json(public)   # the finiteness check for the table, before any file is written
    files = [] if args.plot is None else [args.plot]
    if args.plot is not None:
        _plot_beam(result, args.plot)
    if args.json:
        out(dumps_json({**public, "files": files}))
        return 0
    s = public["static"]
    out(f"link {k} of {spec.name or spec.source} as a cantilever: l = {fmt(public['length_m'])} m, "
         f"EI = {fmt(public['EI_Nm2'])} N m^2, mass = {fmt(public['mass_kg'])} kg, "
         f"tip body ({args.tip}) {fmt(public['tip_mass_kg'])} kg, {fmt(public['tip_inertia_kgm2'])} kg m^2")
    out()
    out("natural frequencies (clamped root)")
    sc, ti = public["frequencies_shear_corrected_hz"], public["frequencies_timoshenko_hz"]
    rows = [[j + 1, public["beta_l"][j], public["frequencies_hz"][j], public["frequencies_clamped_free_hz"][j],
             None if sc is None else sc[j], None if ti is None else ti[j]] for j in range(public["modes"])]
    bare = public["tip_mass_kg"] == 0.0 and public["tip_inertia_kgm2"] == 0.0
    out(format_table(["mode", "beta l", "f [Hz]", "f no tip body [Hz]", "f shear-corrected [Hz]",
                       "f Timoshenko [Hz]" if bare else "f Timoshenko, no tip body [Hz]"], rows))
    if sc is None:
        out(f"  (shear columns: {public['shear']['reason']})")
    else:
        out(f"  (shear: kappa = {fmt(public['shear']['shear_factor'])}, kappa A G = "
             f"{fmt(public['shear']['shear_stiffness_N'])} N; shear-corrected = Morris & Madani eq. 29 on f; "
             "Timoshenko = exact, with rotary inertia)")
    out()
    out(f"static deflection: link along x, gravity {fmt(s['gravity_mps2'])} m/s^2 along "
         f"[{fmt(s['load_direction'][0])}, {fmt(s['load_direction'][1])}] in the link frame")
    out(format_table(["model", "tip deflection [m]", "tip slope [rad]", "tip x [m]", "tip y [m]"],
                      [[name if name != "corrected" else f"corrected ({sections} sections)",
                        s["tip_deflection_m"][name], s["tip_slope_rad"][name],
                        s["tip_position_m"][name][0], s["tip_position_m"][name][1]]
                       for name in ("linear", "corrected", "exact")]))
    out(f"  tip deflection is measured along gravity; slope counter-clockwise; holding torque "
         f"(exact) {fmt(s['holding_torque_Nm'])} N m")
    if s["gravity_mps2"] == 0.0:
        out("  (this arm has no gravity; add --gravity 9.81 to see the sag of a link in a vertical plane)")
    report_files(files)
    return 0


def register(add, arm_args) -> None:
    """Add ``beam`` to the parser."""
    p = add("beam", "analyse one link as a cantilever (frequencies, static deflection)", BEAM_EPILOG,
            _cmd_beam, docs=("beam", "statics"))
    arm_args(p)
    p.add_argument("--link", metavar="K", default="1", help="link number, 1 = next to the base (default 1)")
    p.add_argument("--modes", metavar="M", default=None,
                   help=f"number of modes (1..{MAX_MODES}; default: the link's modes, 3 for a rigid link)")
    p.add_argument("--sections", metavar="N", default="6",
                   help="sections of Morris's correction factor (default 6, as the paper)")
    p.add_argument("--tip", choices=TIP_CHOICES, default="own",
                   help="tip body: the link's own (default), the total at its tip, or all outboard mass")
    p.add_argument("--gravity", metavar="G", default=None,
                   help="gravity in m/s^2, perpendicular to the link (default: the arm's gravity)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw the mode shapes and the deflected link")
