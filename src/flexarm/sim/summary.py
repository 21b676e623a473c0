"""The summary of a run: the figures ``flexarm simulate`` prints (as a table or JSON), each link's largest
deflection against its length, and the warnings past the small-deflection model's range."""

from __future__ import annotations

import numpy as np

from flexarm.choices import JOINT_EFFORT_UNITS, JOINT_UNITS
from flexarm.engine.kinematics import tip_deflections
from flexarm.engine.spatial_model import SpatialModel

__all__ = ["run_summary", "deflection_ratios", "link_deflection_ratios", "deflection_warnings", "SMALL_DEFLECTION_LIMIT"]


def run_summary(model, result, rest=None) -> dict:
    """The JSON summary of a run (what ``flexarm simulate`` prints); ``rest`` (n, 2): the link
    tips' deflections at rest at the final reference (``RunPlan.rest``; None: zero), from which
    the residual vibration is measured."""
    audit = result.audit()
    finite = np.all(np.isfinite(result.tip_xy))
    ratios = link_deflection_ratios(model, result) if finite else None
    return {
        "arm": model.spec.name,
        "status": result.status,
        "t_end": float(result.t[-1]),
        "steps": int(result.meta["steps"]),
        "wall_s": float(result.meta["wall_s"]),
        "jit_s": float(result.meta["jit_s"]),
        "method": result.meta.get("method"),
        "engine": result.meta.get("engine"),
        "realtime_factor": float(result.t[-1] / max(result.meta["wall_s"], 1e-12)),
        "energy_error_rms_percent": float(audit.rms_percent),
        "energy_error_max_percent": float(audit.max_percent),
        "joint_units": [JOINT_UNITS[kind] for kind in model.joint_kinds],
        "final_joint_coordinates": result.theta[-1].tolist(),
        "initial_tip_xy_m": result.end_effector_xy[0].tolist() if finite else None,
        "final_tip_xy_m": result.end_effector_xy[-1].tolist() if finite else None,
        "final_rigid_tip_xy_m": result.tip_rigid_xy[-1, -1].tolist() if finite else None,
        "max_tip_deflection_m": float(np.max(result.tip_deflection)) if finite else None,
        "residual_tip_deflection_m": residual_deflection(result) if finite else None,
        "residual_vibration_m": residual_deflection(result, rest) if finite else None,
        "joint_effort_units": [JOINT_EFFORT_UNITS[kind] for kind in model.joint_kinds],
        "peak_joint_effort": np.max(np.abs(result.tau), axis=0).tolist(),
        "work_J": float(result.work[-1]),
        "controller": result.meta["controller"],
        "feedback": result.meta.get("feedback"),
        "feedforward": result.meta.get("feedforward"),
        "gains": result.meta.get("gains"),
        "trajectory": result.meta["trajectory"],
        "max_link_deflection_ratio": ratios,
        "warnings": deflection_warnings(ratios or [], [link.segments for link in model.spec.links]),
    }


# beyond this tip deflection (a fraction of the link's length) the small-deflection model's
# error grows past a few percent: against the exact elastica its static sag is off by ~0.4 % at
# 4 % and ~10 % at 35 % (tests/test_equilibrium.py); Damaren's section 5 run reaches 15 %
SMALL_DEFLECTION_LIMIT = 0.2


def deflection_ratios(model, q) -> np.ndarray:
    """(nt, n) w_i(l_i) / l_i: each link's signed elastic tip deflection in its own frame as a
    fraction of its length (0 for a rigid link), at every row of ``q`` (nt, nq). On a spatial
    arm: the displacement across the link's axis, both bending planes, unsigned
    (:func:`flexarm.sim.spatial_simulate.spatial_deflection_ratios`)."""
    if isinstance(model, SpatialModel):
        from flexarm.sim.spatial_simulate import spatial_deflection_ratios
        return spatial_deflection_ratios(model, q)
    lengths = np.array([float(link.length) for link in model.spec.links])
    return tip_deflections(model, np.atleast_2d(q)) / lengths


def deflection_ratio_map(model, nx: int) -> np.ndarray | None:
    """(nx, n) R such that :func:`deflection_ratios` of a state row x (nx,), q its first nq
    entries, is x @ R, where that map is linear (planar links of one body each: w_i(l_i) =
    phi_i(l_i) . q_e,i); None where it is not (segmented links, spatial arms)."""
    if isinstance(model, SpatialModel) or any(len(group) > 1 for group in model.link_bodies):
        return None
    ratios = np.zeros((nx, model.n_links))
    ratios[: model.nq] = deflection_ratios(model, np.eye(model.nq))
    return ratios


def link_deflection_ratios(model, result) -> list:
    """max over the run of |w_i(l_i)| / l_i for each link (see :func:`deflection_ratios`)."""
    return np.max(np.abs(deflection_ratios(model, result.q)), axis=0).tolist()


def deflection_warnings(ratios, segments=None) -> list:
    """One line per link whose largest deflection ratio passes SMALL_DEFLECTION_LIMIT, naming the
    option that models it (``segments`` (n,): each link's segments, default 1: docs/large-deflection.md)."""
    segments = [1] * len(ratios) if segments is None else list(segments)
    return [f"link {i + 1}'s tip deflects up to {100 * r:.0f} % of its length, beyond the "
            f"small-deflection range of {_segment_words(n)} (against the exact elastica one "
            f"floating frame is off by ~0.4 % at 4 %, ~10 % at 35 %): set segments = "
            f"{max(8, 2 * n)} in the link's [[link]] table for a large-deflection model"
            for i, (r, n) in enumerate(zip(ratios, segments)) if r > SMALL_DEFLECTION_LIMIT * n]


def _segment_words(n: int) -> str:
    return "one floating frame" if n == 1 else f"{n} segments"


def residual_deflection(result, rest=None):
    """Largest distance (m) of a link tip from its rigid position after the reference has
    stopped, less ``rest`` (n, 2): the tips' deflections at rest there (the static sag under
    gravity). With ``rest`` that is the residual vibration; without, on an arm that sags (Morris's
    end effector hangs 0.85 m off its rigid position at (45, 45) deg), mostly the sag."""
    after = result.t > result.meta["move_end_s"]
    if not np.any(after):
        return None
    deflections = result.tip_xy[after] - result.tip_rigid_xy[after]
    if rest is not None:
        deflections = deflections - np.asarray(rest, float)
    return float(np.max(np.linalg.norm(deflections, axis=2)))
