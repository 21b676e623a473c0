"""The linear model and Damaren's transfer matrix of a spatial arm about ``(theta, q_e_bar)``
(docs/spatial.md section 11): :func:`spatial_linearize` -> :class:`~flexarm.linear.LinearModel`
(the planar class: the same A, B, C, D, names, ``.npz`` / ``.mat`` files) and
:func:`spatial_transfer_matrix` -> :class:`~flexarm.linear.DamarenTransfer`.

``M dq'' + D dq' + K_t dq = B_q du`` with the spatial engine's M, D and
``K_t = K + dg/dq`` (:func:`~flexarm.linear.spatial_modes.spatial_stiffness_matrix`), the
velocity terms being quadratic in v. Without gravity every ``(theta, 0)`` is an equilibrium;
under gravity ``equilibrium='gravity'`` linearises about the static deflection, and
``'undeformed'`` leaves the elastic rows of the static forces in ``residual`` (as the planar).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from flexarm.engine.spatial_dynamics import (make_spatial_data, spatial_mass_matrix, spatial_rnea,
                                             spatial_tip_jacobian, spatial_tip_pose)
from flexarm.engine.spatial_model import SpatialModel
from flexarm.linear._common import _finite_mu, _has_gravity
from flexarm.linear.spatial_modes import (spatial_operating_point, spatial_stiffness_matrix,
                                          spatial_task_jacobians, task_rows)
from flexarm.linear.state_space import LinearModel, assemble_linear_model, output_groups
from flexarm.linear.transfer import DamarenTransfer, damaren_transfer

__all__ = ["SPATIAL_OUTPUTS", "spatial_linearize", "spatial_transfer_matrix"]

SPATIAL_OUTPUTS = ("theta", "theta_dot", "q", "v", "end_effector", "end_effector_dot",
                   "end_effector_rotation", "end_effector_omega", "mu_tip", "mu_tip_rate", "tip_deflection")
"""Output groups of :func:`spatial_linearize` (deviations from the operating point):

- ``theta`` / ``theta_dot``, ``q`` / ``v``: as the planar :data:`~flexarm.linear.OUTPUTS`;
- ``end_effector`` / ``end_effector_dot``: world position / velocity of the last link's tip (x, y, z);
- ``end_effector_rotation`` / ``end_effector_omega``: the tip frame's small world rotation vector
  ``dphi`` (``R = exp([dphi]x) R_bar``; y_bar = 0) / its angular velocity;
