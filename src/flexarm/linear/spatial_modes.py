"""Vibration modes, Damaren's endpoint-node measure and mode-shape pictures of a spatial arm
linearised about a configuration (docs/spatial.md sections 9 and 11).

``(K_t - omega^2 M(q0)) x = 0`` at ``q0 = (theta, q_e = 0)`` with ``K_t = K + dg/dq`` (the
elastic stiffness and the gravity stiffness: fourth-order central differences of the spatial
engine's gravity forces). Free joints: all coordinates, the n lowest (rigid) modes left out;
locked joints: the elastic block. Bascetta's eigenproblem (section 3.1) is the same without
gravity. J_alpha (Damaren eq. 33) is taken on a task made of rows of the end effector's
6-D Jacobian: the 3-D position by default, or the full pose.
"""

from __future__ import annotations

import os

import numpy as np

from flexarm.choices import SPATIAL_TASKS
from flexarm.engine.inputs import joint_angles
from flexarm.engine.spatial_dynamics import (make_spatial_data, spatial_mass_matrix, spatial_rnea,
                                             spatial_tip_jacobian)
from flexarm.engine.spatial_model import SpatialModel, build_spatial_model
from flexarm.errors import ModelError, OptionError
from flexarm.linear._common import _choice, _gravity_stiffness, _has_gravity
from flexarm.linear.endpoint import SweepEngine, lemma1_matrix
from flexarm.linear.modal import JOINTS, ModalResult, modal_jalpha, modal_solution, mode_scale
from flexarm.linear.state_space import EQUILIBRIA, _coordinate_scale, newton_equilibrium

__all__ = ["TASK_ROWS", "TASKS", "spatial_operating_point", "spatial_stiffness_matrix",
           "spatial_task_jacobians", "spatial_endpoint_node_measure", "spatial_lemma1_residual",
           "spatial_modal", "spatial_modes", "spatial_sweep_engine",
           "plot_spatial_mode_shapes"]

TASK_ROWS = ("x", "y", "z", "rx", "ry", "rz")
"""End-effector task coordinates: world position (m) and small world rotation (rad)."""
TASKS = dict(zip(SPATIAL_TASKS, (("x", "y", "z"), TASK_ROWS)))
_JACOBIAN_ROW = {"x": 3, "y": 4, "z": 5, "rx": 0, "ry": 1, "rz": 2}   # of spatial_tip_jacobian


def spatial_operating_point(model: SpatialModel, theta=None, equilibrium: str = "undeformed",
                            data=None) -> np.ndarray:
    """``q0`` (nq,): ``(theta, 0)`` for ``'undeformed'``, ``(theta, q_e*)`` for ``'gravity'`` (the
    static deflection under gravity at fixed joint angles, Newton as the planar
    :func:`~flexarm.linear.static_equilibrium`); theta (n_links,) defaults to initial_theta."""
    _choice("equilibrium", equilibrium, EQUILIBRIA)
    n = model.n_links
    q = np.zeros(model.nq)
    q[:n] = joint_angles(model, theta)
    if equilibrium == "undeformed" or model.nq == n or not _has_gravity(model):
        return q
    data = data or make_spatial_data(model)
    zero = np.zeros(model.nq)
    a = model.arrays
    masses = float(a.tip_mass.sum() + a.root_mass.sum()) + sum(link.mass for link in model.spec.links)
    scale = max(float(np.linalg.norm(model.gravity)) * masses,
                float(np.abs(_gravity_forces(model, data, q)[n:]).max()))
    return newton_equilibrium(q, n, lambda qq: spatial_rnea(model, data, qq, zero, zero)[n:],
                              lambda qq: spatial_stiffness_matrix(model, qq, data)[0], scale, 1e-12, 50)


def _gravity_forces(model: SpatialModel, data, q: np.ndarray) -> np.ndarray:
    """``g(q) = rnea(q, 0, 0) - rnea(q, 0, 0, gravity=False)`` (nq,): minus the generalised weight."""
    zero = np.zeros(model.nq)
    return spatial_rnea(model, data, q, zero, zero) - spatial_rnea(model, data, q, zero, zero, gravity=False)


