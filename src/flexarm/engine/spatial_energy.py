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

__all__ = ["end_effector_row", "spatial_energy_kernel", "spatial_tip_pose_kernel",
           "spatial_tip_jacobian_kernel", "world_point", "rotated"]


@njit(cache=True)
def spatial_energy_kernel(m, w, q, v, out):
    """``out[:] = (T, V_elastic, V_gravity)`` (explicit loops: the kernel allocates nothing and
    calls no BLAS, so that it builds natively, flexarm.native)."""
    nl = m.ints.shape[0]
    complete = m.glob[L.COMPLETE_MOTOR] > 0.5
    g = (m.glob[L.GRAVITY_X], m.glob[L.GRAVITY_Y], m.glob[L.GRAVITY_Z])
    position_pass(m, w, q)
    velocity_pass(m, w, q, v)
    T = Ve = Vg = 0.0
    for i in range(nl):
        ne, q0 = m.ints[i, L.NE], m.ints[i, L.Q0]
        x = w.body_rate                     # link i's body velocity (w, v_origin, q_e')
        for r in range(3):
            x[r], x[3 + r] = w.w[i, r], w.v[i, r]
        for j in range(ne):
            x[6 + j] = v[q0 + j]
        T += 0.5 * _quadratic_form(w.body[i], x, 6 + ne)
        for r in range(3):
            T += 0.5 * m.tip_mass[i] * w.v_tip[i, r] * w.v_tip[i, r]
            T += 0.5 * w.w_tip[i, r] * (w.tip_I[i, r, 0] * w.w_tip[i, 0]
                                        + w.tip_I[i, r, 1] * w.w_tip[i, 1]
                                        + w.tip_I[i, r, 2] * w.w_tip[i, 2])
        thd = joint_rate(m, i, v)
        J, N = m.rotor_inertia[i], m.gear_ratio[i]
        T += 0.5 * J * (w.psi_dot[i] ** 2 if complete else (N * thd) ** 2)
        for j in range(ne):
            for k in range(ne):
                Ve += 0.5 * q[q0 + j] * m.K[i, j, k] * q[q0 + k]
        for r in range(3):   # -g.(m p + R s) - m_t g.p_tip
            Vg -= g[r] * (w.link_mass[i] * w.p[i, r] + rotated(w.R, i, w.first_moment[i], r)
                          + m.tip_mass[i] * world_point(w.p, w.R, i, w.d[i], r))
    out[0], out[1], out[2] = T, Ve, Vg


@njit(cache=True, inline="always")
def _quadratic_form(A, x, size):
    """``x.A x`` over the first ``size`` entries (the functions here take arrays, not the whole
    SpatialWork: Numba would count a reference to each of its arrays per call)."""
    total = 0.0
    for a in range(size):
        row = 0.0
        for b in range(size):
            row += A[a, b] * x[b]
        total += x[a] * row
    return total


@njit(cache=True, inline="always")
def rotated(R, i, x, r):
    """Component r of ``R[i] x`` (x (3,))."""
    return R[i, r, 0] * x[0] + R[i, r, 1] * x[1] + R[i, r, 2] * x[2]


@njit(cache=True, inline="always")
def world_point(p, R, i, x, r):
    """Component r of the world point ``p_i + R_i x`` of the point x (3,) in link i's frame (the
    tip point with x = d_i), from the position pass's p and R."""
    return p[i, r] + R[i, r, 0] * x[0] + R[i, r, 1] * x[1] + R[i, r, 2] * x[2]


@njit(cache=True, inline="always")
def end_effector_row(m):
    """The row of the last link (the last of the chain)."""
    return m.ints[m.ints.shape[0] - 1, L.CHAIN]


@njit(cache=True, native=True)
def spatial_tip_pose_kernel(m, w, q, position, rotation):
    """World position (3,) and rotation (3, 3) of the last link's tip frame."""
    position_pass(m, w, q)
    n = end_effector_row(m)
    for r in range(3):
        position[r] = world_point(w.p, w.R, n, w.d[n], r)
        for c in range(3):
            rotation[r, c] = rotated(w.R, n, w.Re[n, :, c], r)


@njit(cache=True, native=True)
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
        for r in range(3):
            J[r, j] = rotated(w.R, n, w.w_tip[n], r)
            J[3 + r, j] = rotated(w.R, n, w.v_tip[n], r)
        unit[j] = 0.0
