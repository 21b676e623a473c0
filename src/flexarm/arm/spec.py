"""ArmSpec: the validated, immutable description of a planar flexible arm, in SI units.

The data classes live at the top of this module; loading (load_arm, loads_arm), validation
and saving (dump_arm, save_arm) follow below. The keys are documented in docs/arm-file.md.
Coordinates everywhere: q = (theta_1..theta_n, q_e of link 1, ..., q_e of link n); see
docs/conventions.md.
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field, replace
from typing import Any, NoReturn

from flexarm.choices import JOINT_KINDS, MODE_KINDS, SPACES
from flexarm.errors import ArmFileError, OptionError

__all__ = [
    "MODE_KINDS", "DEFAULT_MODE_KIND", "SECTION_SHAPES", "MAX_MODES", "MAX_LINKS", "MAX_SEGMENTS",
    "CONSISTENCY_RTOL", "Section", "TipBody", "Motor", "Link", "Payload", "MotionChannel", "BaseMotion",
    "ArmSpec", "load_arm", "loads_arm", "arm_from_document", "dump_arm", "save_arm", "validate_arm",
    "default_shear_factor",
]

SECTION_SHAPES = ("rectangle", "circle", "tube")
DEFAULT_MODE_KIND = "clamped-tip"
"""The basis of a link whose mode_kind is not given: the cantilever modes with the link's tip body
(they converge far faster than clamped-free ones when the tip carries a body; docs/arm-file.md)."""


@dataclass(frozen=True)
class Section:
    """Cross-section of a uniform link (all in m). rectangle: width x height (height in the bending
    direction, i.e. in the arm's plane); circle: diameter; tube: diameter and inner_diameter."""

    shape: str
    width: float = 0.0
    height: float = 0.0
    diameter: float = 0.0
    inner_diameter: float = 0.0

    @property
    def area(self) -> float:
        """Cross-sectional area A (m^2)."""
        if self.shape == "rectangle":
            return self.width * self.height
        if self.shape == "circle":
            return math.pi * self.diameter**2 / 4.0
        return math.pi * (self.diameter**2 - self.inner_diameter**2) / 4.0

    @property
    def area_moment(self) -> float:
        """Second moment of area I (m^4) about the neutral axis normal to the arm's plane
        (rectangle: width height^3 / 12; circle: pi d^4 / 64; tube: pi (d^4 - d_i^4) / 64)."""
        if self.shape == "rectangle":
            return self.width * self.height**3 / 12.0
        if self.shape == "circle":
            return math.pi * self.diameter**4 / 64.0
        return math.pi * (self.diameter**4 - self.inner_diameter**4) / 64.0

    @property
    def out_of_plane_moment(self) -> float:
        """Second moment of area (m^4) about the in-plane axis, for bending out of the arm's plane
        (rectangle: height width^3 / 12; circle and tube: as in the plane)."""
        if self.shape == "rectangle":
            return self.height * self.width**3 / 12.0
        return self.area_moment

    @property
    def polar_moment(self) -> float:
        """Polar second moment of area I_p = I + I_out (m^4), the section's rotary inertia per
        density and length in torsion."""
        return self.area_moment + self.out_of_plane_moment

    @property
    def torsion_constant(self) -> float:
        """Saint-Venant torsion constant J (m^4): exact ``I_p`` for circles and tubes; for a
        rectangle of sides a >= b, ``a b^3 / 3 [1 - 192 b / (pi^5 a) sum_{n odd} tanh(n pi a /
        (2 b)) / n^5]`` (the series summed until its terms are below 1e-16 of the sum)."""
        if self.shape != "rectangle":
            return self.polar_moment
        a, b = max(self.width, self.height), min(self.width, self.height)
        total, n = 0.0, 1
        while True:
            term = math.tanh(n * math.pi * a / (2.0 * b)) / n**5
            total += term
            if term < 1e-16 * total:
                break
            n += 2
        return a * b**3 / 3.0 * (1.0 - 192.0 * b / (math.pi**5 * a) * total)


@dataclass(frozen=True)
class TipBody:
    """A rigid body at a link's outboard end: mass (kg), rotary inertia about its centre (kg m^2),
    and a radius (m) for Morris & Madani's spherical loads (0 = point body)."""

    mass: float = 0.0
    inertia: float = 0.0
    radius: float = 0.0
    inertia_matrix: tuple[float, ...] | None = None
    """Spatial arms: the full 3x3 inertia about the centre (row-major, 9 numbers, in the frame of
    the link tip it rides on); None: ``inertia`` about every axis."""


@dataclass(frozen=True)
class Motor:
    """Actuator at a link's joint (its inboard end). The stator (mass, inertia) rides on the previous
    link's tip (on the base for joint 1); the rotor turns at gear_ratio x the joint rate relative to
    the stator. The joint torque tau is the gear-side torque: tau = gear_ratio x motor torque.
    On a prismatic joint (lead screw, belt) gear_ratio is in rad/m and tau is the joint force (N)."""

    rotor_inertia: float = 0.0
    gear_ratio: float = 1.0
    stator_mass: float = 0.0
    stator_inertia: float = 0.0


@dataclass(frozen=True)
class SpatialLink:
    """What a link of a spatial arm adds (docs/spatial.md): the joint ``axis`` in the mounting
    frame, the mounting rotation ``mount_rpy`` (roll, pitch, yaw in rad: ``Rz(yaw) Ry(pitch)
    Rx(roll)`` after ``Rz(joint_angle)``), the out-of-plane bending stiffness ``EI_y`` (N m^2; ``EI``
    is the in-plane one, about z), the torsional stiffness ``GJ`` (N m^2) and the section's polar
    mass moment per length ``polar_mass`` (rho I_p, kg m), and the numbers of out-of-plane
    bending and torsion modes."""

    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    mount_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    EI_y: float = 0.0
    GJ: float = 0.0
    polar_mass: float = 0.0
    modes_out_of_plane: int = 0
    torsion_modes: int = 0


@dataclass(frozen=True)
class Link:
    """One uniform link. EI in N m^2, mass in kg (whole link), length in m.

    modes: number of assumed modes (0 = rigid); mode_kind: one of MODE_KINDS.
    damping_ratio: modal damping ratio applied to each of this link's modes.
    shear_modulus, shear_factor (Timoshenko kappa), area, area_moment and E are optional
    (None when not given or not derivable from a section).
    joint: one of JOINT_KINDS (a prismatic joint slides along the x axis of the frame it is
    mounted on); joint_angle: the fixed angle (rad) of the link's axis from that frame's x axis;
    root: a rigid body fixed at the link's root (hub, carriage, clamp), moving with the joint.
    segments: the link is cut into this many equal welded pieces, each with ``modes`` assumed
    modes of its own (large deflections, docs/large-deflection.md); 1 = one floating frame.
    For the base of an ArmSpec, joint, root and segments are unused and joint_angle is its
    mounting angle.
    """

    length: float
    EI: float
    mass: float
    modes: int = 2
    mode_kind: str = DEFAULT_MODE_KIND
    damping_ratio: float = 0.0
    E: float | None = None
    density: float | None = None
    section: Section | None = None
    shear_modulus: float | None = None
    shear_factor: float | None = None
    tip: TipBody | None = None
    motor: Motor | None = None
    joint: str = "revolute"
    joint_angle: float = 0.0
    root: TipBody | None = None
    segments: int = 1
    spatial: SpatialLink | None = None

    @property
    def mass_per_length(self) -> float:
        """rho A in kg/m."""
        return self.mass / self.length

    @property
    def area(self) -> float | None:
        """Cross-sectional area (m^2) from the section, None without one."""
        return None if self.section is None else self.section.area

    @property
    def area_moment(self) -> float | None:
        """Second moment of area (m^4) from the section, None without one."""
        return None if self.section is None else self.section.area_moment


@dataclass(frozen=True)
class Payload:
    """A rigid body carried at the end effector (outboard end of the last link)."""

    mass: float = 0.0
    inertia: float = 0.0
    radius: float = 0.0
    inertia_matrix: tuple[float, ...] | None = None
    """Spatial arms: as :attr:`TipBody.inertia_matrix`."""


@dataclass(frozen=True)
class MotionChannel:
    """One coordinate of the prescribed base motion (m for x and y, rad for the angle).

    ``c(t) = start + velocity t + acceleration t^2 / 2 + amplitude sin(2 pi frequency t + phase)``;
    or, with ``times`` and ``values``, the cubic spline through those points with zero rate at
    both ends, held at the end values outside them (docs/arm-file.md, "Base motion").
    """

    start: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0
    amplitude: float = 0.0
    frequency: float = 0.0
    phase: float = 0.0
    times: tuple[float, ...] | None = None
    values: tuple[float, ...] | None = None


@dataclass(frozen=True)
class BaseMotion:
    """The prescribed planar motion of the base frame in the world: its origin (x, y) and its
    angle, each a MotionChannel of time. Gravity stays in the world frame."""

    x: MotionChannel = field(default_factory=MotionChannel)
    y: MotionChannel = field(default_factory=MotionChannel)
    angle: MotionChannel = field(default_factory=MotionChannel)


@dataclass(frozen=True)
class ArmSpec:
    """A planar serial chain of flexible links with revolute or prismatic joints.

    gravity: (gx, gy) in m/s^2 in the arm's plane; initial_theta: joint coordinates (rad, or m
    for a prismatic joint) the simulations start from; base: an optional flexible base (a Link
    embedded at the ground at its joint_angle, carrying joint 1 at its tip; no joint of its own);
    base_motion: an optional prescribed motion of the base frame (a vehicle; None: fixed base);
    source: the file it was read from (None if built in code; not compared by ``==``, so a spec
    equals its own dump_arm/loads_arm round trip).
    """

    links: tuple[Link, ...]
    gravity: tuple[float, float] = (0.0, 0.0)
    payload: Payload = field(default_factory=Payload)
    initial_theta: tuple[float, ...] | None = None
    name: str = ""
    source: str | None = field(default=None, compare=False)
    base: Link | None = None
    base_motion: BaseMotion | None = None
    space: str = "planar"

    @property
    def n_links(self) -> int:
        return len(self.links)

    @property
    def n_modes(self) -> tuple[int, ...]:
        """Elastic coordinates per link: its modes times its segments."""
        return tuple(link.modes * link.segments for link in self.links)

    @property
    def base_modes(self) -> int:
        """Assumed modes of the flexible base (0 without one)."""
        return 0 if self.base is None else self.base.modes

    @property
    def nq(self) -> int:
        """Coordinates: joints, modes (a spatial link's out-of-plane and torsion modes too)."""
        bodies = self.links + ((self.base,) if self.base is not None else ())
        spatial = sum(l.spatial.modes_out_of_plane + l.spatial.torsion_modes for l in bodies if l.spatial)
        return self.n_links + sum(self.n_modes) + self.base_modes + spatial


# ============================================================================================
# Loading, validation and saving (the only place an arm file is checked)
# ============================================================================================
#
# Every problem raises ArmFileError whose text is ONE line:
#     FILE: KEY.PATH = VALUE: expected ...
# e.g. ``arm.toml: link[2].tip.mass = -1.0: expected a finite number >= 0 (kg)``. Links are
# numbered from 1. The error also carries ``.key`` (the bare key path), ``.value`` and
# ``.expected``. The reference for every key is docs/arm-file.md.

MAX_MODES = 30
"""Most assumed modes per link (the beam roots and modal integrals are verified up to here)."""
MAX_LINKS = 100
MAX_SEGMENTS = 64
"""Most welded segments per link (docs/large-deflection.md: 8 already meet the elastica to 1e-4)."""
WELDABLE_MODE_KINDS = ("clamped-tip", "clamped-free")
"""Mode kinds a link cut into segments may have (each segment is clamped at its root)."""
CONSISTENCY_RTOL = 1e-9
"""Relative tolerance when both EI and E + section (or mass and density + section) are given."""
MAX_FILE_BYTES = 1_000_000
DEFAULT_POISSON = 0.3

_MISSING = object()

TOP_KEYS = ("name", "space", "gravity", "initial_theta", "base", "link", "payload")
LINK_KEYS = ("length", "EI", "E", "mass", "density", "modes", "mode_kind", "damping_ratio",
             "shear_modulus", "shear_factor", "section", "tip", "motor", "joint", "joint_angle", "root",
             "segments")
SPATIAL_LINK_KEYS = ("axis", "mount_rpy", "EI_y", "GJ", "polar_mass", "modes_out_of_plane", "torsion_modes")
"""The keys a link of a ``space = "spatial"`` arm adds (docs/spatial.md)."""
LINK_KEYS += SPATIAL_LINK_KEYS
BASE_KEYS = tuple(k for k in LINK_KEYS if k not in ("motor", "joint", "root", "segments") + SPATIAL_LINK_KEYS)
SPATIAL_BASE_KEYS = BASE_KEYS + tuple(k for k in SPATIAL_LINK_KEYS if k != "axis")
"""The keys of the flexible [base] of a spatial arm (a clamped link: no joint axis)."""
SECTION_KEYS = {"rectangle": ("width", "height"), "circle": ("diameter",),
                "tube": ("diameter", "inner_diameter")}
BODY_KEYS = ("mass", "inertia", "radius")
SPATIAL_BODY_KEYS = ("inertia_matrix",)
MOTION_CHANNELS = {"x": ("m", "m/s", "m/s^2"), "y": ("m", "m/s", "m/s^2"),
                   "angle": ("rad", "rad/s", "rad/s^2")}
"""The coordinates of [base.motion] and the units of a value, a rate and an acceleration."""
MOTION_SHAPE_KEYS = ("start", "velocity", "acceleration", "amplitude", "frequency", "phase")
MOTION_TABLE_KEYS = ("times", "values")
MOTION_MAX = 1e4           # per coefficient of a base motion (m, m/s, m/s^2, rad, ...)
MOTION_FREQUENCY_MAX = 1e3  # Hz
MOTION_TABLE_MAX = 10_000   # points of a [base.motion] table
MOTOR_KEYS = ("rotor_inertia", "gear_ratio", "stator_mass", "stator_inertia")

# (lower, upper, unit) of every number; a lower bound of 0 is exclusive for the strictly positive
# quantities listed in _POSITIVE. The upper bounds only catch unit slips (mm for m, g for kg).
_RANGES: dict[str, tuple[float, float, str]] = {
    "length": (1e-6, 1e4, "m"),   # from 1 um: l^2, l^3 stay far from underflow
    "EI": (0.0, 1e15, "N m^2"),
    "EI_y": (0.0, 1e15, "N m^2"),
    "GJ": (0.0, 1e15, "N m^2"),
    "polar_mass": (0.0, 1e9, "kg m"),
    "E": (0.0, 1e13, "Pa"),
    "mass": (0.0, 1e9, "kg"),
    "density": (0.0, 1e6, "kg/m^3"),
    "shear_modulus": (0.0, 1e13, "Pa"),
    "width": (0.0, 1e3, "m"),
    "height": (0.0, 1e3, "m"),
    "diameter": (0.0, 1e3, "m"),
    "inner_diameter": (0.0, 1e3, "m"),
    "body.mass": (0.0, 1e9, "kg"),
    "body.inertia": (0.0, 1e9, "kg m^2"),
    "body.radius": (0.0, 1e3, "m"),
    "rotor_inertia": (0.0, 1e9, "kg m^2"),
    "gear_ratio": (0.0, 1e6, ""),
    "stator_mass": (0.0, 1e9, "kg"),
    "stator_inertia": (0.0, 1e9, "kg m^2"),
}
_POSITIVE = {"length", "EI", "EI_y", "GJ", "polar_mass", "E", "mass", "density", "shear_modulus", "width", "height",
             "diameter", "gear_ratio"}
GRAVITY_MAX = 1e3   # m/s^2 per component
THETA_MAX = 1e3     # rad (or m for a prismatic joint)
JOINT_ANGLE_MAX = 100.0  # rad


# --------------------------------------------------------------------------------------------
# Small helpers: showing values, naming types, key paths
# --------------------------------------------------------------------------------------------
_BARE_KEY_CHARS = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-"


def _key(key: str) -> str:
    """A key as it would be written in TOML (quoted when it is not a bare key)."""
    return key if key and not key.strip(_BARE_KEY_CHARS) else _quote(key)


def _join(where: str, key: str) -> str:
    return f"{where}.{_key(key)}" if where else _key(key)


def _quote(text: str) -> str:
    """A TOML basic string (JSON escapes are valid TOML escapes; DEL is escaped too)."""
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _fmt_float(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(float(x))


def _show(value: Any, budget: int = 60) -> str:
    """A short one-line TOML-like rendering of a value for an error message."""
    text = _render(value, depth=0)
    return text if len(text) <= budget else text[: budget - 3] + "..."


def _render(value: Any, depth: int) -> str:
    if depth > 4:
        return "..."
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):   # (str() of a huge int can fail: show its size instead)
        return str(value) if value.bit_length() <= 128 else f"(an integer of {value.bit_length()} bits)"
    if isinstance(value, float):
        return _fmt_float(value)
    if isinstance(value, str):
        return _quote(value[:80])
    if isinstance(value, list):
        return "[" + ", ".join(_render(v, depth + 1) for v in value[:8]) + (", ...]" if len(value) > 8 else "]")
    if isinstance(value, dict):
        items = list(value.items())[:6]
        inner = ", ".join(f"{_key(k)} = {_render(v, depth + 1)}" for k, v in items)
        return "{" + inner + (", ...}" if len(value) > 6 else "}")
    if hasattr(value, "isoformat"):
        return value.isoformat()
    return _quote(str(value)[:80])


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return "a date/time"


def _g(x: float) -> str:
    """Compact number for messages: 1e+09 -> 1e9."""
    text = f"{x:g}"
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m.group(1) == "-" else "") + m.group(2), text)


