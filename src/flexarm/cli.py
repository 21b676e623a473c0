"""The ``flexarm`` command: a thin layer over the library.

``main(argv) -> int``. Every user mistake (a bad arm file, a bad option, a request the model
cannot answer) prints ONE line ``flexarm: ...`` on stderr and returns 2; ``--help`` returns 0. A
bug in flexarm still shows its traceback. Reusable helpers for later subcommands:
:func:`parse_angles` (``"0,90deg"`` -> radians), :func:`format_table` (aligned text tables),
:func:`dumps_json` (finite-only JSON), :func:`load_arm_arg` (a path or a bundled arm's name).
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import os
import sys
from typing import Any, Callable, Sequence

from . import __version__
from .errors import ArmFileError, FlexarmError, ModelError, OptionError
from .examples import example_path, is_example, list_examples
from .spec import MAX_MODES, ArmSpec, load_arm

__all__ = ["main", "build_parser", "parse_angles", "format_table", "dumps_json", "load_arm_arg",
           "int_option", "UsageError"]


# --------------------------------------------------------------------------------------------
# Argument parsing that never prints more than one line on an error
# --------------------------------------------------------------------------------------------
class UsageError(FlexarmError):
    """A command-line usage error found by argparse (printed as one line, exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors raise :class:`UsageError` (one line + a ``--help`` hint)."""

    def error(self, message: str):  # type: ignore[override]
        message = " ".join(str(message).split())
        if "invalid choice" in message and hasattr(self, "_flexarm_commands"):
            word = message.split("invalid choice: ", 1)[1].split(" ", 1)[0].strip("'\"")
            close = difflib.get_close_matches(word, self._flexarm_commands, n=1)
            if close:
                message += f"; did you mean {close[0]!r}?"
        raise UsageError(f"{message} (see '{self.prog} --help')")


_FORMATTER = argparse.RawDescriptionHelpFormatter


# --------------------------------------------------------------------------------------------
# Reusable helpers
# --------------------------------------------------------------------------------------------
_UNITS = {"deg": math.pi / 180.0, "°": math.pi / 180.0, "rad": 1.0}


def parse_angles(text: str, option: str = "angles", count: int | None = None) -> list[float]:
    """Parse a comma-separated list of angles into radians.

    Each item may end in ``deg`` (or ``°``) or ``rad``. A unit on the last item applies to every
    item without one (``"90,90deg"``: both in degrees); otherwise an item without a unit is in
    radians, and then it must be 0 when another item says ``deg`` (``"30,45deg,1"`` is refused
    rather than read as 30 degrees and 1 radian).

    Parameters
    ----------
    text : str
        e.g. ``"0,90deg"``, ``"0.1, -0.2rad"``, ``"30deg,45deg"``.
    option : str
        The option name used in error messages (``--theta``).
    count : int, optional
        The number of angles required (e.g. the number of joints).

    Returns
    -------
    list of float
        The angles in radians.

    Raises
    ------
    OptionError
        Empty items, non-numbers, non-finite values, unit mix-ups or a wrong count.

    Examples
    --------
    >>> [round(a, 6) for a in parse_angles("0,90deg")]
    [0.0, 1.570796]
    """
    if not isinstance(text, str) or not text.strip():
        raise OptionError(option, repr(text), "expected comma-separated angles such as 0,90deg (unit deg or rad; default rad)")
    values: list[float] = []
    units: list[str | None] = []
    for item in text.split(","):
        raw = item.strip()
        unit = next((u for u in _UNITS if raw.lower().endswith(u)), None)
        number = raw[: -len(unit)].strip() if unit else raw
        try:
            value = float(number)
        except ValueError:
            raise OptionError(option, repr(text), f"{raw!r} is not an angle; expected numbers with an optional "
                                                  "deg or rad suffix, e.g. 0,90deg") from None
        if not math.isfinite(value) or abs(value) > 1e6:
            raise OptionError(option, repr(text), f"{raw!r}: expected a finite angle")
        values.append(value * _UNITS[unit] if unit else value)
        units.append(unit)
    # a unit on the last item is the list's unit: "90,90deg" is two right angles
    if units and units[-1] is not None:
        values = [value if unit else value * _UNITS[units[-1]] for value, unit in zip(values, units)]
        units = [unit or units[-1] for unit in units]
    if any(u in ("deg", "°") for u in units):
        for raw, unit, value in zip(text.split(","), units, values):
            if unit is None and value != 0.0:
                raise OptionError(option, repr(text), f"{raw.strip()!r} has no unit (radians) next to angles in deg; "
                                                      f"write {raw.strip()}deg or {raw.strip()}rad")
    if count is not None and len(values) != count:
        raise OptionError(option, repr(text), f"expected {count} angle{'s' if count != 1 else ''}, got {len(values)}")
    return values


def int_option(option: str, text: Any, low: int, high: int, what: str = "") -> int:
    """An integer option within ``low..high`` (OptionError otherwise)."""
    expected = f"expected an integer {low}..{high}" + (f" ({what})" if what else "")
    if isinstance(text, bool):
        raise OptionError(option, text, expected)
    try:
        value = int(str(text).strip())
    except ValueError:
        raise OptionError(option, repr(text) if not str(text).strip() else text, expected) from None
    if not low <= value <= high:
        raise OptionError(option, text, expected)
    return value


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value + 0.0:.6g}"   # + 0.0 turns -0.0 into 0.0
    return str(value)


def format_table(headers: Sequence[str], rows: Sequence[Sequence[Any]], indent: str = "  ") -> str:
    """An aligned text table: numbers right-aligned (6 significant digits), text left-aligned.

    Parameters
    ----------
    headers : sequence of str
    rows : sequence of sequences
        Cells: float, int, str, bool or None (shown as ``-``).
    indent : str
        Prefix of every line.

    Returns
    -------
    str
        The table, lines joined by newlines, no trailing newline.
    """
    cells = [[_fmt(c) for c in row] for row in rows]
    numeric = [all(isinstance(row[j], (int, float)) and not isinstance(row[j], bool) or row[j] is None
                   for row in rows) if rows else False for j in range(len(headers))]
    widths = [max([len(h)] + [len(r[j]) for r in cells]) for j, h in enumerate(headers)]

    def line(values):
        parts = [v.rjust(w) if num else v.ljust(w) for v, w, num in zip(values, widths, numeric)]
        return (indent + "  ".join(parts)).rstrip()

    return "\n".join([line(headers)] + [line(r) for r in cells])


def _finite_tree(obj: Any, path: str) -> Any:
    """Copy of a JSON tree with floats checked finite (ModelError naming the key if not)."""
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return obj
    if isinstance(obj, float) or hasattr(obj, "dtype"):
        if hasattr(obj, "tolist"):
            obj = obj.tolist()
            if isinstance(obj, list):
                return [_finite_tree(v, f"{path}[{i}]") for i, v in enumerate(obj)]
            if isinstance(obj, (bool, int)):
                return obj
        value = float(obj) + 0.0   # -0.0 -> 0.0
        if not math.isfinite(value):
            raise ModelError(f"{path or 'result'} = {value}: the model gave a non-finite number for this arm "
                             "(check the arm's magnitudes)")
        return value
    if isinstance(obj, dict):
        return {str(k): _finite_tree(v, f"{path}.{k}" if path else str(k)) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_tree(v, f"{path}[{i}]") for i, v in enumerate(obj)]
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def dumps_json(obj: Any) -> str:
    """JSON text (indent 2) in which every number is finite; a NaN/inf raises ModelError."""
    return json.dumps(_finite_tree(obj, ""), indent=2, allow_nan=False)


def _check_finite(values: dict[str, Any]) -> None:
    """ModelError when a number to be printed in a table is not finite."""
    _finite_tree(values, "")


def load_arm_arg(arg: str | None, example: str | None = None) -> ArmSpec:
    """The arm named on the command line: a file path, or a bundled arm's name.

    A path that exists wins; otherwise a bundled name (``damaren1998``, with or without
    ``.toml``) is looked up; ``example`` (from ``--example``) always means a bundled arm.
    """
    if example is not None:
        if arg is not None:
            raise OptionError("--example", example, "give either an ARM file or --example NAME, not both")
        return load_arm(example_path(example))
    if arg is None:
        raise OptionError("ARM", "(missing)", "expected an arm file or a bundled arm name "
                                              f"({', '.join(list_examples())})")
    if os.path.exists(arg):
        return load_arm(arg)
    if is_example(arg):
        return load_arm(example_path(arg))
    if os.sep not in arg and "/" not in arg and not arg.endswith(".toml"):
        close = difflib.get_close_matches(arg, list_examples(), n=1, cutoff=0.5)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise ArmFileError(arg or "''", None, f"no such file, and no bundled arm of that name; {hint}"
                                      f"bundled arms: {', '.join(list_examples())}")
    return load_arm(arg)


def _out(text: str = "") -> None:
    sys.stdout.write(text + "\n")


# --------------------------------------------------------------------------------------------
# flexarm check
# --------------------------------------------------------------------------------------------
def arm_summary(spec: ArmSpec) -> dict:
    """Everything ``flexarm check`` reports, as a JSON-ready dict (SI units, arm-file key names)."""
    links = []
    for i, link in enumerate(spec.links, start=1):
        links.append({
            "index": i, "length": link.length, "EI": link.EI, "mass": link.mass,
            "modes": link.modes, "mode_kind": link.mode_kind, "damping_ratio": link.damping_ratio,
            "E": link.E, "density": link.density, "shear_modulus": link.shear_modulus,
            "shear_factor": link.shear_factor,
            "section": None if link.section is None else {
                "shape": link.section.shape, **{k: getattr(link.section, k) for k in
                                                ("width", "height", "diameter", "inner_diameter")
                                                if getattr(link.section, k)},
                "area": link.section.area, "area_moment": link.section.area_moment},
            "tip": None if link.tip is None else vars(link.tip).copy(),
            "motor": None if link.motor is None else vars(link.motor).copy(),
        })
    base = spec.links[0].motor.stator_mass if spec.links[0].motor else 0.0
    moving = (sum(l.mass for l in spec.links) + sum(l.tip.mass for l in spec.links if l.tip)
              + sum(l.motor.stator_mass for l in spec.links[1:] if l.motor) + spec.payload.mass)
    return {
        "name": spec.name, "source": spec.source, "n_links": spec.n_links,
        "n_modes": list(spec.n_modes), "nq": spec.nq,
        "gravity": list(spec.gravity),
        "initial_theta": None if spec.initial_theta is None else list(spec.initial_theta),
        "links": links, "payload": vars(spec.payload).copy(),
        "moving_mass_kg": moving, "total_mass_kg": moving + base,
        "reach_m": sum(l.length for l in spec.links),
    }


def _cmd_check(args) -> int:
    spec = load_arm_arg(args.arm, args.example)
    summary = arm_summary(spec)
    if args.json:
        _out(dumps_json(summary))
        return 0
    _check_finite(summary)
    _out(f"{spec.name or '(unnamed arm)'}: valid arm file ({spec.source})")
    _out()
    _out("links")
    _out(format_table(
        ["link", "length [m]", "EI [N m^2]", "mass [kg]", "modes", "mode kind", "damping", "section"],
        [[i, l.length, l.EI, l.mass, l.modes, l.mode_kind, l.damping_ratio,
          "-" if l.section is None else _section_text(l.section)] for i, l in enumerate(spec.links, 1)]))
    if any(l.E is not None or l.shear_modulus is not None for l in spec.links):
        _out()
        _out("materials")
        _out(format_table(["link", "E [Pa]", "density [kg/m^3]", "G [Pa]", "shear factor"],
                          [[i, l.E, l.density, l.shear_modulus, l.shear_factor] for i, l in enumerate(spec.links, 1)]))
    _out()
    tips = [(i, l.tip) for i, l in enumerate(spec.links, 1) if l.tip is not None]
    _out("tip bodies" + ("" if tips else ": none"))
    if tips:
        _out(format_table(["link", "mass [kg]", "inertia [kg m^2]", "radius [m]"],
                          [[i, t.mass, t.inertia, t.radius] for i, t in tips]))
    _out()
    motors = [(i, l.motor) for i, l in enumerate(spec.links, 1) if l.motor is not None]
    _out("motors" + ("" if motors else ": none"))
    if motors:
        _out(format_table(["joint", "rotor inertia [kg m^2]", "gear ratio", "stator mass [kg]",
                           "stator inertia [kg m^2]", "stator on"],
                          [[i, m.rotor_inertia, m.gear_ratio, m.stator_mass, m.stator_inertia,
                            "base" if i == 1 else f"link {i - 1} tip"] for i, m in motors]))
    _out()
    p = spec.payload
    _out(f"payload: mass {_fmt(p.mass)} kg, inertia {_fmt(p.inertia)} kg m^2, radius {_fmt(p.radius)} m")
    _out(f"gravity: [{_fmt(spec.gravity[0])}, {_fmt(spec.gravity[1])}] m/s^2")
    if spec.initial_theta is not None:
        _out(f"initial theta: [{', '.join(_fmt(t) for t in spec.initial_theta)}] rad")
    _out(f"total mass: {_fmt(summary['total_mass_kg'])} kg (moving: {_fmt(summary['moving_mass_kg'])} kg, "
         "without the base motor's stator)")
    _out(f"reach: {_fmt(summary['reach_m'])} m (sum of link lengths)")
    _out(f"nq: {spec.nq} ({spec.n_links} joint angles + {sum(spec.n_modes)} modal coordinates)")
    return 0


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
        _out(dumps_json([{"name": r[0], "n_links": r[1], "nq": r[2], "title": r[3],
                          "path": str(example_path(r[0]))} for r in rows]))
        return 0
    _out(format_table(["name", "links", "nq", "arm"], rows, indent=""))
    return 0


# --------------------------------------------------------------------------------------------
# flexarm beam
# --------------------------------------------------------------------------------------------
TIP_CHOICES = ("own", "total", "outboard")
MAX_TIP_RATIO = 1e10        # beam.tip_body_roots scans from beta l = 1e-3: m_t/m up to ~3e12 is resolved
MAX_ELASTICA_LOAD = 100.0   # dimensionless load; the elastica takes ~2 s there and grows linearly
MAX_BEAM_RATIO = 1.0        # I/(A l^2) and EI/(kappa A G l^2) beyond which a link is not a beam


def _tip_load(spec: ArmSpec, k: int, which: str) -> tuple[float, float]:
    """(mass, inertia) at link k's tip.

    own: the link's [link.tip]; total: plus the next joint's stator (or the payload for the last
    link), the "total tip body" of docs/conventions.md; outboard: the total inertia, and as mass
    everything outboard of the tip lumped there (Morris & Madani's m_l, eq. 40, 47).
    """
    link = spec.links[k - 1]
    mass = link.tip.mass if link.tip else 0.0
    inertia = link.tip.inertia if link.tip else 0.0
    if which == "outboard":
        _, inertia = _tip_load(spec, k, "total")
        for j, other in enumerate(spec.links[k:], start=k + 1):
            mass += other.mass + (other.tip.mass if other.tip else 0.0)
            mass += other.motor.stator_mass if other.motor else 0.0
        return mass + spec.payload.mass, inertia
    if which == "total":
        if k < spec.n_links and spec.links[k].motor is not None:
            mass += spec.links[k].motor.stator_mass
            inertia += spec.links[k].motor.stator_inertia
        if k == spec.n_links:
            mass += spec.payload.mass
            inertia += spec.payload.inertia
    return mass, inertia


def beam_analysis(spec: ArmSpec, k: int, modes: int | None = None, sections: int = 6,
                  tip: str = "own", gravity: float | None = None, samples: int = 101) -> dict:
    """Link k (1-based) of ``spec`` as a cantilever: frequencies and static deflection.

    Returns the JSON-ready dict that ``flexarm beam --json`` prints (see its --help); the
    sampled shapes for a plot are under the private key ``"_curves"``.
    """
    from . import beam as fb
    from . import statics as st

    link = spec.links[k - 1]
    n = modes if modes is not None else (link.modes or 3)
    m_t, j_t = _tip_load(spec, k, tip)
    l, EI, m = link.length, link.EI, link.mass
    mu, iota = m_t / m, j_t / (m * l * l)
    if not (mu <= MAX_TIP_RATIO and iota <= MAX_TIP_RATIO):
        raise ModelError(f"link {k}: tip body / link ratios m_t/m = {mu:.3g}, J_t/(m l^2) = {iota:.3g} exceed "
                         f"{MAX_TIP_RATIO:g}; the link is negligible next to its tip body (model it as rigid, modes = 0)")
    scale = math.sqrt(EI / (m * l**3)) / (2.0 * math.pi)    # f = (beta l)^2 sqrt(EI / (rho l^4)) / 2 pi
    beta_tip = fb.tip_body_roots(n, mu, iota)
    beta_cf = fb.clamped_free_roots(n)
    freqs = [float(b * b * scale) for b in beta_tip]
    shear = _shear_frequencies(link, n, mu, iota, beta_tip, freqs)

    # statics: the link held along the world x axis in the arm's gravity (or --gravity g, -y)
    if gravity is None:
        direction, g = st.gravity_in_link_frame(spec.gravity, 0.0)
    else:
        direction, g = (0.0, -1.0), gravity
    q, P = m / l * g, m_t * g
    load = (P * l * l + q * l**3 / 2) / EI     # the elastica's continuation measure
    if load > MAX_ELASTICA_LOAD:
        raise ModelError(f"link {k}: load too large for the exact elastica: (P l^2 + q l^3/2) / EI = {load:.3g} > "
                         f"{MAX_ELASTICA_LOAD:g} (the link would hang almost along gravity); lower --gravity or "
                         "stiffen the link")
    lin = st.linear_deflection(l, EI, q=q, P=P, direction=direction, samples=samples)
    cor = st.corrected_deflection(l, EI, q=q, P=P, direction=direction, sections=sections)
    exa = st.elastica_deflection(l, EI, q=q, P=P, direction=direction, samples=samples)
    result = {
        "arm": spec.name, "source": spec.source, "link": k,
        "length_m": l, "EI_Nm2": EI, "mass_kg": m, "modes": n,
        "tip": tip, "tip_mass_kg": m_t, "tip_inertia_kgm2": j_t,
        "tip_mass_ratio": mu, "tip_inertia_ratio": iota,
        "beta_l": [float(b) for b in beta_tip],
        "frequencies_hz": freqs,
        "frequencies_clamped_free_hz": [float(b * b * scale) for b in beta_cf],
        "frequencies_shear_corrected_hz": shear["corrected"],
        "frequencies_timoshenko_hz": shear["timoshenko"],
        "shear": shear["info"],
        "static": {
            "gravity_mps2": float(g), "load_direction": [float(direction[0]), float(direction[1])],
            "sections": sections,
            "tip_deflection_m": {"linear": lin.tip_deflection, "corrected": cor.tip_deflection,
                                 "exact": exa.tip_deflection},
            "tip_slope_rad": {"linear": lin.tip_angle, "corrected": cor.tip_angle, "exact": exa.tip_angle},
            "tip_position_m": {"linear": [float(v) for v in lin.tip], "corrected": [float(v) for v in cor.tip],
                               "exact": [float(v) for v in exa.tip]},
            "horizontal_m": float(exa.tip[0]),
            "holding_torque_Nm": exa.holding_torque,
        },
        "_curves": {"linear": (lin.x, lin.w), "corrected": (cor.nodes[:, 0], cor.nodes[:, 1]),
                    "exact": (exa.x, exa.y), "basis": (fb, n, mu, iota)},
    }
    return result


def _shear_frequencies(link, n, mu, iota, beta_tip, freqs) -> dict:
    """Shear-corrected (Morris & Madani eq. 29) and Timoshenko frequencies (Hz), via flexarm.vibration.

    Both None when the link has no shear modulus or no section (A and kappa unknown). The
    shear correction is applied to the tip-body modes of ``frequencies_hz``; the exact
    Timoshenko cantilever (shear and rotary inertia) is the bare clamped-free link.
    """
    info: dict = {"available": False, "reason": None}
    if link.shear_modulus is None or link.section is None:
        info["reason"] = "the link has no shear_modulus and [link.section]"
        return {"corrected": None, "timoshenko": None, "info": info}
    import numpy as np

    from . import vibration

    area, moment = link.section.area, link.section.area_moment
    kappa = link.shear_factor
    shear_stiffness = kappa * area * link.shear_modulus                # kappa A G (N)
    slender = moment / (area * link.length**2)                         # r^2 / l^2
    shear_flex = link.EI / (shear_stiffness * link.length**2)          # EI / (kappa A G l^2)
    if not (slender <= MAX_BEAM_RATIO and shear_flex <= MAX_BEAM_RATIO):
        info["reason"] = (f"outside the beam model: I/(A l^2) = {slender:.3g}, EI/(kappa A G l^2) = {shear_flex:.3g} "
                          f"(each must be <= {MAX_BEAM_RATIO:g})")
        return {"corrected": None, "timoshenko": None, "info": info}
    omega = 2.0 * math.pi * np.asarray(freqs)
    corrected = vibration.shear_corrected_frequencies(omega, np.asarray(beta_tip) / link.length, link.EI,
                                                      shear_stiffness) / (2.0 * math.pi)
    rho = link.mass / link.length
    timoshenko = vibration.timoshenko_cantilever_frequencies(n, link.length, link.EI, rho, shear_stiffness,
                                                             rho * moment / area) / (2.0 * math.pi)
    info.update(available=True, shear_factor=kappa, area_m2=area, area_moment_m4=moment,
                shear_modulus_Pa=link.shear_modulus, shear_stiffness_N=shear_stiffness,
                timoshenko_includes_tip_body=False)
    del info["reason"]
    return {"corrected": [float(f) for f in corrected], "timoshenko": [float(f) for f in timoshenko],
            "info": info}


def _plot_beam(result: dict, path: str) -> None:
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plot import save_figure   # atomic: temporary file in the same folder, then os.replace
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
    text = dumps_json(public)   # also the finiteness check for the table
    if args.plot is not None:
        _plot_beam(result, args.plot)
    if args.json:
        _out(text)
        return 0
    s = public["static"]
    _out(f"link {k} of {spec.name or spec.source} as a cantilever: l = {_fmt(public['length_m'])} m, "
         f"EI = {_fmt(public['EI_Nm2'])} N m^2, mass = {_fmt(public['mass_kg'])} kg, "
         f"tip body ({args.tip}) {_fmt(public['tip_mass_kg'])} kg, {_fmt(public['tip_inertia_kgm2'])} kg m^2")
    _out()
    _out("natural frequencies (clamped root)")
    sc, ti = public["frequencies_shear_corrected_hz"], public["frequencies_timoshenko_hz"]
    rows = [[j + 1, public["beta_l"][j], public["frequencies_hz"][j], public["frequencies_clamped_free_hz"][j],
             None if sc is None else sc[j], None if ti is None else ti[j]] for j in range(public["modes"])]
    bare = public["tip_mass_kg"] == 0.0 and public["tip_inertia_kgm2"] == 0.0
    _out(format_table(["mode", "beta l", "f [Hz]", "f no tip body [Hz]", "f shear-corrected [Hz]",
                       "f Timoshenko [Hz]" if bare else "f Timoshenko, no tip body [Hz]"], rows))
    if sc is None:
        _out(f"  (shear columns: {public['shear']['reason']})")
    else:
        _out(f"  (shear: kappa = {_fmt(public['shear']['shear_factor'])}, kappa A G = "
             f"{_fmt(public['shear']['shear_stiffness_N'])} N; shear-corrected = Morris & Madani eq. 29 on f; "
             "Timoshenko = exact, with rotary inertia)")
    _out()
    _out(f"static deflection: link along x, gravity {_fmt(s['gravity_mps2'])} m/s^2 along "
         f"[{_fmt(s['load_direction'][0])}, {_fmt(s['load_direction'][1])}] in the link frame")
    _out(format_table(["model", "tip deflection [m]", "tip slope [rad]", "tip x [m]", "tip y [m]"],
                      [[name if name != "corrected" else f"corrected ({sections} sections)",
                        s["tip_deflection_m"][name], s["tip_slope_rad"][name],
                        s["tip_position_m"][name][0], s["tip_position_m"][name][1]]
                       for name in ("linear", "corrected", "exact")]))
    _out(f"  tip deflection is measured along gravity; slope counter-clockwise; holding torque "
         f"(exact) {_fmt(s['holding_torque_Nm'])} N m")
    if s["gravity_mps2"] == 0.0:
        _out("  (this arm has no gravity; add --gravity 9.81 to see the sag of a link in a vertical plane)")
    if args.plot is not None:
        _out(f"plot written to {args.plot}")
    return 0


# --------------------------------------------------------------------------------------------
# The parser
# --------------------------------------------------------------------------------------------
_MAIN_EPILOG = """\
examples:
  flexarm examples                          list the bundled arms (the seed papers' arms)
  flexarm check damaren1998                 validate an arm and print its summary
  flexarm check my_arm.toml --json          the same as JSON
  flexarm beam bascetta_prototype --link 1  one link as a cantilever: frequencies, sag
  flexarm modes damaren1998 --theta 0,90deg  vibration modes of the whole arm
  flexarm simulate damaren1998 --trajectory cycloidal --to 90,90deg --duration 5 --t-end 10
                                            simulate a manoeuvre (see flexarm simulate --help)
  flexarm demo --out demo-output            the tour: summaries and plots of the Damaren arm

An ARM is a TOML file (keys: docs/arm-file.md) or the name of a bundled arm.
Errors print one line and exit with status 2.
"""

_CHECK_EPILOG = """\
examples:
  flexarm check damaren1998
  flexarm check --example oakley_cannon --json
  flexarm check my_arm.toml

Prints the links (length, EI, mass, modes and kind, damping), materials, tip bodies,
motors (the stator of joint k rides on link k-1's tip), payload, gravity, total mass,
reach (sum of lengths) and nq (joint angles + modal coordinates). Every problem in the
file is reported as one line: FILE: KEY.PATH = VALUE: expected ...
"""

_BEAM_EPILOG = """\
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
  * static: the link held along the world x axis in the arm's gravity (or --gravity G,
    perpendicular to the link): tip deflection (along gravity), tip slope (counter-clockwise)
    and tip position by linear theory (eq. 1-4), Morris's correction with --sections N
    (eq. 5-8) and the exact elastica; horizontal_m is the exact tip's x coordinate.
"""


def build_parser() -> argparse.ArgumentParser:
    """The ``flexarm`` argument parser (check, beam, examples; simulate, modes, demo in cli_run)."""
    parser = _Parser(prog="flexarm", formatter_class=_FORMATTER,
                     description="Flexible-link planar robot arms: check arm files, analyse links, and more.",
                     epilog=_MAIN_EPILOG)
    parser.add_argument("--version", action="version", version=f"flexarm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands: list[str] = []

    def add(name: str, help_text: str, epilog: str, func: Callable) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text, epilog=epilog, formatter_class=_FORMATTER)
        p.set_defaults(func=func)
        commands.append(name)
        return p

    def arm_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("arm", nargs="?", metavar="ARM",
                       help="arm file (TOML) or a bundled arm's name, e.g. damaren1998")
        p.add_argument("--example", metavar="NAME", help="use the bundled arm NAME (see 'flexarm examples')")

    p = add("check", "validate an arm file and print a summary", _CHECK_EPILOG, _cmd_check)
    arm_args(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")

    p = add("beam", "analyse one link as a cantilever (frequencies, static deflection)", _BEAM_EPILOG, _cmd_beam)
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

    p = add("examples", "list the bundled arm files", "examples:\n  flexarm examples\n  flexarm examples --json\n",
            _cmd_examples)
    p.add_argument("--json", action="store_true", help="print the list as JSON")

    from .cli_run import register

    register(add, arm_args)
    __import__("flexarm.cli_codegen", fromlist=["register"]).register(add, arm_args)
    parser._flexarm_commands = commands  # type: ignore[attr-defined]
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``flexarm`` command; returns the exit status (0 ok, 2 user error)."""
    parser = build_parser()
    try:
        args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
        if getattr(args, "command", None) is None:
            raise UsageError("a command is required: " + ", ".join(parser._flexarm_commands)  # type: ignore[attr-defined]
                             + " (see 'flexarm --help')")
        return int(args.func(args) or 0)
    except FlexarmError as exc:
        sys.stderr.write(f"flexarm: {exc.one_line()}\n")
        return exc.exit_status
    except SystemExit as exc:   # --help and --version
        return exc.code if isinstance(exc.code, int) else 0
    except BrokenPipeError:     # e.g. flexarm check x | head -1
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except KeyboardInterrupt:
        sys.stderr.write("flexarm: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