def spatial_stiffness_matrix(model: SpatialModel, q, data=None, step: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """``(K_t, K_g)`` (nq, nq) at rest at q: ``K_t = K + dg/dq``, the gravity part ``K_g`` by the
    fourth-order differences of the planar :func:`~flexarm.linear.stiffness_matrix` (steps ``step``
    x 1 rad or x the link length) of :func:`_gravity_forces`."""
    data = data or make_spatial_data(model)
    q = np.asarray(q, dtype=float)
    Kg = np.zeros((model.nq, model.nq))
    if _has_gravity(model):
        Kg = _gravity_stiffness(lambda qq: _gravity_forces(model, data, qq), q, step * _coordinate_scale(model))
    return np.asarray(model.K) + Kg, Kg


def task_rows(task) -> tuple:
    """The task's row names: 'position', 'pose' or a sequence of names from :data:`TASK_ROWS`."""
    rows = TASKS.get(task) if isinstance(task, str) else tuple(task) if task is not None else None
    if not rows or any(r not in TASK_ROWS for r in rows) or len(set(rows)) != len(rows):
        raise OptionError("task", repr(task), "expected 'position', 'pose' or distinct names from "
                          + ", ".join(TASK_ROWS))
    return rows


def spatial_task_jacobians(model: SpatialModel, q, task="position", data=None) -> tuple[np.ndarray, np.ndarray]:
    """``(J_theta, J_e)`` (r, n), (r, nq - n): the task rows of the end effector's Jacobian at q
    (Damaren eq. 16-19 in 3-D: position rows in m, rotation rows in rad)."""
    J = spatial_tip_jacobian(model, data or make_spatial_data(model), q)
    J = J[[_JACOBIAN_ROW[r] for r in task_rows(task)]]
    n = model.n_links
    return J[:, :n].copy(), J[:, n:].copy()


def spatial_endpoint_node_measure(model: SpatialModel, theta=None, task="position") -> np.ndarray:
    """Damaren's ``J_alpha = |J_theta theta_a + J_e q_ea| / |J_theta theta_a|`` (eq. 33) of every
    unconstrained vibration mode at ``(theta, q_e = 0)``, ascending frequency (see
    :func:`spatial_modal`)."""
    return spatial_modal(model, theta, "free", task).j_alpha


def spatial_lemma1_residual(model: SpatialModel, theta=None, task="position", normalized: bool = False) -> np.ndarray:
    """Damaren's Lemma 1, ``M_thth J_theta^-1 J_e - M_thetae`` (n, N_e) at ``(theta, 0)``: zero iff
    every unconstrained mode has a node at the end effector on ``task`` (whose J_theta must be
    square: 'position' for three joints); ``normalized``: divided by ``|M_thetae|_F``."""
    data = make_spatial_data(model)
    q = spatial_operating_point(model, theta)
    Jt, Je = spatial_task_jacobians(model, q, task, data)
    return lemma1_matrix(spatial_mass_matrix(model, data, q), Jt, Je, normalized)


def spatial_sweep_engine(geometric_stiffening: bool = True, motor_model: str = "complete",
                         task="position") -> SweepEngine:
    """The spatial engine for :func:`flexarm.linear.jalpha_sweep`: spatial models, their mass
    matrices, and the ``task`` rows of the end-effector Jacobian at ``(theta_b, q_e = 0)``."""
    rows = task_rows(task)

    def masses(model, Q):
        data = make_spatial_data(model)
        return np.stack([spatial_mass_matrix(model, data, q) for q in Q])

    def jacobians(model, thetas):
        data = make_spatial_data(model)
        q = np.zeros(model.nq)
        pairs = []
        for theta in thetas:
            q[:model.n_links] = theta
            pairs.append(spatial_task_jacobians(model, q, rows, data))
        return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])

    return SweepEngine(build=lambda spec: build_spatial_model(spec, geometric_stiffening, motor_model),
                       mass_matrix=lambda model, q: spatial_mass_matrix(model, make_spatial_data(model), q),
                       mass_matrices=masses, jacobians=jacobians)


def spatial_modal(model: SpatialModel, theta=None, joints: str = "free", task="position",
                  equilibrium: str = "undeformed") -> ModalResult:
    """Unconstrained (``joints='free'``) or constrained (``'locked'``) modes of a spatial arm at theta.

    The same :class:`~flexarm.linear.ModalResult` as the planar :func:`~flexarm.linear.modes`, with
    3-D stations: ``x`` (n_links, G + 2) the root, the engine's Gauss stations and the tip; ``points``
    (n_links, G + 2, 3) their world positions; ``shapes`` (m, n_links, G + 2, 3) their displacement per
    unit modal amplitude; a flexible base's in ``base_x``, ``base_points``, ``base_shapes``.
    ``j_alpha`` is taken on ``task`` (:func:`spatial_task_jacobians`); a mode
    the joints do not move (``J_theta theta_a = 0``: no joint torque excites it) has ``inf``.
    ``equilibrium``: about ``q_e = 0`` or the static deflection under gravity
    (:func:`spatial_operating_point`).
    """
    _choice("joints", joints, JOINTS)
    rows = task_rows(task)
    data = make_spatial_data(model)
    q = spatial_operating_point(model, theta, equilibrium, data)
    n = model.n_links
    M = spatial_mass_matrix(model, data, q)
    Kt, _ = spatial_stiffness_matrix(model, q, data)
    omega, zeta, V, rigid_omega, rigid_V = modal_solution(M, Kt, np.asarray(model.D), n, joints,
                                                          _has_gravity(model))
    ja = modal_jalpha(lambda: spatial_task_jacobians(model, q, rows, data), V, n, joints)
    points, shapes = _station_shapes(model, q, V)       # rows: the links, then the base
    length = model.arrays.length[:, None]
    x = np.hstack([np.zeros_like(length), model.arrays.station_x[:length.size], length])
    base = {}
    if model.spec.base is not None:
        base = dict(base_x=x[n], base_points=points[n], base_shapes=shapes[:, n])
    x, points, shapes = x[:n], points[:n], shapes[:, :n]
    return ModalResult(
        joints=joints, equilibrium=equilibrium, theta_rad=q[:n].copy(), q_bar=q,
        frequencies_hz=omega / (2 * np.pi), omega=omega, damping_ratios=zeta, vectors=V,
        rigid_frequencies_hz=rigid_omega / (2 * np.pi), rigid_vectors=rigid_V, x=x, points=points,
        shapes=shapes, j_alpha=ja, q_names=tuple(model.q_names), name=model.spec.name, **base)