def _did_you_mean(word: str, choices) -> str:
    lowered = {c.lower(): c for c in choices}
    import difflib   # deferred: only an unknown key needs it

    match = difflib.get_close_matches(word.lower(), list(lowered), n=1, cutoff=0.6)
    return f" (did you mean {lowered[match[0]]!r}?)" if match else ""


def _misplaced(key: str, where: str, allowed) -> str:
    """A hint for an unknown key: a near miss, or a key of an outer table written below a header."""
    parts = where.split(".")
    if where and key in TOP_KEYS:
        header = re.sub(r"\[\d+\]", "", where)
        header = "[[link]]" if header == "link" else f"[{header}]"
        return (f" in {header}: a key written below a {header} header belongs to that table; "
                f"write {key} before the first [table] header")
    if len(parts) == 2 and parts[0].startswith("link[") and key in LINK_KEYS:
        return f" in [link.{parts[1]}]: {key} is a [[link]] key; move it above [link.{parts[1]}]"
    return _did_you_mean(key, allowed)


def _arm_error(path: str, key: str, value: Any, expected: str) -> ArmFileError:
    """``ArmFileError`` printing as ``path: key = value: expected``, with .key/.value/.expected set."""
    shown = "(missing)" if value is _MISSING else _show(value)
    err = ArmFileError(path, f"{key} = {shown}", " ".join(expected.split()))
    err.key, err.value, err.expected = key, (None if value is _MISSING else value), expected
    return err


