"""Workspace of a two-link flexible arm under gravity, Morris & Madani eq. 39-42 and Fig. 3.

Each link is held horizontal (gravity across it, the largest sag); its reach is the chord
``L_i = sqrt(L_i'^2 + u_ic(l)^2)`` from its root to its deflected tip (eq. 41) and the radius of
the circle of influence is ``R = L_1 + L_2`` (eq. 42). The tip comes from

* ``linear``: eq. 39-40 uncorrected, ``L_i' = l`` (the chord is then longer than the link);
* ``corrected``: Morris's correction with n sections (eq. 5-8) on the eq. 39-40 loads;
* ``elastica``: the exact inextensible elastica on the same loads (next link lumped at the tip);
* ``engine``: flexarm's static equilibrium of the whole arm (link 2 attached along link 1's tip
  tangent, its weight and moment on link 1), joint 2 set so that link 2's root frame is horizontal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from flexarm.errors import ModelError
from flexarm.engine.kinematics import end_effector, point_angle, tip_positions
from flexarm.linear import static_equilibrium
from flexarm.engine.model import build_model
from flexarm.arm.spec import ArmSpec
from flexarm.link.statics import corrected_deflection, elastica_deflection, linear_deflection

from flexarm.studies.morris import MorrisArm

__all__ = ["WorkspaceRadii", "workspace_radii", "ReachableSets", "reachable_sets", "plot_workspace"]

RADIUS_MODELS = ("rigid", "linear", "corrected", "elastica", "engine")


@dataclass(frozen=True)
class WorkspaceRadii:
    """Radius of the circle of influence R (m) per model (eq. 42) and each link's reach L_i
    (eq. 41); ``tips[model]`` (2, 2) each link's tip in its own horizontal frame (m);
    ``engine_theta2`` the joint-2 angle that holds link 2's root frame horizontal (rad)."""

    radius: dict
    reach: dict
    tips: dict
    sections: int
    engine_theta2: float

    def as_dict(self) -> dict:
        """JSON-ready summary (SI units)."""
        return {"sections": self.sections,
                "radius_m": dict(self.radius),
                "link_reach_m": {k: list(v) for k, v in self.reach.items()},
                "link_tips_m": {k: np.asarray(v).tolist() for k, v in self.tips.items()},
                "engine_theta2_rad": self.engine_theta2}


def _link_loads(arm: MorrisArm):
    """(length, EI, q, P) of link 1 (eq. 40: everything outboard lumped) and link 2 (eq. 39)."""
    g = arm.g
    return ((arm.l1, arm.EI1, arm.m1 * g / arm.l1, (arm.mm + arm.m2 + arm.mt) * g),
            (arm.l2, arm.EI2, arm.m2 * g / arm.l2, arm.mt * g))


def _engine_tips(spec: ArmSpec) -> tuple[np.ndarray, float]:
    """Link tips (2, 2) in their own root frames at the whole-arm equilibrium, link 1 horizontal
    and link 2's root frame horizontal (fixed point on theta2 = -(link 1's tip slope))."""
    model = build_model(spec)
    theta2 = 0.0
    for _ in range(60):
        q = static_equilibrium(model, [0.0, theta2])
        new = -point_angle(model, q, 0, spec.links[0].length)
        if abs(new - theta2) < 1e-13:
            break
        theta2 = new
    else:  # pragma: no cover - a contraction for any arm that does not buckle
        raise ModelError("workspace: link 2's horizontal pose did not converge")
    tips = tip_positions(model, q)
    return np.array([tips[0], tips[1] - tips[0]]), float(theta2)


def workspace_radii(spec: ArmSpec, sections: int = 6) -> WorkspaceRadii:
    """Rigid, linear, corrected, elastica and engine radii of the workspace (eq. 39-42)."""
    arm = MorrisArm.from_spec(spec)
    if arm.g == 0.0:
        raise ModelError("workspace under gravity: the arm has no gravity (set gravity in the arm file)")
    tips = {"rigid": np.array([[arm.l1, 0.0], [arm.l2, 0.0]])}
    per_link = {"linear": [], "corrected": [], "elastica": []}
    for l, EI, q, P in _link_loads(arm):
        per_link["linear"].append(linear_deflection(l, EI, q=q, P=P).tip)            # eq. 39, 40
        per_link["corrected"].append(corrected_deflection(l, EI, q=q, P=P, sections=sections).tip)
        per_link["elastica"].append(elastica_deflection(l, EI, q=q, P=P).tip)
    tips.update({k: np.array(v) for k, v in per_link.items()})
    tips["engine"], theta2 = _engine_tips(spec)
    reach = {k: [float(np.hypot(*tip)) for tip in v] for k, v in tips.items()}      # eq. 41
    radius = {k: float(sum(v)) for k, v in reach.items()}                          # eq. 42
    return WorkspaceRadii(radius=radius, reach=reach, tips=tips, sections=sections,
                          engine_theta2=theta2)


@dataclass(frozen=True)
class ReachableSets:
    """Boundaries of the reachable sets for Fig. 3: ``rigid`` (m, 2) circle of radius l1 + l2;
    ``flexible`` (m, 2) the engine's end effector at static equilibrium with the arm stretched
    (theta2 = 0) for theta1 around the circle; ``radii`` the WorkspaceRadii."""

    theta1: np.ndarray
    rigid: np.ndarray
    flexible: np.ndarray
    radii: WorkspaceRadii


def reachable_sets(spec: ArmSpec, sections: int = 6, points: int = 73) -> ReachableSets:
    """The rigid and flexible reachable sets (outer boundaries, stretched arm) of Fig. 3."""
    radii = workspace_radii(spec, sections)
    # half-step offset: no exactly vertical pose, where static_equilibrium's residual scale (the
    # transverse gravity force) vanishes and it reports no convergence; the curve is then closed
    theta1 = -math.pi + 2 * math.pi * (np.arange(points + 1) % points + 0.5) / points
    model = build_model(spec)
    flexible = np.array([end_effector(model, static_equilibrium(model, [a, 0.0])) for a in theta1])
    r = radii.radius["rigid"]
    rigid = r * np.column_stack([np.cos(theta1), np.sin(theta1)])
    return ReachableSets(theta1=theta1, rigid=rigid, flexible=flexible, radii=radii)


def plot_workspace(sets: ReachableSets) -> Figure:
    """Fig. 3: rigid circle, the flexible arm's reach (engine) and the circles of eq. 42."""
    fig = Figure(figsize=(6.5, 6))
    ax = fig.add_subplot()
    ax.plot(*sets.rigid.T, "k-", lw=1.2, label=f"rigid, R = {sets.radii.radius['rigid']:.3f} m")
    ax.plot(*sets.flexible.T, "C3-", lw=1.2, label="flexible, engine equilibrium (theta2 = 0)")
    unit = np.column_stack([np.cos(sets.theta1), np.sin(sets.theta1)])
    for key, style in (("corrected", "C0--"), ("engine", "C2:")):
        R = sets.radii.radius[key]
        ax.plot(*(R * unit).T, style, lw=1, label=f"eq. 42, {key}: R = {R:.3f} m")
    ax.plot([0], [0], "ko", ms=4)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Workspace under gravity (Morris & Madani Fig. 3)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    return fig