def _station_shapes(model: SpatialModel, q: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World stations (bodies, p, 3) at q, the links' and then a flexible base's, and their
    displacements per unit amplitude of each column of V (m, bodies, p, 3): central differences
    of the centre lines (exact for the quadratic foreshortening; the joint rotations leave
    ~1e-12 relative at the step used)."""
    from flexarm.sim.spatial_plot import spatial_centre_lines   # deferred: matplotlib-free but heavy

    points = np.array(spatial_centre_lines(model, q, base=True))
    scale = _coordinate_scale(model)
    shapes = np.zeros((V.shape[1],) + points.shape)
    for a in range(V.shape[1]):
        h = 1e-6 / max(float(np.abs(V[:, a] / scale).max()), 1e-300)
        plus = np.array(spatial_centre_lines(model, q + h * V[:, a], base=True))
        minus = np.array(spatial_centre_lines(model, q - h * V[:, a], base=True))
        shapes[a] = (plus - minus) / (2 * h)
    return points, shapes


def spatial_modes(model: SpatialModel, theta=None, joints: str = "free") -> np.ndarray:
    """Vibration frequencies (Hz, ascending) at ``theta`` (n_links,) (default: initial_theta).

    Parameters
    ----------
    joints : {'free', 'locked'}
    """
    return spatial_modal(model, theta, joints).frequencies_hz


def _equal_axes(ax, points: np.ndarray) -> None:
    """One scale on x, y and z: a cube around the points (a straight arm stays straight)."""
    centre = 0.5 * (points.max(axis=0) + points.min(axis=0))
    half = 0.5 * float(np.max(points.max(axis=0) - points.min(axis=0))) or 1.0
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - half, c + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def plot_spatial_mode_shapes(result: ModalResult, path=None, count: int | None = None,
                             scale: float | None = None, title: str = ""):
    """Each mode's deformed arm over the undeformed one, in 3-D (the spatial Damaren Fig. 6).

    ``count``: modes to draw (default all, at most 12); ``scale``: displacement magnification
    (default: the largest displacement drawn as 15 % of the arm's reach). Written atomically to
    ``path`` if given. Returns the Figure.
    """
    from flexarm.sim.plot import _pyplot, save_figure

    m = min(result.n_modes if count is None else int(count), result.n_modes, 12)
    if m == 0:
        raise ModelError("plot_spatial_mode_shapes: the result has no vibration modes (rigid links?)")
    cols = min(m, 4)
    rows = int(np.ceil(m / cols))
    fig = _pyplot().figure(figsize=(3.4 * cols, 3.4 * rows))
    pts = result.points
    reach = float(np.max(np.linalg.norm(pts.reshape(-1, 3), axis=1))) or 1.0
    for a in range(m):
        ax = fig.add_subplot(rows, cols, a + 1, projection="3d")
        disp = result.shapes[a]
        s = mode_scale(result, a, reach, scale)
        deformed = pts + s * disp
        if result.base_points is not None:        # the flexible base, in black
            ax.plot(*result.base_points.T, color="0.7", lw=1.2, ls="--")
            ax.plot(*(result.base_points + s * result.base_shapes[a]).T, lw=2, color="k")
        for i in range(pts.shape[0]):
            ax.plot(*pts[i].T, color="0.7", lw=1.2, ls="--")
            ax.plot(*deformed[i].T, lw=2, color=f"C{i}")
            ax.scatter(*deformed[i, -1], color="k", s=8)
        _equal_axes(ax, np.concatenate([pts.reshape(-1, 3), deformed.reshape(-1, 3), np.zeros((1, 3))]))
        label = f"mode {a + 1}: {result.frequencies_hz[a]:.2f} Hz"
        if np.isfinite(result.j_alpha[a]):
            label += f"\nJ = {result.j_alpha[a]:.3g}"
        ax.set_title(label, fontsize=9)
        ax.tick_params(labelsize=6)
        for axis_label, setter in zip("xyz", (ax.set_xlabel, ax.set_ylabel, ax.set_zlabel)):
            setter(f"{axis_label} [m]", fontsize=7)
    fig.suptitle(title or f"{'unconstrained' if result.joints == 'free' else 'constrained'} mode shapes, "
                 f"theta = {np.round(np.degrees(result.theta_rad), 1).tolist()} deg", fontsize=10)
    fig.subplots_adjust(hspace=0.3, wspace=0.15)
    if path is not None:
        save_figure(fig, os.fspath(path), option="path")
    return fig