# --------------------------------------------------------------------------------------------
# The reader: one instance per file, knows the file name for every message
# --------------------------------------------------------------------------------------------
class _Reader:
    def __init__(self, path: str):
        self.path = path
        self.spatial = False

    def fail(self, key: str, value: Any, expected: str) -> NoReturn:
        raise _arm_error(self.path, key, value, expected)

    def table(self, parent: dict, key: str, where: str, allowed, label: str) -> dict | None:
        """An optional sub-table, its keys checked against ``allowed``."""
        if key not in parent:
            return None
        value = parent[key]
        if not isinstance(value, dict):
            self.fail(_join(where, key), value, f"expected a table ({label}), not {_type_name(value)}")
        self.keys(value, allowed, _join(where, key))
        return value

    def keys(self, table: dict, allowed, where: str) -> None:
        for key, value in table.items():
            if key not in allowed:
                self.fail(_join(where, key), value, f"unknown key{_misplaced(key, where, allowed)}; "
                                                    f"expected one of: {', '.join(allowed)}")

    def number(self, table: dict, key: str, where: str, kind: str | None = None, default: Any = _MISSING,
               also: str = "") -> float:
        """A finite float within the range of ``kind`` (defaults to ``key``)."""
        lo, hi, unit = _RANGES[kind or key]
        positive = (kind or key) in _POSITIVE
        unit_text = f" ({unit})" if unit else ""
        expect = f"expected a finite number {'>' if positive else '>='} {_g(lo)}{unit_text}{also}"
        path = _join(where, key)
        if key not in table:
            if default is _MISSING:
                self.fail(path, _MISSING, expect)
            return default
        value = table[key]
        x = self._float(path, value, expect)
        if not math.isfinite(x) or x < lo or (positive and x <= lo):
            self.fail(path, value, expect)
        if x > hi:
            self.fail(path, value, f"expected a finite number <= {_g(hi)}{unit_text}; is it in SI units?")
        return x

    def _float(self, path: str, value: Any, expect: str) -> float:
        """A TOML number as a float (a huge integer becomes inf); anything else fails."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, value, f"{expect}, not {_type_name(value)}")
        try:
            return float(value)
        except OverflowError:
            return math.inf

    def ratio(self, table: dict, key: str, where: str, lo: float, hi: float, text: str, default: float) -> float:
        """A dimensionless number in [lo, hi) (damping) or (lo, hi] (shear factor), as ``text`` says."""
        path = _join(where, key)
        if key not in table:
            return default
        value = table[key]
        expect = f"expected a finite number {text}"
        x = self._float(path, value, expect)
        ok = math.isfinite(x) and (lo <= x < hi if key == "damping_ratio" else lo < x <= hi)
        if not ok:
            self.fail(path, value, expect)
        return x

    def integer(self, table: dict, key: str, where: str, lo: int, hi: int, meaning: str, default: int) -> int:
        path = _join(where, key)
        if key not in table:
            return default
        value = table[key]
        expect = f"expected an integer {lo}..{hi} ({meaning})"
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(path, value, f"{expect}, not {_type_name(value)}")
        if not lo <= value <= hi:
            self.fail(path, value, expect)
        return value

    def choice(self, table: dict, key: str, where: str, choices, default: Any = _MISSING) -> str:
        path = _join(where, key)
        expect = f"expected one of: {', '.join(_quote(c) for c in choices)}"
        if key not in table:
            if default is _MISSING:
                self.fail(path, _MISSING, expect)
            return default
        value = table[key]
        if not isinstance(value, str):
            self.fail(path, value, f"{expect}, not {_type_name(value)}")
        if value not in choices:
            self.fail(path, value, f"{expect}{_did_you_mean(value, choices)}")
        return value

    def vector(self, table: dict, key: str, length: int, lo: float, hi: float, what: str) -> tuple[float, ...]:
        value = table[key]
        expect = f"expected an array of {length} finite numbers within +-{_g(hi)} ({what})"
        if not isinstance(value, list):
            self.fail(key, value, f"{expect}, not {_type_name(value)}")
        if len(value) != length:
            self.fail(key, value, f"{expect}, got {len(value)}")
        out = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                self.fail(key, value, f"{expect}; {_show(item, 20)} is {_type_name(item)}")
            try:
                x = float(item)
            except OverflowError:
                x = math.inf
            if not (math.isfinite(x) and lo <= x <= hi):
                self.fail(key, value, expect)
            out.append(x)
        return tuple(out)

    # ---- the parts of an arm ---------------------------------------------------------------
    def section(self, link: dict, where: str) -> Section | None:
        sec = self.table(link, "section", where, ("shape", *sorted({k for v in SECTION_KEYS.values() for k in v})),
                         "[link.section]")
        if sec is None:
            return None
        w = _join(where, "section")
        shape = self.choice(sec, "shape", w, SECTION_SHAPES)
        used = SECTION_KEYS[shape]
        for key in sec:
            if key != "shape" and key not in used:
                self.fail(_join(w, key), sec[key], f"not used by shape {_quote(shape)}, which takes: {', '.join(used)}")
        dims = {k: self.number(sec, k, w) for k in used}
        if shape == "tube" and not dims["inner_diameter"] < dims["diameter"]:
            self.fail(_join(w, "inner_diameter"), sec["inner_diameter"],
                      f"expected a finite number >= 0 and < diameter = {_fmt_float(dims['diameter'])} (m)")
        section = Section(shape, **dims)
        if not (section.area > 0 and section.area_moment > 0 and math.isfinite(section.area_moment)):
            self.fail(w, sec, "expected dimensions giving a positive, finite area and second moment of area")
        return section

    def body(self, parent: dict, key: str, where: str, label: str) -> TipBody | None:
        t = self.table(parent, key, where, BODY_KEYS + (SPATIAL_BODY_KEYS if self.spatial else ()), label)
        if t is None:
            return None
        w = _join(where, key)
        return TipBody(**{k: self.number(t, k, w, kind=f"body.{k}", default=0.0) for k in BODY_KEYS},
                       inertia_matrix=self.inertia_matrix(t, w) if "inertia_matrix" in t else None)

    def inertia_matrix(self, table: dict, where: str) -> tuple[float, ...]:
        """A symmetric positive semi-definite 3x3 inertia (kg m^2), row-major."""
        path, value = _join(where, "inertia_matrix"), table["inertia_matrix"]
        expect = "expected a symmetric positive semi-definite 3x3 matrix [[..], [..], [..]] (kg m^2)"
        rows = value if isinstance(value, list) and len(value) == 3 else None
        if rows is None or not all(isinstance(r, list) and len(r) == 3 for r in rows):
            self.fail(path, value, expect)
        flat = [self._float(path, x, expect) for r in rows for x in r]
        if not all(math.isfinite(x) and abs(x) <= 1e9 for x in flat):
            self.fail(path, value, expect)
        a, b, c, d, e, f = flat[0], flat[4], flat[8], flat[1], flat[2], flat[5]
        symmetric = all(abs(flat[i] - flat[j]) <= 1e-12 * max(1.0, abs(flat[i])) for i, j in ((1, 3), (2, 6), (5, 7)))
        minors = (a, a * b - d * d, a * (b * c - f * f) - d * (d * c - f * e) + e * (d * f - b * e))
        scale = max(abs(x) for x in flat) or 1.0
        if not symmetric or min(a, b, c) < 0 or minors[1] < -1e-12 * scale**2 or minors[2] < -1e-12 * scale**3:
            self.fail(path, value, expect)
        return tuple(flat)

    def spatial_link(self, raw: dict, where: str, E: float | None, G: float | None, density: float | None,
                     section: Section | None, EI: float, joint: str) -> SpatialLink | None:
        """The spatial keys of a link (None in a planar arm, where they are refused). The axis
        defaults to the link frame's z axis for a revolute joint, its x axis for a prismatic one."""
        given = [k for k in SPATIAL_LINK_KEYS if k in raw]
        if not self.spatial:
            if given:
                self.fail(_join(where, given[0]), raw[given[0]], 'a key of spatial arms only; write space = "spatial" at the top')
            return None
        n_out = self.integer(raw, "modes_out_of_plane", where, 0, MAX_MODES, "out-of-plane bending modes", 0)
        n_tor = self.integer(raw, "torsion_modes", where, 0, MAX_MODES, "torsion modes", 0)

        def derived(key, value, what):
            if key in raw:
                return self.number(raw, key, where)
            if value is None:
                needed = n_out if key == "EI_y" else n_tor
                if needed:
                    self.fail(_join(where, key), _MISSING, f"expected a finite number > 0 ({what}), or a section with E, shear_modulus and density to derive it")
                return 0.0
            return value

        return SpatialLink(
            axis=self.vector(raw, "axis", 3, -1e3, 1e3, "the joint axis in the mounting frame") if "axis" in raw
            else ((1.0, 0.0, 0.0) if joint == "prismatic" else (0.0, 0.0, 1.0)),
            mount_rpy=self.vector(raw, "mount_rpy", 3, -JOINT_ANGLE_MAX, JOINT_ANGLE_MAX, "roll, pitch, yaw in rad")
            if "mount_rpy" in raw else (0.0, 0.0, 0.0),
            EI_y=derived("EI_y", EI if section is None else (E * section.out_of_plane_moment if E else None), "out-of-plane bending stiffness, N m^2"),
            GJ=derived("GJ", G * section.torsion_constant if G and section else None, "torsional stiffness, N m^2"),
            polar_mass=derived("polar_mass", density * section.polar_moment if density and section else None, "rho I_p, kg m"),
            modes_out_of_plane=n_out, torsion_modes=n_tor)

    def motor(self, link: dict, where: str) -> Motor | None:
        t = self.table(link, "motor", where, MOTOR_KEYS, "[link.motor]")
        if t is None:
            return None
        w = _join(where, "motor")
        return Motor(rotor_inertia=self.number(t, "rotor_inertia", w, default=0.0),
                     gear_ratio=self.number(t, "gear_ratio", w, default=1.0),
                     stator_mass=self.number(t, "stator_mass", w, default=0.0),
                     stator_inertia=self.number(t, "stator_inertia", w, default=0.0))

    def derived(self, link: dict, where: str, direct: str, material: str, section: Section | None,
                factor: float | None, what: str) -> tuple[float, float | None]:
        """``EI`` from ``E`` (factor = I) or ``mass`` from ``density`` (factor = A l).

        Returns (direct value, material value or None). Both given: they must agree to
        CONSISTENCY_RTOL. The material value alone needs a section.
        """
        has_direct, has_material = direct in link, material in link
        value = self.number(link, direct, where) if has_direct else None
        mat = self.number(link, material, where) if has_material else None
        if mat is not None and section is None:
            self.fail(_join(where, material), link[material],
                      f"expected a [link.section] to go with {material} (or give {direct} instead)")
        if value is None and mat is None:
            lo, hi, unit = _RANGES[direct]
            self.fail(_join(where, direct), _MISSING,
                      f"expected a finite number > 0 ({unit}), or {material} with a [link.section] ({what})")
        if mat is not None:
            from_material = mat * factor
            if not (math.isfinite(from_material) and from_material > 0):
                self.fail(_join(where, material), link[material], f"expected {material} x section to give a positive finite {direct}")
            if value is None:
                return from_material, mat
            if abs(value - from_material) > CONSISTENCY_RTOL * abs(value):
                self.fail(_join(where, direct), link[direct],
                          f"expected {_fmt_float(from_material)} = {material} x section "
                          f"(relative difference {abs(value - from_material) / value:.3g} > {_g(CONSISTENCY_RTOL)}); "
                          f"give {direct} or {material}, or make them agree")
        return value, mat

    def angle(self, table: dict, key: str, where: str) -> float:
        """A fixed angle in rad, within +-JOINT_ANGLE_MAX (default 0)."""
        if key not in table:
            return 0.0
        path = _join(where, key)
        expect = f"expected a finite number within +-{_g(JOINT_ANGLE_MAX)} (rad)"
        x = self._float(path, table[key], expect)
        if not (math.isfinite(x) and abs(x) <= JOINT_ANGLE_MAX):
            self.fail(path, table[key], expect)
        return x

    def link(self, raw: Any, where: str, allowed=LINK_KEYS, label: str = "a [[link]] section") -> Link:
        if not isinstance(raw, dict):
            self.fail(where, raw, f"expected a table ({label}), not {_type_name(raw)}")
        self.keys(raw, allowed, where)
        length = self.number(raw, "length", where)
        section = self.section(raw, where)
        EI, E = self.derived(raw, where, "EI", "E", section,
                             None if section is None else section.area_moment, "bending stiffness")
        mass, density = self.derived(raw, where, "mass", "density", section,
                                     None if section is None else section.area * length, "whole-link mass")
        if section is not None:   # derive the material numbers the user did not write
            E = EI / section.area_moment if E is None else E
            density = mass / (section.area * length) if density is None else density
        modes = self.integer(raw, "modes", where, 0, MAX_MODES, "number of assumed modes; 0 = rigid link", 2)
        kind = self.choice(raw, "mode_kind", where, MODE_KINDS, DEFAULT_MODE_KIND)
        if kind == "linear" and modes > 1:
            self.fail(_join(where, "modes"), raw.get("modes", modes),
                      'expected 0 or 1 with mode_kind = "linear" (one shape function phi = x)')
        damping = self.ratio(raw, "damping_ratio", where, 0.0, 1.0, ">= 0 and < 1 (modal damping ratio zeta)", 0.0)
        G = self.number(raw, "shear_modulus", where) if "shear_modulus" in raw else None
        kappa = (self.ratio(raw, "shear_factor", where, 0.0, 1.0,
                            "> 0 and <= 1 (shear coefficient kappa; 5/6 for a rectangle)", 0.0)
                 if "shear_factor" in raw else None)
        if kappa is None and G is not None and section is not None:
            kappa = default_shear_factor(section, _poisson(E, G))
        segments = self.integer(raw, "segments", where, 1, MAX_SEGMENTS,
                                "number of welded segments of the link; 1 = one floating frame", 1)
        if segments > 1 and kind not in WELDABLE_MODE_KINDS:
            self.fail(_join(where, "segments"), raw["segments"],
                      f'expected 1 with mode_kind = "{kind}" (welded segments are clamped at their '
                      f'roots: use mode_kind = "clamped-tip" or "clamped-free")')
        tip = self.body(raw, "tip", where, "[link.tip]")
        motor = self.motor(raw, where)
        joint = self.choice(raw, "joint", where, JOINT_KINDS, "revolute")
        spatial = self.spatial_link(raw, where, E, G, density, section, EI, joint)
        return Link(length=length, EI=EI, mass=mass, modes=modes, mode_kind=kind, damping_ratio=damping,
                    E=E, density=density, section=section, shear_modulus=G, shear_factor=kappa,
                    tip=tip, motor=motor, joint=joint,
                    joint_angle=self.angle(raw, "joint_angle", where),
                    root=self.body(raw, "root", where, "[link.root]"), segments=segments,
                    spatial=spatial)

    def motion_channel(self, raw: dict, key: str, where: str) -> MotionChannel:
        """One coordinate of [base.motion]: the shape keys, or a times/values table."""
        units = MOTION_CHANNELS[key]
        t = self.table(raw, key, where, MOTION_SHAPE_KEYS + MOTION_TABLE_KEYS,
                       f"[{where}.{key}]: {', '.join(MOTION_SHAPE_KEYS + MOTION_TABLE_KEYS)}")
        if t is None:
            return MotionChannel()
        w = _join(where, key)
        if any(k in t for k in MOTION_TABLE_KEYS):
            return self.motion_table(t, w, units[0])
        unit_of = dict(zip(MOTION_SHAPE_KEYS, (*units, units[0], "Hz", "rad")))
        values = {}
        for name in MOTION_SHAPE_KEYS:
            hi = MOTION_FREQUENCY_MAX if name == "frequency" else MOTION_MAX
            lo = 0.0 if name == "frequency" else -hi
            values[name] = self.bounded(t, name, w, lo, hi, unit_of[name])
        return MotionChannel(**values)

    def motion_table(self, t: dict, where: str, unit: str) -> MotionChannel:
        """A general profile: strictly increasing times (s) and as many values."""
        for name in MOTION_SHAPE_KEYS:
            if name in t:
                self.fail(_join(where, name), t[name], "expected either times and values (a "
                          "table) or the shape keys, not both")
        for name in MOTION_TABLE_KEYS:
            if name not in t:
                self.fail(_join(where, name), _MISSING, "expected times and values together")
        count = len(t["times"]) if isinstance(t["times"], list) else 0
        if not 2 <= count <= MOTION_TABLE_MAX:
            self.fail(_join(where, "times"), t["times"],
                      f"expected an array of 2..{MOTION_TABLE_MAX} times (s)")
        at = {_join(where, k): t[k] for k in MOTION_TABLE_KEYS}   # vector() names its key
        times = self.vector(at, _join(where, "times"), count, 0.0, MOTION_MAX, "s, from 0")
        values = self.vector(at, _join(where, "values"), count, -MOTION_MAX, MOTION_MAX, unit)
        if any(b <= a for a, b in zip(times, times[1:])):
            self.fail(_join(where, "times"), t["times"], "expected strictly increasing times (s)")
        return MotionChannel(times=times, values=values)

    def bounded(self, table: dict, key: str, where: str, lo: float, hi: float, unit: str) -> float:
        """An optional finite number in [lo, hi] (default 0)."""
        if key not in table:
            return 0.0
        path = _join(where, key)
        expect = f"expected a finite number in [{_g(lo)}, {_g(hi)}] ({unit})"
        x = self._float(path, table[key], expect)
        if not (math.isfinite(x) and lo <= x <= hi):
            self.fail(path, table[key], expect)
        return x

    def base_motion(self, raw: Any) -> BaseMotion:
        where = "base.motion"
        if not isinstance(raw, dict):
            self.fail(where, raw, f"expected a table ([base.motion]), not {_type_name(raw)}")
        self.keys(raw, tuple(MOTION_CHANNELS), where)
        return BaseMotion(**{key: self.motion_channel(raw, key, where) for key in MOTION_CHANNELS})

    def arm(self, doc: dict) -> ArmSpec:
        self.keys(doc, TOP_KEYS, "")
        space = self.choice(doc, "space", "", SPACES, "planar")
        self.spatial = space == "spatial"
        if "link" not in doc:
            self.fail("link", _MISSING, "expected at least one [[link]] table" + ("" if doc else " (the file is empty)"))
        links_raw = doc["link"]
        if isinstance(links_raw, dict):
            self.fail("link", links_raw, "expected an array of tables: write [[link]] with two brackets")
        if not isinstance(links_raw, list) or not links_raw:
            self.fail("link", links_raw, "expected at least one [[link]] table")
        if len(links_raw) > MAX_LINKS:
            self.fail("link", links_raw, f"expected at most {MAX_LINKS} [[link]] tables, got {len(links_raw)}")
        links = tuple(self.link(raw, f"link[{i}]") for i, raw in enumerate(links_raw, start=1))
        base_raw, motion = doc.get("base"), None
        if isinstance(base_raw, dict) and "motion" in base_raw:
            base_raw = {k: v for k, v in base_raw.items() if k != "motion"}
            motion = self.base_motion(doc["base"]["motion"])
        base = (self.link(base_raw, "base", SPATIAL_BASE_KEYS if self.spatial else BASE_KEYS,
                          "a [base] section: the flexible base")
                if "base" in doc and (base_raw or motion is None) else None)
        if self.spatial and motion is not None:
            self.fail("base.motion", doc["base"]["motion"], "a spatial arm has no base motion (not "
                      "supported yet)")
        if self.spatial and any(link.segments > 1 for link in links):
            self.fail("link.segments", next(link.segments for link in links if link.segments > 1),
                      "expected 1 in a spatial arm (cut links are planar only, not supported yet)")
        n_g = 3 if self.spatial else 2
        gravity = (self.vector(doc, "gravity", n_g, -GRAVITY_MAX, GRAVITY_MAX,
                               "[gx, gy, gz] in m/s^2" if self.spatial else "[gx, gy] in m/s^2")
                   if "gravity" in doc else (0.0,) * n_g)
        theta = (self.vector(doc, "initial_theta", len(links), -THETA_MAX, THETA_MAX,
                             "one joint angle per link, rad (a prismatic joint: its displacement, m)")
                 if "initial_theta" in doc else None)
        body = self.body(doc, "payload", "", "[payload]")
        payload = Payload() if body is None else Payload(body.mass, body.inertia, body.radius, body.inertia_matrix)
        name = ""
        if "name" in doc:
            name = doc["name"]
            if not isinstance(name, str) or len(name) > 200 or any(ord(c) < 32 or ord(c) == 127 for c in name):
                self.fail("name", name, "expected a one-line string of at most 200 characters"
                          + ("" if isinstance(name, str) else f", not {_type_name(name)}"))
        return ArmSpec(links=links, gravity=gravity, payload=payload, initial_theta=theta, name=name,
                       source=None, base=base, base_motion=motion, space=space)


