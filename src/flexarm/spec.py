"""ArmSpec: the validated, immutable description of a planar flexible arm, in SI units.

Only the data classes live at the top of this module; loading and validation follow below.
Coordinates everywhere: q = (theta_1..theta_n, q_e of link 1, ..., q_e of link n); see
docs/conventions.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

MODE_KINDS = ("clamped-free", "clamped-tip", "pinned-free", "linear")
SECTION_SHAPES = ("rectangle", "circle", "tube")


@dataclass(frozen=True)
class Section:
    """Cross-section of a uniform link (all in m). rectangle: width x height (height in the bending
    direction, i.e. in the arm's plane); circle: diameter; tube: diameter and inner_diameter."""

    shape: str
    width: float = 0.0
    height: float = 0.0
    diameter: float = 0.0
    inner_diameter: float = 0.0


@dataclass(frozen=True)
class TipBody:
    """A rigid body at a link's outboard end: mass (kg), rotary inertia about its centre (kg m^2),
    and a radius (m) for Morris & Madani's spherical loads (0 = point body)."""

    mass: float = 0.0
    inertia: float = 0.0
    radius: float = 0.0


@dataclass(frozen=True)
class Motor:
    """Actuator at a link's joint (its inboard end). The stator (mass, inertia) rides on the previous
    link's tip (on the base for joint 1); the rotor turns at gear_ratio x the joint rate relative to
    the stator. The joint torque tau is the gear-side torque: tau = gear_ratio x motor torque."""

    rotor_inertia: float = 0.0
    gear_ratio: float = 1.0
    stator_mass: float = 0.0
    stator_inertia: float = 0.0


@dataclass(frozen=True)
class Link:
    """One uniform link. EI in N m^2, mass in kg (whole link), length in m.

    modes: number of assumed modes (0 = rigid); mode_kind: one of MODE_KINDS.
    damping_ratio: modal damping ratio applied to each of this link's modes.
    shear_modulus, shear_factor (Timoshenko kappa), area, area_moment and E are optional
    (None when not given or not derivable from a section).
    """

    length: float
    EI: float
    mass: float
    modes: int = 2
    mode_kind: str = "clamped-free"
    damping_ratio: float = 0.0
    E: float | None = None
    density: float | None = None
    section: Section | None = None
    shear_modulus: float | None = None
    shear_factor: float | None = None
    tip: TipBody | None = None
    motor: Motor | None = None

    @property
    def mass_per_length(self) -> float:
        """rho A in kg/m."""
        return self.mass / self.length


@dataclass(frozen=True)
class Payload:
    """A rigid body carried at the end effector (outboard end of the last link)."""

    mass: float = 0.0
    inertia: float = 0.0
    radius: float = 0.0


@dataclass(frozen=True)
class ArmSpec:
    """A planar serial chain of flexible links with revolute joints.

    gravity: (gx, gy) in m/s^2 in the arm's plane; initial_theta: joint angles (rad) the
    simulations start from; source: the file it was read from (None if built in code).
    """

    links: tuple[Link, ...]
    gravity: tuple[float, float] = (0.0, 0.0)
    payload: Payload = field(default_factory=Payload)
    initial_theta: tuple[float, ...] | None = None
    name: str = ""
    source: str | None = None

    @property
    def n_links(self) -> int:
        return len(self.links)

    @property
    def n_modes(self) -> tuple[int, ...]:
        return tuple(link.modes for link in self.links)

    @property
    def nq(self) -> int:
        return self.n_links + sum(self.n_modes)
