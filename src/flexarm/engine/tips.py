"""Compiled tip kinematics for the closed loop and post-processing: every link tip's position and
velocity (deflected or rigid) and the rigid chain's Jacobian, over the packed arrays (revolute
and prismatic joints, joint angles, a flexible base)."""

from __future__ import annotations

import numpy as np

from flexarm.jit import njit
from flexarm.engine.layout import (JOINT_ANGLE, JOINT_FIXED, JOINT_KIND, JOINT_PRISMATIC, JOINT_Q,
                                   JOINT_REVOLUTE, LENGTH, N_MODES, OFF_DPHI_TIP, OFF_PHI_TIP,
                                   OFF_S_TIP, Q0)


@njit(cache=True)
def link_tips(ilink, flink, modal, q, v, deflected, out):
    """Every link tip's position and velocity, out[i] = (x, y, x', y') (the last row is the end
    effector; a flexible base has no row; a segmented link's row is its last segment's tip);
    rigid kinematics (q_e = 0) if not deflected, when q and v may hold the joint coordinates
    only."""
    nb = ilink.shape[0]
    row = -1   # the link the body belongs to: a jointed body starts one, a fixed one continues
    px = 0.0; py = 0.0; vx = 0.0; vy = 0.0
    phi = 0.0; rate = 0.0
    for i in range(nb):
        n = ilink[i, N_MODES] if deflected else 0
        qo = ilink[i, Q0]
        jq = ilink[i, JOINT_Q]
        kind = ilink[i, JOINT_KIND]
        if kind == JOINT_PRISMATIC:
            d = q[jq]
            c = np.cos(phi); s_ = np.sin(phi)
            px += d * c; py += d * s_
            vx += v[jq] * c - d * rate * s_
            vy += v[jq] * s_ + d * rate * c
        phi += flink[i, JOINT_ANGLE]
        if kind == JOINT_REVOLUTE:
            phi += q[jq]
            rate += v[jq]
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
        if kind != JOINT_FIXED:
            row += 1
        if row >= 0 and (i == nb - 1 or ilink[i + 1, JOINT_KIND] != JOINT_FIXED):
            out[row, 0] = px; out[row, 1] = py
            out[row, 2] = vx; out[row, 3] = vy


@njit(cache=True)
def rigid_jacobian(ilink, flink, theta, J):
    """J_theta(theta, 0) (2, n) of the rigid chain: a revolute joint's column is k x (end - p_j),
    a prismatic joint's the unit vector of its slide."""
    nb = ilink.shape[0]
    # pass 1: the end point of the rigid chain
    ex = 0.0; ey = 0.0; phi = 0.0
    for i in range(nb):
        kind = ilink[i, JOINT_KIND]
        if kind == JOINT_PRISMATIC:
            ex += theta[ilink[i, JOINT_Q]] * np.cos(phi)
            ey += theta[ilink[i, JOINT_Q]] * np.sin(phi)
        phi += flink[i, JOINT_ANGLE] + (theta[ilink[i, JOINT_Q]] if kind == JOINT_REVOLUTE else 0.0)
        ex += flink[i, LENGTH] * np.cos(phi)
        ey += flink[i, LENGTH] * np.sin(phi)
    # pass 2: the columns
    px = 0.0; py = 0.0; phi = 0.0
    for i in range(nb):
        kind = ilink[i, JOINT_KIND]
        jq = ilink[i, JOINT_Q]
        if kind == JOINT_PRISMATIC:
            J[0, jq] = np.cos(phi)
            J[1, jq] = np.sin(phi)
            px += theta[jq] * np.cos(phi)
            py += theta[jq] * np.sin(phi)
        elif kind == JOINT_REVOLUTE:
            J[0, jq] = -(ey - py)
            J[1, jq] = ex - px
        phi += flink[i, JOINT_ANGLE] + (theta[jq] if kind == JOINT_REVOLUTE else 0.0)
        px += flink[i, LENGTH] * np.cos(phi)
        py += flink[i, LENGTH] * np.sin(phi)