def _poisson(E: float | None, G: float) -> float:
    """nu = E / (2 G) - 1 when that is a plausible Poisson ratio, else DEFAULT_POISSON."""
    if E is None:
        return DEFAULT_POISSON
    nu = E / (2.0 * G) - 1.0
    return nu if 0.0 <= nu <= 0.5 else DEFAULT_POISSON


def default_shear_factor(section: Section, poisson: float = DEFAULT_POISSON) -> float:
    """Timoshenko shear coefficient kappa of a section (Cowper 1966).

    rectangle ``10 (1 + nu) / (12 + 11 nu)``; solid circle ``6 (1 + nu) / (7 + 6 nu)``;
    tube with ``m = d_i / d``: ``6 (1 + nu) (1 + m^2)^2 / ((7 + 6 nu) (1 + m^2)^2 + (20 + 12 nu) m^2)``.
    ``nu`` is Poisson's ratio (``E / (2 G) - 1`` when E and G are known, else 0.3).
    """
    nu = poisson
    if section.shape == "rectangle":
        return 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)
    m2 = 0.0 if section.shape == "circle" else (section.inner_diameter / section.diameter) ** 2
    return 6.0 * (1.0 + nu) * (1.0 + m2) ** 2 / ((7.0 + 6.0 * nu) * (1.0 + m2) ** 2 + (20.0 + 12.0 * nu) * m2)


