"""Compiled tip kinematics for the closed loop and post-processing: every link tip's position and
velocity (deflected or rigid) and the rigid chain's Jacobian, over the packed arrays."""

from __future__ import annotations

import numpy as np

from flexarm.jit import njit
from flexarm.engine.layout import LENGTH, N_MODES, OFF_DPHI_TIP, OFF_PHI_TIP, OFF_S_TIP, Q0


@njit(cache=True)
def link_tips(ilink, flink, modal, q, v, deflected, out):
    """Every link tip's position and velocity, out[i] = (x, y, x', y') (the last row is the end
    effector); rigid kinematics (q_e = 0) if not deflected."""
    nl = ilink.shape[0]
    px = 0.0; py = 0.0; vx = 0.0; vy = 0.0
    phi = 0.0; rate = 0.0
    for i in range(nl):
        n = ilink[i, N_MODES] if deflected else 0
        qo = ilink[i, Q0]
        phi += q[i]
        rate += v[i]
        dx = flink[i, LENGTH]; dy = 0.0; ddx = 0.0; ddy = 0.0
        alpha = 0.0; alpha_rate = 0.0
        o_tip = ilink[i, OFF_PHI_TIP]
        o_slope = ilink[i, OFF_DPHI_TIP]
        o_st = ilink[i, OFF_S_TIP]
        for j in range(n):
            dy += modal[o_tip + j] * q[qo + j]
            ddy += modal[o_tip + j] * v[qo + j]
            alpha += modal[o_slope + j] * q[qo + j]
            alpha_rate += modal[o_slope + j] * v[qo + j]
            for k in range(n):
                s = modal[o_st + j * n + k]
                dx -= 0.5 * s * q[qo + j] * q[qo + k]
                ddx -= s * q[qo + j] * v[qo + k]
        c = np.cos(phi); s_ = np.sin(phi)
        rx = c * dx - s_ * dy
        ry = s_ * dx + c * dy
        px += rx; py += ry
        vx += -rate * ry + c * ddx - s_ * ddy
        vy += rate * rx + s_ * ddx + c * ddy
        phi += alpha
        rate += alpha_rate
        out[i, 0] = px; out[i, 1] = py; out[i, 2] = vx; out[i, 3] = vy


@njit(cache=True)
def rigid_jacobian(flink, theta, J):
    """J_theta(theta, 0) (2, n) of the rigid planar chain."""
    n = theta.size
    phi = 0.0
    for j in range(n):
        J[0, j] = 0.0; J[1, j] = 0.0
    for i in range(n):
        phi += theta[i]
        lx = -flink[i, LENGTH] * np.sin(phi)
        ly = flink[i, LENGTH] * np.cos(phi)
        for j in range(i + 1):
            J[0, j] += lx
            J[1, j] += ly
