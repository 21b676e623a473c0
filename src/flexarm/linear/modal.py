"""Unconstrained (joints free) and constrained (joints locked) vibration modes:
:func:`modes` -> :class:`ModalResult`, :func:`mode_frequencies_hz` (the frequencies alone), and
:func:`plot_mode_shapes` (Damaren Fig. 6)."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from flexarm.engine.dynamics import mass_matrix
from flexarm.errors import ModelError, OptionError
from flexarm.engine.kinematics import (base_point_jacobian, base_point_position, point_jacobian,
                                       point_position)
from flexarm.engine.model import Model
from flexarm.linear._common import STILL, _choice, _data, _eig, _has_gravity
from flexarm.linear.state_space import EQUILIBRIA, operating_point, stiffness_matrix

JOINTS = ("free", "locked")


@dataclass(frozen=True, eq=False)
class ModalResult:
    """Unconstrained (joints free, Damaren eq. 5-7) or constrained (joints locked) modes.

    Attributes
    ----------
    joints, equilibrium : str
        'free' | 'locked'; 'undeformed' | 'gravity'.
    theta_rad, q_bar : ndarray
        Operating point.
    frequencies_hz, omega : ndarray (m,)
        Vibration modes only, ascending (Hz, rad/s).
    damping_ratios : ndarray (m,)
        ``zeta_a = q_a^T D q_a / (2 omega_a)`` (M-normalised q_a; exact for classical damping).
    vectors : ndarray (nq, m)
        Mode vectors ``q_a = (theta_a, q_ea)``, M-orthonormal (eq. 6); for locked joints the joint
        rows are zero. Sign: largest-magnitude entry positive.
    rigid_frequencies_hz, rigid_vectors : ndarray (r,), (nq, r)
        The n lowest modes of the free problem (zero frequency without gravity; pendulum-like
        modes under gravity); empty for locked joints.
    x : ndarray (n_links, p)
        Stations along each link (m) where the shapes are sampled.
    points : ndarray (n_links, p, 2)
        World positions of the stations at the operating point (p, 3 for a spatial arm:
        :func:`flexarm.linear.spatial_modes.spatial_modal`).
    shapes : ndarray (m, n_links, p, 2)
        World displacement of each station per unit modal amplitude (mode shape in physical space;
        plot ``points + s * shapes[a]``).
    j_alpha : ndarray (m,)
        Damaren's endpoint-node measure (eq. 33) of each mode (nan for locked joints, inf for a
        mode the joints do not move).
    q_names : tuple of str
    base_x, base_points, base_shapes : ndarray (p,), (p, d), (m, p, d), or None
        The same for the flexible base, from its clamp to its tip (None without one).
    """

    joints: str
    equilibrium: str
    theta_rad: np.ndarray
    q_bar: np.ndarray
    frequencies_hz: np.ndarray
    omega: np.ndarray
    damping_ratios: np.ndarray
    vectors: np.ndarray
    rigid_frequencies_hz: np.ndarray
    rigid_vectors: np.ndarray
    x: np.ndarray
    points: np.ndarray
    shapes: np.ndarray
    j_alpha: np.ndarray
    q_names: tuple = ()
    name: str = ""
    base_x: np.ndarray | None = None
    base_points: np.ndarray | None = None
    base_shapes: np.ndarray | None = None

    @property
    def n_modes(self) -> int:
        return int(self.frequencies_hz.size)

    def __repr__(self) -> str:
        """One line: where, and the first frequencies (the arrays stay out of it)."""
        shown = ", ".join(f"{f:.4g}" for f in self.frequencies_hz[:4])
        more = ", ..." if self.n_modes > 4 else ""
        return (f"ModalResult({self.name!r}, joints={self.joints!r}, equilibrium="
                f"{self.equilibrium!r}, theta_deg={np.round(np.degrees(self.theta_rad), 3).tolist()}, "
                f"{self.n_modes} modes: frequencies_hz=[{shown}{more}])")

    def to_dict(self) -> dict:
        """JSON-ready summary (lists of floats; shapes included as nested lists)."""
        return {
            "name": self.name, "joints": self.joints, "equilibrium": self.equilibrium,
            "theta_rad": self.theta_rad.tolist(), "theta_deg": np.degrees(self.theta_rad).tolist(),
            "frequencies_hz": self.frequencies_hz.tolist(), "damping_ratios": self.damping_ratios.tolist(),
            "rigid_frequencies_hz": self.rigid_frequencies_hz.tolist(),
            "j_alpha": [None if not np.isfinite(v) else float(v) for v in self.j_alpha],
            "q_names": list(self.q_names), "vectors": self.vectors.T.tolist(),
            "x": self.x.tolist(), "points": self.points.tolist(), "shapes": self.shapes.tolist(),
            "base": None if self.base_points is None else {
                "x": self.base_x.tolist(), "points": self.base_points.tolist(),
                "shapes": self.base_shapes.tolist()},
        }


def _sign_fix(V: np.ndarray) -> np.ndarray:
    if V.size == 0:
        return V
    idx = np.argmax(np.abs(V), axis=0)
    s = np.sign(V[idx, np.arange(V.shape[1])])
    s[s == 0] = 1.0
    return V * s


def modes(model: Model, theta=None, joints: str = "free", equilibrium: str = "undeformed",
          n_points: int = 41, data=None, angle: bool | None = None) -> ModalResult:
    """Unconstrained (``joints='free'``) or constrained (``'locked'``) vibration modes at theta.

    Free joints solve Damaren eq. 5, ``(K_t - omega^2 M) q_a = 0`` over all coordinates: the
    n lowest are the rigid modes (zero frequency without gravity), the rest are returned as the
    vibration modes. Locked joints solve the elastic block ``(K_t,ee - omega^2 M_ee) q_e = 0``
    (the rotors then turn with their stators: the complete motor model keeps their inertia in
    M_ee). ``K_t`` includes the gravity stiffness at the operating point (see :func:`linearize`).

    Parameters
    ----------
    n_points : int
        Stations per link for the physical mode shapes (>= 2).
    angle : bool, optional
        Passed to :func:`task_jacobians` for J_alpha.

    Returns
    -------
    ModalResult
    """
    _choice("joints", joints, JOINTS)
    _choice("equilibrium", equilibrium, EQUILIBRIA)
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 2:
        raise OptionError("n_points", repr(n_points), "expected an integer >= 2")
    q, (omega, zeta, V, rigid_omega, rigid_V) = _solved(model, theta, joints, equilibrium, data)
    n = model.n_links

    def jacobians():
        from flexarm.linear.endpoint import task_jacobians

        return task_jacobians(model, q, angle)

    ja = modal_jalpha(jacobians, V, n, joints)
    xs = np.stack([np.linspace(0.0, float(link.length), n_points) for link in model.spec.links])
    pts = np.stack([point_position(model, q, i, xs[i]) for i in range(n)])
    shapes = np.zeros((V.shape[1], n, n_points, 2))
    for i in range(n):
        Jp = point_jacobian(model, q, i, xs[i])              # (p, 2, nq)
        shapes[:, i] = np.einsum("pkq,qa->apk", Jp, V)
    base = {}
    if model.spec.base is not None:
        bx = np.linspace(0.0, float(model.spec.base.length), n_points)
        base = dict(base_x=bx, base_points=base_point_position(model, q, bx),
                    base_shapes=np.einsum("pkq,qa->apk", base_point_jacobian(model, q, bx), V))
    return ModalResult(
        joints=joints, equilibrium=equilibrium, theta_rad=q[:n].copy(), q_bar=q,
        frequencies_hz=omega / (2 * np.pi), omega=omega, damping_ratios=zeta, vectors=V,
        rigid_frequencies_hz=rigid_omega / (2 * np.pi), rigid_vectors=rigid_V, x=xs, points=pts,
        shapes=shapes, j_alpha=ja, q_names=tuple(model.q_names), name=model.spec.name, **base)


def mode_frequencies_hz(model: Model, theta=None, joints: str = "free",
                        equilibrium: str = "undeformed", data=None) -> np.ndarray:
    """``modes(model, theta, joints, equilibrium).frequencies_hz`` (m,), the same numbers,
    without the mode shapes and J_alpha (what the gain rules need)."""
    _choice("joints", joints, JOINTS)
    _choice("equilibrium", equilibrium, EQUILIBRIA)
    omega = _solved(model, theta, joints, equilibrium, data)[1][0]
    return omega / (2 * np.pi)


def _solved(model: Model, theta, joints: str, equilibrium: str, data) -> tuple:
    """(q_bar, :func:`modal_solution`) of the arm at its operating point."""
    data = _data(model, data)
    q = operating_point(model, theta, equilibrium, data)
    M = mass_matrix(model, data, q)
    Kt, _ = stiffness_matrix(model, q, data)
    return q, modal_solution(M, Kt, np.asarray(model.D), model.n_links, joints,
                             _has_gravity(model))


def modal_solution(M: np.ndarray, Kt: np.ndarray, Dm: np.ndarray, n: int, joints: str,
                   gravity: bool) -> tuple:
    """The modes of ``(K_t - omega^2 M) q_a = 0`` (free joints: all coordinates, the n lowest
    kept apart as the rigid modes) or of its elastic block (locked joints), for any engine.

    Returns
    -------
    (omega, zeta, V, rigid_omega, rigid_V) : (m,), (m,), (nq, m), (r,), (nq, r)
        Vibration frequencies (rad/s), damping ratios ``q_a^T D q_a / (2 omega_a)``, M-orthonormal
        vectors; the rigid modes (signed pendulum frequencies under gravity, else 0).
    """
    nq = M.shape[0]
    if joints == "free":
        w, V = _eig(Kt, M)
        V = _sign_fix(V)
        rigid_w, rigid_V = w[:n], V[:, :n]
        w, V = w[n:], V[:, n:]
    else:
        w, Ve = _eig(Kt[n:, n:], M[n:, n:])
        V = np.zeros((nq, w.size))
        V[n:] = Ve
        V = _sign_fix(V)
        rigid_w, rigid_V = np.zeros(0), np.zeros((nq, 0))
    if np.any(w < -1e-9 * max(1.0, float(np.abs(w).max(initial=0.0)))):
        raise ModelError("modes: negative stiffness at this operating point (unstable equilibrium "
                         "under gravity?): " + ", ".join(f"{v:.3g}" for v in w[w < 0][:3]))
    omega = np.sqrt(np.clip(w, 0.0, None))
    if gravity:      # pendulum-like; negative = unstable (sign carries it)
        rigid_omega = np.sign(rigid_w) * np.sqrt(np.abs(rigid_w))
    else:            # K has zero joint rows and columns: exactly zero (eq. 5-7)
        rigid_omega = np.zeros_like(rigid_w)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.einsum("ia,ij,ja->a", V, Dm, V) / (2.0 * omega)
    return omega, np.where(omega > 0, zeta, np.nan), V, rigid_omega, rigid_V


def modal_jalpha(jacobians, V: np.ndarray, n: int, joints: str) -> np.ndarray:
    """J_alpha (eq. 33) of the mode vectors V (nq, m) with ``jacobians() -> (J_theta, J_e)``, for
    any engine: nan for locked joints; inf for a mode the joints do not move (no joint torque
    excites it: ``B_q^T q_a = theta_a = 0``)."""
    if joints != "free" or not V.shape[1]:
        return np.full(V.shape[1], np.nan)
    from flexarm.linear.endpoint import _jalpha

    Jt, Je = jacobians()
    ja = _jalpha(Jt, Je, V, n)
    rigid_motion = np.linalg.norm(Jt @ V[:n], axis=0)
    ja[rigid_motion <= STILL * rigid_motion.max()] = np.inf
    return ja


def plot_mode_shapes(result: ModalResult, path=None, count: int | None = None,
                     scale: float | None = None, title: str = "", fig=None):
    """Damaren Fig. 6: each mode's deformed arm over the undeformed one.

    ``count``: modes to draw (default all, at most 12); ``scale``: displacement magnification
    (default: the largest displacement drawn as 15 % of the arm's reach). Drawn into ``fig`` (a
    new figure if None), written atomically to ``path`` if given. Returns the Figure.
    """
    from flexarm.sim.plot import _pyplot, save_figure

    m = result.n_modes if count is None else min(int(count), result.n_modes)
    m = min(m, 12)
    if m == 0:
        raise ModelError("plot_mode_shapes: the result has no vibration modes (rigid links?)")
    cols = min(m, 4 if m > 4 else m)
    rows = int(np.ceil(m / cols))
    if fig is None:
        fig = _pyplot().figure(figsize=(3.2 * cols, 3.2 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    pts = result.points
    reach = float(np.max(np.linalg.norm(pts.reshape(-1, 2), axis=1))) or 1.0
    for a in range(rows * cols):
        ax = axes[a // cols, a % cols]
        if a >= m:
            ax.axis("off")
            continue
        disp = result.shapes[a]
        s = mode_scale(result, a, reach, scale)
        if result.base_points is not None:        # the flexible base, in black
            ax.plot(*result.base_points.T, color="0.7", lw=1.5, ls="--")
            ax.plot(*(result.base_points + s * result.base_shapes[a]).T, lw=2, color="k")
        for i in range(pts.shape[0]):
            ax.plot(pts[i, :, 0], pts[i, :, 1], color="0.7", lw=1.5, ls="--")
            d = pts[i] + s * disp[i]
            ax.plot(d[:, 0], d[:, 1], lw=2, color=f"C{i}")
            ax.plot(d[-1, 0], d[-1, 1], "o", color="k", ms=4)
        ax.plot(0, 0, "ks", ms=5)
        ja = result.j_alpha[a]
        label = f"mode {a + 1}: {result.frequencies_hz[a]:.2f} Hz"
        if np.isfinite(ja):
            label += f"\nJ = {ja:.3g}"
        ax.set_title(label, fontsize=9)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x [m]", fontsize=8)
        ax.set_ylabel("y [m]", fontsize=8)
    fig.suptitle(title or f"{'unconstrained' if result.joints == 'free' else 'constrained'} mode shapes, "
                 f"theta = {np.round(np.degrees(result.theta_rad), 1).tolist()} deg", fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, os.fspath(path), option="path")
    return fig


def mode_scale(result: ModalResult, a: int, reach: float, scale: float | None) -> float:
    """The magnification mode a is drawn with: ``scale``, or by default its largest displacement
    (a flexible base's included) drawn as 15 % of ``reach``."""
    if scale is not None:
        return scale
    largest = float(np.abs(result.shapes[a]).max())
    if result.base_shapes is not None:
        largest = max(largest, float(np.abs(result.base_shapes[a]).max()))
    return 0.15 * reach / max(largest, 1e-300)


def modal_summary(result: "ModalResult") -> dict:
    """The JSON-ready summary of a modal analysis (what ``flexarm modes`` prints as JSON)."""
    return {
        "arm": result.name,
        "joints": result.joints,
        "equilibrium": result.equilibrium,
        "theta_rad": result.theta_rad.tolist(),
        "frequencies_hz": result.frequencies_hz.tolist(),
        "damping_ratios": [None if not np.isfinite(z) else float(z) for z in result.damping_ratios],
        "j_alpha": [None if not np.isfinite(j) else float(j) for j in result.j_alpha],
        "rigid_frequencies_hz": result.rigid_frequencies_hz.tolist(),
        "q_names": list(result.q_names),
    }