# --------------------------------------------------------------------------------------------
# Public entry points
# --------------------------------------------------------------------------------------------
_TOML_POSITION = r"\s*\(at line (\d+), column (\d+)\)\s*$"   # compiled when a file is invalid


def loads_arm(text: str, source: str = "<string>") -> ArmSpec:
    """Parse and validate an arm description given as TOML text.

    Parameters
    ----------
    text : str
        TOML text (see docs/arm-file.md for the keys).
    source : str
        The name used in error messages (and stored in ``ArmSpec.source`` unless it is the
        default ``'<string>'``).

    Returns
    -------
    ArmSpec

    Raises
    ------
    ArmFileError
        One line ``SOURCE: KEY.PATH = VALUE: expected ...``, or ``SOURCE: line N, column M:
        invalid TOML: ...`` for a syntax error.
    """
    if not isinstance(text, str):
        raise ArmFileError(source, None, f"expected TOML text (str), got {type(text).__name__}")
    if text.startswith("\ufeff"):
        text = text[1:]
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = " ".join(str(exc).split())
        pos = re.search(_TOML_POSITION, message)
        if pos:
            where = f"line {pos.group(1)}, column {pos.group(2)}"
            message = message[: pos.start()]
        else:
            where = "end of file" if "end of document" in message else None
            message = message.replace(" (at end of document)", "")
        raise ArmFileError(source, where, f"invalid TOML: {message}") from None
    except RecursionError:
        raise ArmFileError(source, None, "invalid TOML: arrays or inline tables nested too deeply") from None
    except ValueError as exc:   # tomllib lets int() errors through (e.g. an integer of > 4300 digits)
        raise ArmFileError(source, None, f"invalid TOML: {' '.join(str(exc).split(';')[0].split())}") from None
    try:
        spec = _Reader(source).arm(doc)
    except RecursionError:   # pathological nesting in an error message
        raise ArmFileError(source, None, "values nested too deeply for an arm file") from None
    if source != "<string>":
        spec = _replace_source(spec, source)
    return spec


