"""The superposition algorithm of Morris & Madani Fig. 8, its figures (9-16) and the comparison
with the full engine.

Algorithm (:func:`superpose`): desired joint angles (or a Cartesian target through the rigid
inverse kinematics) -> quintic joint motion -> rigid torques (the corrected eq. 33) -> each
link's flexible state space (eq. 52, 55) driven by the torque above its gravity holding part
(link 1 by tau_1, link 2 by tau_1 + tau_2, as the paper) -> Morris's correction of each link's
deflection curve with n sections -> link 2's root at link 1's corrected tip, turned by link 1's
tip slope -> the superposed motion.

:func:`compare_with_engine` drives flexarm's coupled model along the same joint motion
(``simulate(..., prescribed=[0, 1])``) from its static equilibrium and compares the tip
trajectories; :func:`speed_sweep` measures how the difference grows as the manoeuvre speeds up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from matplotlib.figure import Figure

from flexarm.errors import OptionError
from flexarm.engine.kinematics import tip_positions
from flexarm.linear import static_equilibrium
from flexarm.engine.model import build_model
from flexarm.sim.simulate import simulate
from flexarm.arm.spec import ArmSpec
from flexarm.sim.trajectory import JointTrajectory, planar_two_link_ik

from flexarm.studies.morris import MorrisArm, corrected_tip_history, link_state_space, rigid_terms

__all__ = ["STATIC_OFFSETS", "DRIVES", "SuperpositionResult", "superpose", "EngineComparison",
           "compare_with_engine", "speed_sweep", "plot_link_histories", "plot_tip_coordinates",
           "plot_side_view", "plot_time_view", "plot_comparison", "plot_speed_sweep"]

STATIC_OFFSETS = ("paper", "gravity")
DRIVES = ("torque", "acceleration")


@dataclass
class SuperpositionResult:
    """Time histories of the superposed motion (Figs. 10-16). Arrays are indexed by time first.

    t : (nt,) s; theta, rate, acceleration : (nt, 2) the desired joint motion (rad, rad/s,
    rad/s^2); tau : (nt, 2) rigid joint torques (eq. 33, N m); holding : (nt, 2) their gravity
    part c(theta); tip_deflection : (nt, 2) each link's corrected transverse tip deflection
    y_e in its own frame (m); tip_deflection_linear : (nt, 2) uncorrected u_j(l, t) (m);
    link_tips_local : (nt, 2, 2) corrected tips (x_e, y_e) in each link's frame; link1_slope :
    (nt,) link 1's corrected tip slope angle (rad, added to link 2's angle); link1_tip_xy,
    end_effector_xy : (nt, 2) world (m); link2_tip_own_xy : (nt, 2) link 2's tip in the frame
    at link 2's origin turned by theta1 + theta2 only (Fig. 14: without link 1's slope and
    motion); link2_tip_link1_xy : (nt, 2) link 2's tip from link 2's origin in link 1's world
    frame, slope included (Fig. 15); nodes_xy : (nt, 2, n+1, 2) world points of the sections
    of each link (side views); quasi_static_link1_tip_xy, quasi_static_end_effector_xy :
    (nt, 2) the same with the flexible states at zero (static offsets only); sections : n;
    meta : options.
    """

    t: np.ndarray
    theta: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray
    tau: np.ndarray
    holding: np.ndarray
    tip_deflection: np.ndarray
    tip_deflection_linear: np.ndarray
    link_tips_local: np.ndarray
    link1_slope: np.ndarray
    link1_tip_xy: np.ndarray
    end_effector_xy: np.ndarray
    link2_tip_own_xy: np.ndarray
    link2_tip_link1_xy: np.ndarray
    nodes_xy: np.ndarray
    quasi_static_link1_tip_xy: np.ndarray
    quasi_static_end_effector_xy: np.ndarray
    sections: int
    meta: dict = field(default_factory=dict)

    @property
    def link1_rotation(self) -> float:
        """Rotation of link 1's tip direction from t = 0 to the end (rad; the paper's 30.062 deg)."""
        start, end = self.link1_tip_xy[0], self.link1_tip_xy[-1]
        return float(math.atan2(end[1], end[0]) - math.atan2(start[1], start[0]))

    @property
    def max_tip_deflection(self) -> float:
        """Largest distance of a corrected link tip from its rigid position over the run (m)."""
        lengths = np.array([self.meta["lengths"]])
        rigid = np.stack([lengths[0], np.zeros(2)], axis=-1)
        return float(np.linalg.norm(self.link_tips_local - rigid[None], axis=2).max())

    def summary(self) -> dict:
        """JSON-ready summary (SI units, degrees where named)."""
        return {
            "t_end_s": float(self.t[-1]),
            "sections": self.sections,
            "theta_from_rad": self.theta[0].tolist(),
            "theta_to_rad": self.theta[-1].tolist(),
            "initial_tip_xy_m": self.end_effector_xy[0].tolist(),
            "final_tip_xy_m": self.end_effector_xy[-1].tolist(),
            "link1_tip_initial_xy_m": self.link1_tip_xy[0].tolist(),
            "link1_tip_xy_m": self.link1_tip_xy[-1].tolist(),
            "link1_rotation_deg": math.degrees(self.link1_rotation),
            "max_tip_deflection_m": self.max_tip_deflection,
            "tip_deflection_range_m": [[float(self.tip_deflection[:, j].min()),
                                        float(self.tip_deflection[:, j].max())] for j in range(2)],
            "holding_torque_initial_Nm": self.holding[0].tolist(),
            "max_abs_torque_Nm": np.abs(self.tau).max(axis=0).tolist(),
            **{k: v for k, v in self.meta.items() if k != "lengths"},
        }


def _rot(angle: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Rotate points xy (..., 2) by angle (broadcast over the leading axes)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)


def _superposed(arm: MorrisArm, systems, states, theta, sections: int, static_offset: str):
    """Corrected curves of both links and their world placement (Fig. 8's last blocks):
    (curve1, curve2, phi2, tip1 (nt, 2), nodes1, nodes2 (n+1, nt, 2))."""
    g_dir = np.asarray(arm.gravity) / arm.g

    def across(angle):  # gravity component across a link at this absolute angle (1 horizontal)
        return -(np.cos(angle) * g_dir[1] - np.sin(angle) * g_dir[0])

    gravity = static_offset == "gravity"
    curve1 = corrected_tip_history(systems[0], states[0], sections,
                                   across(theta[:, 0]) if gravity else 1.0)
    phi2 = theta[:, 0] + theta[:, 1] + curve1.tip_angle                       # link 1's slope added
    curve2 = corrected_tip_history(systems[1], states[1], sections, across(phi2) if gravity else 1.0)
    tip1 = _rot(theta[:, 0], curve1.tip)
    nodes1 = _rot(theta[:, 0][None, :], curve1.nodes)
    nodes2 = tip1[None] + _rot(phi2[None, :], curve2.nodes)
    return curve1, curve2, phi2, tip1, nodes1, nodes2


def _time_grid(duration: float, t_end: float, dt: float) -> np.ndarray:
    for name, value in (("duration", duration), ("t_end", t_end), ("dt", dt)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise OptionError(name, value, "expected a finite time > 0 s")
    if t_end / dt > 2e6:
        raise OptionError("dt", dt, f"expected at most 2e6 samples (t_end / dt = {t_end / dt:.3g})")
    return np.arange(0.0, t_end + 0.5 * dt, dt)


def target_angles(spec: ArmSpec, theta_from, theta_to=None, xy_to=None) -> np.ndarray:
    """The joint target: ``theta_to`` (2,) rad, or the rigid inverse kinematics of ``xy_to`` (m),
    elbow on the side of ``theta_from`` (Fig. 8's first block)."""
    if (theta_to is None) == (xy_to is None):
        raise OptionError("theta_to", theta_to, "expected either theta_to or xy_to")
    if theta_to is not None:
        target = np.asarray(theta_to, float).reshape(-1)
        if target.shape != (2,) or not np.all(np.isfinite(target)):
            raise OptionError("theta_to", theta_to, "expected two finite joint angles (rad)")
        return target
    x, y = np.asarray(xy_to, float).reshape(2)
    l1, l2 = spec.links[0].length, spec.links[1].length
    return np.array(planar_two_link_ik(x, y, l1, l2, elbow_up=theta_from[1] >= 0.0))


def superpose(spec: ArmSpec, theta_to=None, *, xy_to=None, theta_from=None, duration: float = 1.0,
              t_end: float = 5.0, sections: int = 6, dt: float = 1e-3, modes: int | None = None,
              damping_ratio: float | None = None, static_offset: str = "paper",
              drive: str = "torque") -> SuperpositionResult:
    """Morris & Madani's superposition model (Fig. 8) of a quintic joint move.

    Parameters
    ----------
    spec : a two-link arm
    theta_to : (2,) target joint angles (rad), or ``xy_to`` (2,) a Cartesian target (m)
    theta_from : (2,) start (default: the arm's initial_theta, else 0: Fig. 9, alpha = 0)
    duration, t_end, dt : manoeuvre time, run time and sample step (s)
    sections : n of the correction factor (paper: 6)
    modes, damping_ratio : per link state space (see :func:`~flexarm.studies.morris.link_state_space`)
    static_offset : 'paper' (u_0j fixed in the link frame, eq. 50) or 'gravity' (u_0j scaled by
        the gravity component across the link's rigid direction, cos of its absolute angle)
    drive : 'torque' (the paper: link 1 by tau_1 - c_1, link 2 by the sum of both, eq. 52, 55) or
        'acceleration' (each link by J_j times its rigid absolute angular acceleration, the input
        for which b_ij is exact: J_1 theta1'', J_2 (theta1'' + theta2''))

    Returns
    -------
    SuperpositionResult
    """
    if static_offset not in STATIC_OFFSETS:
        raise OptionError("static_offset", static_offset, f"expected one of {', '.join(STATIC_OFFSETS)}")
    if drive not in DRIVES:
        raise OptionError("drive", drive, f"expected one of {', '.join(DRIVES)}")
    arm = MorrisArm.from_spec(spec)
    start = np.asarray(spec.initial_theta if theta_from is None and spec.initial_theta else
                       (theta_from if theta_from is not None else (0.0, 0.0)), float).reshape(2)
    target = target_angles(spec, start, theta_to, xy_to)
    t = _time_grid(duration, t_end, dt)
    reference = JointTrajectory("quintic", start, target, float(duration))
    theta, rate, acc = (np.array(a) for a in zip(*(reference(tk) for tk in t)))
    terms = [rigid_terms(arm, theta[k], rate[k]) for k in range(t.size)]
    tau = np.array([term.torque(acc[k]) for k, term in enumerate(terms)])       # eq. 33
    holding = np.array([term.c for term in terms])
    dynamic = tau - holding                                                   # u_0 carries c
    systems = [link_state_space(spec, j, modes, damping_ratio) for j in (1, 2)]
    if drive == "torque":
        inputs = (dynamic[:, 0], dynamic[:, 0] + dynamic[:, 1])               # eq. 52, 55
    else:
        inputs = (systems[0].inertia * acc[:, 0], systems[1].inertia * (acc[:, 0] + acc[:, 1]))
    states = [s.forced_response(t, u) for s, u in zip(systems, inputs)]
    geometry = _superposed(arm, systems, states, theta, sections, static_offset)
    at_rest = _superposed(arm, systems, [np.zeros_like(x) for x in states], theta, sections,
                          static_offset)
    curve1, curve2, phi2, tip1, nodes1, nodes2 = geometry
    return SuperpositionResult(
        t=t, theta=theta, rate=rate, acceleration=acc, tau=tau, holding=holding,
        tip_deflection=np.column_stack([curve1.tip[:, 1], curve2.tip[:, 1]]),
        tip_deflection_linear=np.column_stack([s.tip_deflection(x) for s, x in zip(systems, states)]),
        link_tips_local=np.stack([curve1.tip, curve2.tip], axis=1),
        link1_slope=curve1.tip_angle, link1_tip_xy=tip1, end_effector_xy=nodes2[-1],
        link2_tip_own_xy=_rot(theta[:, 1], curve2.tip),
        link2_tip_link1_xy=_rot(phi2, curve2.tip),
        quasi_static_link1_tip_xy=at_rest[3], quasi_static_end_effector_xy=at_rest[5][-1],
        nodes_xy=np.stack([nodes1, nodes2], axis=0).transpose(2, 0, 1, 3),
        sections=sections,
        meta={"duration_s": float(duration), "profile": "quintic", "static_offset": static_offset,
              "drive": drive,
              "modes": [s.n_modes for s in systems],
              "frequencies_hz": [(s.omega / (2 * math.pi)).tolist() for s in systems],
              "damping_ratios": [s.damping_ratios.tolist() for s in systems],
              "lengths": [arm.l1, arm.l2]})


# ============================================================================================
# Against the full engine
# ============================================================================================
@dataclass
class EngineComparison:
    """Superposition and engine along the same joint motion.

    t : (nt,); superposition : SuperpositionResult; engine_link1_tip, engine_end_effector :
    (nt, 2) world (m); error_link1, error_end_effector : (nt,) distance between the two models'
    displacements from their own start, ``|(p_s(t) - p_s(0)) - (p_e(t) - p_e(0))|`` (m);
    start_offset : (2,) distance between their starting link-1 tip and end effector (m).
    """

    t: np.ndarray
    superposition: SuperpositionResult
    engine_link1_tip: np.ndarray
    engine_end_effector: np.ndarray
    error_link1: np.ndarray
    error_end_effector: np.ndarray
    dynamic_error_link1: np.ndarray
    dynamic_error_end_effector: np.ndarray
    start_offset: np.ndarray

    def summary(self) -> dict:
        ee = self.superposition.end_effector_xy
        meta = self.superposition.meta
        return {"duration_s": meta["duration_s"], "static_offset": meta["static_offset"],
                "drive": meta["drive"],
                "max_error_link1_m": float(self.error_link1.max()),
                "max_error_end_effector_m": float(self.error_end_effector.max()),
                "max_dynamic_error_link1_m": float(self.dynamic_error_link1.max()),
                "max_dynamic_error_end_effector_m": float(self.dynamic_error_end_effector.max()),
                "max_displacement_end_effector_m": float(np.linalg.norm(ee - ee[0], axis=1).max()),
                "start_offset_m": self.start_offset.tolist()}


def _displacement_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm((a - a[0]) - (b - b[0]), axis=1)


def _engine_static_path(model, theta: np.ndarray, points: int = 41) -> np.ndarray:
    """Link tips (nt, 2, 2) of the engine's static equilibrium along the straight joint path
    theta (nt, 2), interpolated from ``points`` equilibria (the path is a line in joint space)."""
    start, span = theta[0], theta[-1] - theta[0]
    k = int(np.argmax(np.abs(span)))
    if span[k] == 0.0:
        return np.repeat(tip_positions(model, static_equilibrium(model, start))[None], theta.shape[0], 0)
    fraction = (theta[:, k] - start[k]) / span[k]
    grid = np.linspace(fraction.min(), fraction.max(), points)
    tips = np.array([tip_positions(model, static_equilibrium(model, start + f * span)) for f in grid])
    return np.stack([[np.interp(fraction, grid, tips[:, i, j]) for j in range(2)]
                     for i in range(2)]).transpose(2, 0, 1)


def compare_with_engine(spec: ArmSpec, theta_to, *, duration: float = 1.0, t_end: float = 5.0,
                        sections: int = 6, dt: float = 1e-3, static_offset: str = "paper",
                        drive: str = "torque", damping_ratio: float | None = None,
                        rtol: float = 1e-8, atol: float = 1e-10) -> EngineComparison:
    """Superposition (:func:`superpose`) and flexarm's coupled model driven along the same quintic
    joint motion (``prescribed=[0, 1]``) from the engine's static equilibrium at the start."""
    sup = superpose(spec, theta_to, duration=duration, t_end=t_end, sections=sections, dt=dt,
                    static_offset=static_offset, drive=drive, damping_ratio=damping_ratio)
    model = build_model(spec)
    start, target = sup.theta[0], sup.theta[-1]
    q0 = static_equilibrium(model, start)
    reference = JointTrajectory("quintic", start, target, float(duration))
    run = simulate(model, reference, t_end=float(sup.t[-1]), dt_out=dt, q0=q0, prescribed=[0, 1],
                   rtol=rtol, atol=atol)
    if run.status != "ok":
        raise OptionError("duration", duration, f"expected a manoeuvre the engine can follow ({run.status})")
    n = min(run.t.size, sup.t.size)
    tip1, ee = run.tip_xy[:n, 0], run.tip_xy[:n, 1]
    static = _engine_static_path(model, sup.theta[:n])
    return EngineComparison(
        t=sup.t[:n], superposition=sup, engine_link1_tip=tip1, engine_end_effector=ee,
        error_link1=_displacement_error(sup.link1_tip_xy[:n], tip1),
        error_end_effector=_displacement_error(sup.end_effector_xy[:n], ee),
        dynamic_error_link1=np.linalg.norm((sup.link1_tip_xy[:n] - sup.quasi_static_link1_tip_xy[:n])
                                           - (tip1 - static[:, 0]), axis=1),
        dynamic_error_end_effector=np.linalg.norm(
            (sup.end_effector_xy[:n] - sup.quasi_static_end_effector_xy[:n]) - (ee - static[:, 1]), axis=1),
        start_offset=np.array([np.linalg.norm(sup.link1_tip_xy[0] - tip1[0]),
                               np.linalg.norm(sup.end_effector_xy[0] - ee[0])]))


def speed_sweep(spec: ArmSpec, theta_to, durations=(5.0, 2.0, 1.0, 0.5), settle: float = 1.0,
                **options) -> list[dict]:
    """The superposition error against the engine for each manoeuvre duration (run to
    ``duration + settle``): one :meth:`EngineComparison.summary` per duration."""
    return [compare_with_engine(spec, theta_to, duration=T, t_end=T + settle, **options).summary()
            for T in durations]


# ============================================================================================
# Figures (matplotlib.figure.Figure: no pyplot, the user's backend is left alone)
# ============================================================================================
def plot_link_histories(result: SuperpositionResult, link: int) -> Figure:
    """Figs. 10 (link 1) and 13 (link 2): (a) joint angle, (b) torque, (c) tip deflection."""
    j = link - 1
    fig = Figure(figsize=(7, 8))
    axes = fig.subplots(3, 1, sharex=True)
    axes[0].plot(result.t, np.degrees(result.theta[:, j]))
    axes[0].set_ylabel(f"theta{link} [deg]")
    axes[1].plot(result.t, result.tau[:, j], label="tau")
    axes[1].plot(result.t, result.holding[:, j], "--", label="gravity part c")
    axes[1].set_ylabel(f"tau{link} [N m]")
    axes[1].legend(fontsize=8)
    axes[2].plot(result.t, result.tip_deflection_linear[:, j], ":", label="uncorrected u(l, t)")
    axes[2].plot(result.t, result.tip_deflection[:, j], label=f"corrected, n = {result.sections}")
    axes[2].set_ylabel("tip deflection [m]")
    axes[2].set_xlabel("t [s]")
    axes[2].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"Link {link}: Morris & Madani Fig. {10 if link == 1 else 13}")
    fig.tight_layout()
    return fig


_COORDINATES = {
    "link1": ("link1_tip_xy", "link 1's tip, world (Fig. 11)"),
    "link2_own": ("link2_tip_own_xy", "link 2's tip, link 2's frame (Fig. 14)"),
    "link2_link1": ("link2_tip_link1_xy", "link 2's tip from its origin, link 1's frame (Fig. 15)"),
    "end_effector": ("end_effector_xy", "end effector, world"),
}


def plot_tip_coordinates(result: SuperpositionResult, which: str = "link1") -> Figure:
    """Figs. 11, 14, 15: horizontal and vertical tip coordinates against time."""
    if which not in _COORDINATES:
        raise OptionError("which", which, f"expected one of {', '.join(_COORDINATES)}")
    name, title = _COORDINATES[which]
    xy = getattr(result, name)
    fig = Figure(figsize=(7, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    for ax, k, label in zip(axes, (0, 1), ("x [m]", "y [m]")):
        ax.plot(result.t, xy[:, k])
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _snapshot_indices(result: SuperpositionResult, count: int) -> np.ndarray:
    end = result.meta["duration_s"] * 1.2
    return np.unique(np.searchsorted(result.t, np.linspace(0.0, min(end, result.t[-1]), count)))


def plot_side_view(result: SuperpositionResult, links=(1, 2), snapshots: int = 12) -> Figure:
    """Figs. 12(a) (links=(1,)) and 16(a): the deformed links at instants through the move."""
    fig = Figure(figsize=(7, 5.5))
    ax = fig.add_subplot()
    idx = _snapshot_indices(result, snapshots)
    colours = [(0.1 + 0.8 * k / max(1, idx.size - 1), 0.2, 0.9 - 0.8 * k / max(1, idx.size - 1))
               for k in range(idx.size)]
    for colour, k in zip(colours, idx):
        for link in links:
            pts = result.nodes_xy[k, link - 1]
            ax.plot(pts[:, 0], pts[:, 1], "-o", ms=2, lw=1, color=colour)
    ax.plot([0], [0], "ks")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"side view, {idx.size} instants 0..{result.t[idx[-1]]:.2f} s (blue -> red later)"[:80])
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_time_view(result: SuperpositionResult, links=(1, 2), snapshots: int = 40) -> Figure:
    """Figs. 12(b) and 16(b): the deformed links against time (3-D: x, t, y)."""
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the projection)

    fig = Figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    for k in _snapshot_indices(result, snapshots):
        for link in links:
            pts = result.nodes_xy[k, link - 1]
            ax.plot(pts[:, 0], np.full(pts.shape[0], result.t[k]), pts[:, 1], lw=0.8,
                    color="C0" if link == 1 else "C3")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("t [s]")
    ax.set_zlabel("y [m]")
    ax.set_title("motion against time (Morris & Madani Figs. 12(b), 16(b))")
    return fig


def plot_comparison(comparison: EngineComparison) -> Figure:
    """Tip trajectories of the superposition and of the engine, side by side, and their error."""
    sup = comparison.superposition
    fig = Figure(figsize=(12, 4.5))
    axes = fig.subplots(1, 3)
    for ax, (s, e, title) in zip(axes[:2], ((sup.link1_tip_xy, comparison.engine_link1_tip, "link 1's tip"),
                                             (sup.end_effector_xy, comparison.engine_end_effector,
                                              "end effector"))):
        ax.plot(*s.T, label="superposition (Fig. 8)")
        ax.plot(*e.T, "--", label="engine, prescribed joints")
        ax.set_title(title)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[2].plot(comparison.t, 1e3 * comparison.error_link1, label="link 1's tip")
    axes[2].plot(comparison.t, 1e3 * comparison.error_end_effector, label="end effector")
    axes[2].set_xlabel("t [s]")
    axes[2].set_ylabel("displacement difference [mm]")
    axes[2].grid(alpha=0.3)
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_speed_sweep(rows: list[dict]) -> Figure:
    """The superposition's error against the engine as the manoeuvre speeds up."""
    T = [r["duration_s"] for r in rows]
    fig = Figure(figsize=(6, 4.5))
    ax = fig.add_subplot()
    ax.loglog(T, [1e3 * r["max_error_end_effector_m"] for r in rows], "o-", label="end effector")
    ax.loglog(T, [1e3 * r["max_error_link1_m"] for r in rows], "s-", label="link 1's tip")
    ax.loglog(T, [1e3 * r["max_dynamic_error_end_effector_m"] for r in rows], "o--",
              label="end effector, vibration only")
    ax.loglog(T, [1e3 * r["max_dynamic_error_link1_m"] for r in rows], "s--",
              label="link 1's tip, vibration only")
    ax.set_xlabel("manoeuvre duration [s]")
    ax.set_ylabel("max displacement difference [mm]")
    ax.invert_xaxis()
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    return fig
