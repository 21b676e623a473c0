"""``flexarm check`` and ``flexarm examples``: validate an arm file, list the bundled arms.
Loads only the arm wing (no Numba, no SciPy): it starts in a fraction of a second."""

from __future__ import annotations

from flexarm.arm.examples import example_path, list_examples
from flexarm.arm.spec import load_arm
from flexarm.arm.spec import ArmSpec
from flexarm.cli.text import check_finite, dumps_json, fmt, format_table, load_arm_arg, out

__all__ = ["register"]

CHECK_EPILOG = """\
examples:
  flexarm check damaren1998
  flexarm check --example oakley_cannon --json
  flexarm check my_arm.toml

Prints the links (length, EI, mass, modes and kind, damping), materials, tip bodies,
motors (the stator of joint k rides on link k-1's tip), payload, gravity, total mass,
reach (sum of lengths) and nq (joint angles + modal coordinates). Every problem in the
file is reported as one line: FILE: KEY.PATH = VALUE: expected ...
"""


# --------------------------------------------------------------------------------------------
# flexarm check
# --------------------------------------------------------------------------------------------
def arm_summary(spec: ArmSpec) -> dict:
    """Everything ``flexarm check`` reports, as a JSON-ready dict (SI units, arm-file key names)."""
    links = [_link_summary(i, link) for i, link in enumerate(spec.links, start=1)]
    flexible_base = spec.base is not None
    stator1 = spec.links[0].motor.stator_mass if spec.links[0].motor else 0.0
    base = stator1 if not flexible_base else 0.0
    moving = (sum(l.mass for l in spec.links) + sum(l.tip.mass for l in spec.links if l.tip)
              + sum(l.root.mass for l in spec.links if l.root)
              + sum(l.motor.stator_mass for l in spec.links[1:] if l.motor) + spec.payload.mass)
    if flexible_base:
        moving += spec.base.mass + (spec.base.tip.mass if spec.base.tip else 0.0) + stator1
    return {
        "name": spec.name, "source": spec.source, "space": spec.space, "n_links": spec.n_links,
        "n_modes": list(spec.n_modes), "nq": spec.nq,
        "gravity": list(spec.gravity),
        "initial_theta": None if spec.initial_theta is None else list(spec.initial_theta),
        "links": links, "payload": vars(spec.payload).copy(),
        "base": _link_summary(0, spec.base) if flexible_base else None,
        "moving_mass_kg": moving, "total_mass_kg": moving + base,
        "reach_m": sum(l.length for l in spec.links),
    }


def _link_summary(i: int, link) -> dict:
    """One [[link]] (i >= 1) or the [base] (i = 0) as a JSON-ready dict."""
    return {
        "index": i, "length": link.length, "EI": link.EI, "mass": link.mass,
        "modes": link.modes, "mode_kind": link.mode_kind, "damping_ratio": link.damping_ratio,
        "segments": link.segments, "E": link.E, "density": link.density, "shear_modulus": link.shear_modulus,
        "shear_factor": link.shear_factor,
        "section": None if link.section is None else {
            "shape": link.section.shape, **{k: getattr(link.section, k) for k in
                                            ("width", "height", "diameter", "inner_diameter")
                                            if getattr(link.section, k)},
            "area": link.section.area, "area_moment": link.section.area_moment},
        "tip": None if link.tip is None else vars(link.tip).copy(),
        "motor": None if link.motor is None else vars(link.motor).copy(),
        "joint": link.joint if i else None, "joint_angle": link.joint_angle,
        "root": None if link.root is None or not i else vars(link.root).copy(),
        "spatial": None if link.spatial is None else _spatial_summary(link.spatial, i),
    }


def _spatial_summary(spatial, i: int) -> dict:
    """A spatial link's own keys (docs/spatial.md); the base (i = 0) has no joint axis."""
    summary = {key: list(value) if isinstance(value, tuple) else value
               for key, value in vars(spatial).items()}
    if not i:
        del summary["axis"]
    return summary