def arm_from_document(doc: dict, source: str = "<document>") -> ArmSpec:
    """Validate an arm given as the parsed TOML document (nested dicts and lists, the keys of
    docs/arm-file.md): the same checks and one-line ArmFileError as :func:`loads_arm`."""
    if not isinstance(doc, dict):
        raise ArmFileError(source, None, f"expected a table of arm-file keys, got {_type_name(doc)}")
    return _replace_source(_Reader(source).arm(doc), source)


def _replace_source(spec: ArmSpec, source: str | None) -> ArmSpec:
    return replace(spec, source=source)


def load_arm(path: str | os.PathLike) -> ArmSpec:
    """Read, parse and validate an arm file (TOML, SI units).

    Parameters
    ----------
    path : str or path-like
        The file. Its name, as given, starts every error message.

    Returns
    -------
    ArmSpec
        With ``source`` set to ``str(path)``.

    Raises
    ------
    ArmFileError
        The file is missing, unreadable, a directory, not UTF-8, too large, not valid TOML, or
        describes an invalid arm (see docs/arm-file.md). Always one line.
    """
    if not isinstance(path, (str, bytes, os.PathLike)):
        raise OptionError("path", repr(path), "expected the path of an arm file (str or "
                          "os.PathLike); for a bundled arm: flexarm.arm.examples.load_example(name)")
    name = os.fspath(path)
    name = name.decode("utf-8", "replace") if isinstance(name, bytes) else name
    if os.path.exists(path) and not (os.path.isfile(path) or os.path.isdir(path)):
        raise ArmFileError(name, None, "expected a regular file (a FIFO or device never ends)")
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ArmFileError(name, None, "file not found") from None
    except IsADirectoryError:
        raise ArmFileError(name, None, "is a directory, expected an arm file (.toml)") from None
    except PermissionError:
        raise ArmFileError(name, None, "permission denied: cannot read the arm file") from None
    except OSError as exc:
        raise ArmFileError(name, None, f"cannot read the arm file: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ArmFileError(name, None, f"file larger than {MAX_FILE_BYTES} bytes; expected a small TOML arm file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ArmFileError(name, f"line {line}", f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                                                 f"{exc.start}); save the arm file as UTF-8") from None
    return loads_arm(text, source=name)


def validate_arm(spec: ArmSpec) -> ArmSpec:
    """Check an ArmSpec built in code with the same rules as a file (by dumping and reloading it).

    Returns the validated spec (derived E, density and shear factor filled in).
    """
    return _replace_source(loads_arm(dump_arm(spec), source="<ArmSpec>"), spec.source)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return _fmt_float(value)
    if isinstance(value, str):
        return _quote(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to an arm file")


def _lines(pairs) -> list[str]:
    return [f"{key} = {_toml_value(value)}" for key, value in pairs if value is not None]


def dump_arm(spec: ArmSpec) -> str:
    """TOML text of an ArmSpec; ``loads_arm(dump_arm(spec)) == spec`` for a validated spec.

    Floats are written with ``repr`` (shortest round-tripping form). Derived numbers (E,
    density, default shear factor) are written too; they agree with EI and mass exactly enough
    to pass the consistency check on reload.
    """
    out = ["# flexarm arm file (SI units); keys: run 'flexarm docs arm-file'"]
    out += _lines([("name", spec.name), ("space", spec.space if spec.space != "planar" else None),
                   ("gravity", [float(g) for g in spec.gravity]),
                   ("initial_theta", None if spec.initial_theta is None else [float(t) for t in spec.initial_theta])])
    if spec.base is not None:
        out += ["", "[base]"] + _link_lines(spec.base, "base")
    if spec.base_motion is not None:
        out += _motion_lines(spec.base_motion)
    for link in spec.links:
        out += ["", "[[link]]"] + _link_lines(link, "link")
    out += ["", "[payload]"] + _body_lines(spec.payload)
    return "\n".join(out) + "\n"


def _link_lines(link: Link, table: str) -> list[str]:
    """The keys of one [[link]] (or of the [base], table='base') and its sub-tables."""
    out = _lines([("length", float(link.length)), ("EI", float(link.EI)), ("mass", float(link.mass)),
                   ("modes", int(link.modes)), ("mode_kind", link.mode_kind),
                   ("damping_ratio", float(link.damping_ratio)),
                   ("E", None if link.E is None else float(link.E)),
                   ("density", None if link.density is None else float(link.density)),
                   ("shear_modulus", None if link.shear_modulus is None else float(link.shear_modulus)),
                   ("shear_factor", None if link.shear_factor is None else float(link.shear_factor)),
                   ("joint", link.joint if table == "link" and link.joint != "revolute" else None),
                   ("joint_angle", float(link.joint_angle) if link.joint_angle else None),
                   ("segments", int(link.segments) if link.segments != 1 else None)])
    if link.spatial is not None:
        sp = link.spatial
        out += _lines([("axis", [float(x) for x in sp.axis] if table == "link" else None), ("mount_rpy", [float(x) for x in sp.mount_rpy]),
                       ("EI_y", float(sp.EI_y) or None), ("GJ", float(sp.GJ) or None),
                       ("polar_mass", float(sp.polar_mass) or None),
                       ("modes_out_of_plane", int(sp.modes_out_of_plane)), ("torsion_modes", int(sp.torsion_modes))])
    if link.section is not None:
        s = link.section
        out += [f"[{table}.section]", f"shape = {_quote(s.shape)}"]
        out += _lines([(k, float(getattr(s, k))) for k in SECTION_KEYS.get(s.shape, ())])
    for key, body in (("tip", link.tip), ("root", link.root if table == "link" else None)):
        if body is not None:
            out += [f"[{table}.{key}]"] + _body_lines(body)
    if link.motor is not None and table == "link":
        out += ["[link.motor]"] + _lines([(k, float(getattr(link.motor, k))) for k in MOTOR_KEYS])
    return out


def _motion_lines(motion: BaseMotion) -> list[str]:
    """The [base.motion.x], [base.motion.y], [base.motion.angle] tables that are not at rest."""
    out = []
    for key in MOTION_CHANNELS:
        channel = getattr(motion, key)
        if channel.times is not None:
            pairs = [(k, [float(x) for x in getattr(channel, k)]) for k in MOTION_TABLE_KEYS]
        else:
            pairs = [(k, float(getattr(channel, k))) for k in MOTION_SHAPE_KEYS if getattr(channel, k)]
        out += ["", f"[base.motion.{key}]"] + _lines(pairs)
    return out


def _body_lines(body) -> list[str]:
    """The keys of a [link.tip], [link.root] or [payload] table (its 3x3 inertia when it has one)."""
    matrix = getattr(body, "inertia_matrix", None)
    rows = None if matrix is None else [[float(x) for x in matrix[3 * r:3 * r + 3]] for r in range(3)]
    return _lines([(k, float(getattr(body, k))) for k in BODY_KEYS] + [("inertia_matrix", rows)])


def save_arm(spec: ArmSpec, path: str | os.PathLike) -> None:
    """Write ``dump_arm(spec)`` to ``path`` atomically (temporary file in the same folder, then
    ``os.replace``). Raises ArmFileError when the folder does not exist or is not writable."""
    from flexarm.files import atomic_write   # deferred (tempfile): loading an arm never writes

    name = os.fspath(path)
    text = dump_arm(spec)

    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as handle:
            handle.write(text)

    try:
        atomic_write(name, write)
    except OptionError as error:
        raise ArmFileError(name, None, f"cannot write the arm file: {error.expected}") from None
