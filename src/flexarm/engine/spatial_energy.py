"""Spatial energy and end-effector kinematics (docs/spatial.md sections 7-8).

Energy from the velocities of the passes: each link ``1/2 x.body x`` with ``x = (w, v_origin,
q_e_dot)``, tip bodies ``1/2 m_t |v_tip|^2 + 1/2 w_tip.I_t w_tip``, rotors ``1/2 J_r psi'^2``
(complete) or ``1/2 N^2 J_r theta'^2`` (approximate); ``V_e = 1/2 q_e.K q_e``; ``V_g = -g.(m p +
R s) - m_t g.p_tip``. The end effector is the last link's tip frame; its Jacobian's columns are
velocity passes with unit rates.
"""

from __future__ import annotations

import numpy as np

from flexarm.engine import spatial_layout as L
from flexarm.engine.spatial_passes import joint_rate, position_pass, velocity_pass
from flexarm.jit import njit

__all__ = ["end_effector_row", "spatial_energy_kernel", "spatial_tip_pose_kernel", "spatial_tip_jacobian_kernel"]


@njit(cache=True)
def spatial_energy_kernel(m, w, q, v, out):
    """``out[:] = (T, V_elastic, V_gravity)``."""
    nl = m.ints.shape[0]
    complete = m.glob[L.COMPLETE_MOTOR] > 0.5
    g = np.array([m.glob[L.GRAVITY_X], m.glob[L.GRAVITY_Y], m.glob[L.GRAVITY_Z]])
    position_pass(m, w, q)
    velocity_pass(m, w, q, v)
    T = Ve = Vg = 0.0
    for i in range(nl):
        ne, q0 = m.ints[i, L.NE], m.ints[i, L.Q0]
        x = np.empty(6 + ne)
        x[:3], x[3:6], x[6:] = w.w[i], w.v[i], v[q0:q0 + ne]
        T += 0.5 * (x @ (np.ascontiguousarray(w.body[i, :6 + ne, :6 + ne]) @ x))
        T += 0.5 * m.tip_mass[i] * (w.v_tip[i] @ w.v_tip[i])
        T += 0.5 * (w.w_tip[i] @ (w.tip_I[i] @ w.w_tip[i]))
        thd = joint_rate(m, i, v)
        J, N = m.rotor_inertia[i], m.gear_ratio[i]
        T += 0.5 * J * (w.psi_dot[i] ** 2 if complete else (N * thd) ** 2)
        for j in range(ne):
            for k in range(ne):
                Ve += 0.5 * q[q0 + j] * m.K[i, j, k] * q[q0 + k]
        tip = w.p[i] + w.R[i] @ w.d[i]
        Vg -= g @ (w.link_mass[i] * w.p[i] + w.R[i] @ w.first_moment[i]) + m.tip_mass[i] * (g @ tip)
    out[0], out[1], out[2] = T, Ve, Vg


@njit(cache=True, inline="always")
def end_effector_row(m):
    """The row of the last link (the last of the chain)."""
    return m.ints[m.ints.shape[0] - 1, L.CHAIN]


@njit(cache=True)
def spatial_tip_pose_kernel(m, w, q, position, rotation):
    """World position (3,) and rotation (3, 3) of the last link's tip frame."""
    position_pass(m, w, q)
    n = end_effector_row(m)
    position[:] = w.p[n] + w.R[n] @ w.d[n]
    rotation[:, :] = w.R[n] @ w.Re[n]


@njit(cache=True)
def spatial_tip_jacobian_kernel(m, w, q, J):
    """``J`` (6, nq): world angular velocity (rows 0-2) and tip point velocity (rows 3-5) of the
    last link's tip frame per coordinate rate."""
    nq = J.shape[1]
    n = end_effector_row(m)
    unit = np.zeros(nq)
    position_pass(m, w, q)
    for j in range(nq):
        unit[j] = 1.0
        velocity_pass(m, w, q, unit)
        J[:3, j] = w.R[n] @ w.w_tip[n]
        J[3:, j] = w.R[n] @ w.v_tip[n]
        unit[j] = 0.0