def _cmd_check(args) -> int:
    spec = load_arm_arg(args.arm, args.example)
    summary = arm_summary(spec)
    if args.json:
        out(dumps_json(summary))
        return 0
    check_finite(summary)
    out(f"{spec.name or '(unnamed arm)'}: valid arm file ({spec.source})")
    out()
    out("links")
    out(format_table(
        ["link", "length [m]", "EI [N m^2]", "mass [kg]", "modes", "mode kind", "damping", "segments",
         "section"],
        [[i, l.length, l.EI, l.mass, l.modes, l.mode_kind, l.damping_ratio, l.segments,
          "-" if l.section is None else _section_text(l.section)] for i, l in enumerate(spec.links, 1)]))
    if any(l.E is not None or l.shear_modulus is not None for l in spec.links):
        out()
        out("materials")
        out(format_table(["link", "E [Pa]", "density [kg/m^3]", "G [Pa]", "shear factor"],
                          [[i, l.E, l.density, l.shear_modulus, l.shear_factor] for i, l in enumerate(spec.links, 1)]))
    out()
    tips = [(i, l.tip) for i, l in enumerate(spec.links, 1) if l.tip is not None]
    out("tip bodies" + ("" if tips else ": none"))
    if tips:
        out(format_table(["link", "mass [kg]", "inertia [kg m^2]", "radius [m]"],
                          [[i, t.mass, t.inertia, t.radius] for i, t in tips]))
    out()
    motors = [(i, l.motor) for i, l in enumerate(spec.links, 1) if l.motor is not None]
    out("motors" + ("" if motors else ": none"))
    if motors:
        out(format_table(["joint", "rotor inertia [kg m^2]", "gear ratio", "stator mass [kg]",
                           "stator inertia [kg m^2]", "stator on"],
                          [[i, m.rotor_inertia, m.gear_ratio, m.stator_mass, m.stator_inertia,
                            ("base tip" if spec.base is not None else "base") if i == 1 else f"link {i - 1} tip"]
                           for i, m in motors]))
    if spec.base is not None or any(l.joint != "revolute" or l.joint_angle or l.root for l in spec.links):
        out()
        out("joints")
        out(format_table(["link", "joint", "joint angle [rad]", "root mass [kg]", "root inertia [kg m^2]"],
                          [[i, l.joint, l.joint_angle, l.root.mass if l.root else 0.0,
                            l.root.inertia if l.root else 0.0] for i, l in enumerate(spec.links, 1)]))
    if spec.space == "spatial":
        out()
        out("spatial links (flexarm docs spatial)")
        out(format_table(["link", "axis", "mount rpy [rad]", "EI_y [N m^2]", "GJ [N m^2]",
                           "rho I_p [kg m]", "modes y/z/t"],
                          [[name, "-" if name == "base" else " ".join(fmt(x) for x in s.axis),
                            " ".join(fmt(x) for x in s.mount_rpy), s.EI_y, s.GJ, s.polar_mass,
                            f"{l.modes}/{s.modes_out_of_plane}/{s.torsion_modes}"]
                           for name, l in _bodies(spec) for s in [l.spatial]]))
    if spec.base is not None:
        out()
        out(_base_line(spec.base))
    out()
    p = spec.payload
    out(f"payload: mass {fmt(p.mass)} kg, inertia {fmt(p.inertia)} kg m^2, radius {fmt(p.radius)} m")
    out(f"gravity: [{', '.join(fmt(g) for g in spec.gravity)}] m/s^2")
    if spec.initial_theta is not None:
        out(f"initial theta: [{', '.join(fmt(t) for t in spec.initial_theta)}] rad")
    out(f"total mass: {fmt(summary['total_mass_kg'])} kg (moving: {fmt(summary['moving_mass_kg'])} kg, "
        + ("with the flexible base)" if spec.base is not None else "without the base motor's stator)"))
    out(f"reach: {fmt(summary['reach_m'])} m (sum of link lengths)")
    out(f"nq: {spec.nq} ({spec.n_links} joint coordinates + {spec.nq - spec.n_links} modal coordinates)")
    return 0


def _bodies(spec: ArmSpec) -> list:
    """(row name, body) of the flexible base, if any, then of every link."""
    base = [] if spec.base is None else [("base", spec.base)]
    return base + list(enumerate(spec.links, 1))


def _base_line(base) -> str:
    """The flexible base in one line (a spatial one: its modes in plane / out of plane /
    torsion, and its mounting rotation)."""
    s = base.spatial
    modes = (f"{base.modes} {base.mode_kind} mode{'' if base.modes == 1 else 's'}" if s is None
             else f"{base.mode_kind} modes y/z/t {base.modes}/{s.modes_out_of_plane}/{s.torsion_modes}")
    modes += f", mounted at {fmt(base.joint_angle)} rad"
    if s is not None:
        modes += f", mount rpy {' '.join(fmt(x) for x in s.mount_rpy)} rad"
    return (f"flexible base: length {fmt(base.length)} m, EI {fmt(base.EI)} N m^2, mass "
            f"{fmt(base.mass)} kg, {modes}"
            + (f", tip body {fmt(base.tip.mass)} kg / {fmt(base.tip.inertia)} kg m^2" if base.tip else ""))


def _section_text(section) -> str:
    if section.shape == "rectangle":
        return f"rectangle {section.width:g} x {section.height:g}"
    if section.shape == "circle":
        return f"circle d {section.diameter:g}"
    return f"tube d {section.diameter:g} / {section.inner_diameter:g}"


# --------------------------------------------------------------------------------------------
# flexarm examples
# --------------------------------------------------------------------------------------------
def _cmd_examples(args) -> int:
    rows = []
    for name in list_examples():
        spec = load_arm(example_path(name))
        rows.append([name, spec.n_links, spec.nq, spec.name])
    if args.json:
        out(dumps_json([{"name": r[0], "n_links": r[1], "nq": r[2], "title": r[3],
                          "path": str(example_path(r[0]))} for r in rows]))
        return 0
    out(format_table(["name", "links", "nq", "arm"], rows, indent=""))
    return 0


def register(add, arm_args) -> None:
    """Add ``check`` and ``examples`` to the parser."""
    p = add("check", "validate an arm file and print a summary", CHECK_EPILOG, _cmd_check,
            docs=("arm-file", "conventions"))
    arm_args(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p = add("examples", "list the bundled arm files",
            "examples:\n  flexarm examples\n  flexarm examples --json\n", _cmd_examples,
            docs=("arm-file",))
    p.add_argument("--json", action="store_true", help="print the list as JSON")