- ``mu_tip`` / ``mu_tip_rate``: Damaren's ``J_theta dtheta + mu J_e dq_e`` (eq. 3) in 3-D / its rate;
- ``tip_deflection``: each link's tip deflection in its own frame, ``w_y(l)`` then ``w_z(l)`` (2 n).
"""


def _tip_deflection_rows(model: SpatialModel) -> tuple[np.ndarray, list]:
    """``d(w_y(l_i), w_z(l_i)) / dq`` (2 n, nq): the bending bases' tip values on each link's
    in-plane and out-of-plane coordinates."""
    C = np.zeros((2 * model.n_links, model.nq))
    names = []
    for i, (in_plane, out_of_plane) in enumerate(model.bases):
        start = model.q_offsets[i]
        length = float(model.spec.links[i].length)
        for row, basis in ((2 * i, in_plane), (2 * i + 1, out_of_plane)):
            if basis.n:
                C[row, start:start + basis.n] = basis.shapes([length])[:, 0]
            start += basis.n
        names += [f"w_tip{i + 1}.y", f"w_tip{i + 1}.z"]
    return C, names


def _output_rows(model: SpatialModel, data, q: np.ndarray, name: str, mu: float) -> tuple:
    """(C_q, C_v, names, y_bar) of one output group at q."""
    n, nq = model.n_links, model.nq
    if name in ("theta", "theta_dot", "q", "v"):
        size = n if name.startswith("theta") else nq
        labels = [f"theta{i + 1}" for i in range(n)] if size == n else list(model.q_names)
        eye = np.eye(size, nq)
        if name in ("theta", "q"):
            return eye, np.zeros((size, nq)), labels, q[:size].copy()
        return np.zeros((size, nq)), eye, [f"{s}_dot" for s in labels], np.zeros(size)
    if name == "tip_deflection":
        C, labels = _tip_deflection_rows(model)
        return C, np.zeros(C.shape), labels, C @ q
    J = spatial_tip_jacobian(model, data, q)
    if name.startswith("mu_tip"):
        J = J[3:].copy()
        J[:, n:] *= mu
        labels = ["x_mu", "y_mu", "z_mu"]
    elif name in ("end_effector_rotation", "end_effector_omega"):
        J = J[:3]
        labels = ["rx_ee", "ry_ee", "rz_ee"]
    else:
        J = J[3:]
        labels = ["x_ee", "y_ee", "z_ee"]
    if name in ("end_effector_dot", "end_effector_omega", "mu_tip_rate"):
        return np.zeros((3, nq)), J, [f"{s}_dot" for s in labels], np.zeros(3)
    if name == "end_effector_rotation":
        return J, np.zeros((3, nq)), labels, np.zeros(3)
    position = spatial_tip_pose(model, data, q)[0]
    if name == "mu_tip":
        rigid = q.copy()
        rigid[n:] = 0.0
        anchor = spatial_tip_pose(model, data, rigid)[0]
        position = anchor + mu * (position - anchor)
    return J, np.zeros((3, nq)), labels, position


def spatial_linearize(model: SpatialModel, theta=None, outputs: Sequence[str] = ("theta", "theta_dot"),
                      mu: float = 1.0, equilibrium: str = "undeformed") -> LinearModel:
    """Linearise the spatial arm about ``(theta, q_e_bar)``, ``v = 0``.

    Parameters
    ----------
    model : SpatialModel
    theta : array_like (n,), optional
        Joint angles (rad); default ``spec.initial_theta`` or zeros.
    outputs : sequence of str
        Output groups from :data:`SPATIAL_OUTPUTS` (aliases as the planar linearize), in order.
    mu : float
        Damaren's mu for the 'mu_tip' / 'mu_tip_rate' outputs.
    equilibrium : {'undeformed', 'gravity'}
        ``q_e_bar = 0``, or the static deflection under gravity (:func:`spatial_operating_point`).

    Returns
    -------
    LinearModel
    """
    outs = output_groups(outputs, SPATIAL_OUTPUTS)
    mu = _finite_mu(mu)
    data = make_spatial_data(model)
    q = spatial_operating_point(model, theta, equilibrium, data)
    M = spatial_mass_matrix(model, data, q)
    Kt, Kg = spatial_stiffness_matrix(model, q, data)
    rows = [_output_rows(model, data, q, o, mu) for o in outs]
    zero = np.zeros(model.nq)
    return assemble_linear_model(model, q, M, Kt, Kg, np.asarray(model.D), rows,
                                 spatial_rnea(model, data, q, zero, zero), equilibrium, outs, mu)


def spatial_transfer_matrix(model: SpatialModel, theta=None, mu: float = 1.0, task="position") -> DamarenTransfer:
    """Damaren's transfer matrix (eq. 10-12) of a spatial arm at ``(theta, q_e = 0)``, from the
    task force ``u = J_theta^-T tau`` to the mu-tip rate on ``task`` (its J_theta must be square:
    'position' for three joints, ('x', 'y') for a planar two-link arm, ...). Gravity and damping
    are left out, as in the planar :func:`~flexarm.linear.transfer_matrix`."""
    mu = _finite_mu(mu)
    data = make_spatial_data(model)
    q = spatial_operating_point(model, theta)
    rows = task_rows(task)
    Jt, Je = spatial_task_jacobians(model, q, rows, data)
    return damaren_transfer(q[:model.n_links], spatial_mass_matrix(model, data, q), np.asarray(model.K).copy(),
                            Jt, Je, mu, rows, _has_gravity(model))
