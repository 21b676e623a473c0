"""Compiled tip kinematics for the closed loop and post-processing: every link tip's position and
velocity (deflected or rigid), the end effector from a position pass already in ``work``, and
the rigid chain's end effector with its Jacobian in one pass, over the packed arrays (revolute
and prismatic joints, joint angles, a flexible base)."""

from __future__ import annotations

import numpy as np

from flexarm.jit import njit
from flexarm.engine.layout import (BASE_ANGLE, BASE_STATE, JOINT_ANGLE, JOINT_FIXED, JOINT_KIND,
                                   JOINT_PRISMATIC, JOINT_Q, JOINT_REVOLUTE, LENGTH, N_MODES,
                                   OFF_DPHI_TIP, OFF_PHI_TIP, OFF_S_TIP, OFF_SQ, OFF_WORK, Q0, W_C,
                                   W_DX, W_DY, W_JD, W_MC, W_MS, W_S)


@njit(cache=True, inline="always")
def _along_tip_vector(c, s_, dx, dy, ddx, ddy, rate, px, py, vx, vy):
    """A chain point (px, py) and its velocity (vx, vy) carried along a link's tip vector
    (dx, dy) and its rate (ddx, ddy) in the link frame, the frame at angle (cos, sin) = (c, s_)
    turning at ``rate``."""
    rx = c * dx - s_ * dy
    ry = s_ * dx + c * dy
    return (px + rx, py + ry, vx + (-rate * ry + c * ddx - s_ * ddy),
            vy + (rate * rx + s_ * ddx + c * ddy))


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
        px, py, vx, vy = _along_tip_vector(np.cos(phi), np.sin(phi), dx, dy, ddx, ddy, rate,
                                           px, py, vx, vy)
        phi += alpha
        rate += alpha_rate
        if kind != JOINT_FIXED:
            row += 1
        if row >= 0 and (i == nb - 1 or ilink[i + 1, JOINT_KIND] != JOINT_FIXED):
            out[row, 0] = px; out[row, 1] = py
            out[row, 2] = vx; out[row, 3] = vy


@njit(cache=True)
def end_effector_from_positions(ilink, flink, modal, work, v, out):
    """The end effector's position and velocity out (4,) = (x, y, x', y') in the base frame, from
    the position pass at q already in work (:func:`flexarm.engine.positions.position_pass`):
    the sums of :func:`link_tips` (deflected) on the link angles and tip vectors the pass left,
    without recomputing them. A rigid model's work gives its rigid end effector."""
    px = 0.0; py = 0.0; vx = 0.0; vy = 0.0
    rate = 0.0
    for i in range(ilink.shape[0]):
        n = ilink[i, N_MODES]
        qo = ilink[i, Q0]
        jq = ilink[i, JOINT_Q]
        wo = ilink[i, OFF_WORK]
        kind = ilink[i, JOINT_KIND]
        if kind == JOINT_PRISMATIC:
            d = work[wo + W_JD]
            c = work[wo + W_MC]; s_ = work[wo + W_MS]
            px += d * c; py += d * s_
            vx += v[jq] * c - d * rate * s_
            vy += v[jq] * s_ + d * rate * c
        elif kind == JOINT_REVOLUTE:
            rate += v[jq]
        # the tip vector's rate in the link frame: (-(S q).q', phi_tip.q'); S_tip is symmetric
        ddx = 0.0; ddy = 0.0; alpha_rate = 0.0
        o_tip = ilink[i, OFF_PHI_TIP]
        o_slope = ilink[i, OFF_DPHI_TIP]
        o_sq = ilink[i, OFF_SQ]
        for j in range(n):
            ddx -= work[o_sq + j] * v[qo + j]
            ddy += modal[o_tip + j] * v[qo + j]
            alpha_rate += modal[o_slope + j] * v[qo + j]
        px, py, vx, vy = _along_tip_vector(work[wo + W_C], work[wo + W_S], work[wo + W_DX],
                                           work[wo + W_DY], ddx, ddy, rate, px, py, vx, vy)
        rate += alpha_rate
    out[0] = px; out[1] = py; out[2] = vx; out[3] = vy
    base = work[BASE_STATE + BASE_ANGLE]
    if base != 0.0:   # the pass's angles are the world's: turn back into the base frame
        c = np.cos(base); s_ = np.sin(base)
        for at in (0, 2):
            x, y = out[at], out[at + 1]
            out[at] = c * x + s_ * y
            out[at + 1] = -s_ * x + c * y


@njit(cache=True)
def rigid_tip_and_jacobian(ilink, flink, theta, rate, J, out):
    """The rigid chain's (q_e = 0) end effector out (4,) = (x, y, x', y') and its Jacobian
    J_theta(theta, 0) (2, n), one sine and cosine per body: a revolute joint's column is
    k x (end - p_j), a prismatic joint's the unit vector of its slide; the velocity is
    J theta'. theta and rate may hold the joint coordinates only."""
    nb = ilink.shape[0]
    px = 0.0; py = 0.0; phi = 0.0
    for i in range(nb):
        kind = ilink[i, JOINT_KIND]
        jq = ilink[i, JOINT_Q]
        if kind == JOINT_PRISMATIC:
            J[0, jq] = np.cos(phi)
            J[1, jq] = np.sin(phi)
            px += theta[jq] * J[0, jq]
            py += theta[jq] * J[1, jq]
        elif kind == JOINT_REVOLUTE:
            J[0, jq] = py          # the joint's position p_j, until the end is known
            J[1, jq] = px
        phi += flink[i, JOINT_ANGLE] + (theta[jq] if kind == JOINT_REVOLUTE else 0.0)
        px += flink[i, LENGTH] * np.cos(phi)
        py += flink[i, LENGTH] * np.sin(phi)
    vx = 0.0; vy = 0.0
    for i in range(nb):
        kind = ilink[i, JOINT_KIND]
        jq = ilink[i, JOINT_Q]
        if kind == JOINT_REVOLUTE:
            J[0, jq] = -(py - J[0, jq])
            J[1, jq] = px - J[1, jq]
        if kind != JOINT_FIXED:
            vx += J[0, jq] * rate[jq]
            vy += J[1, jq] * rate[jq]
    out[0] = px; out[1] = py; out[2] = vx; out[3] = vy


@njit(cache=True)
def rigid_jacobian(ilink, flink, theta, J):
    """J_theta(theta, 0) (2, n) of the rigid chain alone (:func:`rigid_tip_and_jacobian`)."""
    rigid_tip_and_jacobian(ilink, flink, theta, theta, J, np.empty(4))
