"""Energy (docs/dynamics.md section 8): kinetic, elastic and gravitational, written independently
of the recursions (from the point velocities), generic in the number type (float64 or
complex128: complex-step derivatives in the tests).

    energy_kernel(ilink, flink, modal, glob, q, v, out)         -> None   (a fixed base)
    energy_pass(ilink, flink, modal, glob, base, q, v, out)     -> None   (a moving base)
"""

from __future__ import annotations

import numpy as np

from flexarm.jit import njit
from flexarm.engine.layout import (BASE_ANGLE, BASE_STATE_SIZE, BASE_VX, BASE_VY, BASE_W,
                                   BASE_X, BASE_Y, COMPLETE_MOTOR, FIRST_MOMENT, GEAR_RATIO, GRAVITY_X, GRAVITY_Y,
                                   JOINT_ANGLE, JOINT_KIND, JOINT_PRISMATIC, JOINT_Q,
                                   JOINT_REVOLUTE, LENGTH, MASS, N_MODES, OFF_DPHI_TIP, OFF_G1, OFF_G2, OFF_G3,
                                   OFF_G4, OFF_H, OFF_KEE, OFF_MEE, OFF_P, OFF_PHI_TIP, OFF_S_TIP,
                                   Q0, ROTOR_INERTIA, SECOND_MOMENT, TIP_INERTIA, TIP_MASS)


@njit(cache=True)
def energy_kernel(ilink, flink, modal, glob, q, v, out):
    """out[0..2] = kinetic, elastic, gravitational energy (gravitational = -sum m g . p_cm)."""
    energy_pass(ilink, flink, modal, glob, np.zeros(BASE_STATE_SIZE), q, v, out)


@njit(cache=True, native=True)
def energy_pass(ilink, flink, modal, glob, base, q, v, out):
    """:func:`energy_kernel` on a moving base: ``base`` (BASE_STATE_SIZE,) the base frame's
    pose and rates (layout slots BASE_*); the velocities are absolute (world), the chain starts
    at the base origin, its angles at the base angle (docs/dynamics.md section 13)."""
    nl = ilink.shape[0]
    complete = glob[COMPLETE_MOTOR] > 0.5
    gx = glob[GRAVITY_X]
    gy = glob[GRAVITY_Y]
    zero = q[0] * 0.0
    T = zero
    Ve = zero
    Vg = zero
    px = zero + base[BASE_X]
    py = zero + base[BASE_Y]
    vx = zero + base[BASE_VX]
    vy = zero + base[BASE_VY]
    phi0 = zero + base[BASE_ANGLE]   # phi_{i-1} + alpha_{i-1}
    w0 = zero + base[BASE_W]         # its rate
    for i in range(nl):
        n = ilink[i, N_MODES]
        qo = ilink[i, Q0]
        oP = ilink[i, OFF_P]
        oH = ilink[i, OFF_H]
        oPt = ilink[i, OFF_PHI_TIP]
        oDt = ilink[i, OFF_DPHI_TIP]
        oM = ilink[i, OFF_MEE]
        oK = ilink[i, OFF_KEE]
        oSt = ilink[i, OFF_S_TIP]
        oG1 = ilink[i, OFF_G1]
        oG2 = ilink[i, OFF_G2]
        oG3 = ilink[i, OFF_G3]
        oG4 = ilink[i, OFF_G4]
        l = flink[i, LENGTH]
        m = flink[i, MASS]
        kind = ilink[i, JOINT_KIND]
        jq = ilink[i, JOINT_Q]
        joint_rate = v[jq] if jq >= 0 else zero
        phi = phi0 + flink[i, JOINT_ANGLE]
        wd = w0
        if kind == JOINT_REVOLUTE:
            phi = phi + q[jq]
            wd = wd + joint_rate
        elif kind == JOINT_PRISMATIC:
            # the origin slides by d along the mounting frame's x axis (angle phi0, rate w0)
            cm = np.cos(phi0)
            sm = np.sin(phi0)
            d = q[jq]
            px = px + d * cm
            py = py + d * sm
            vx = vx + joint_rate * cm - d * w0 * sm
            vy = vy + joint_rate * sm + d * w0 * cm
        c = np.cos(phi)
        s = np.sin(phi)
        # link-frame quantities
        sx = zero + flink[i, FIRST_MOMENT]
        sy = zero
        sdx = zero
        sdy = zero
        J = zero + flink[i, SECOND_MOMENT]
        hq = zero         # int rho r x r_dot
        rdrd = zero       # int rho |r_dot|^2
        dx = zero + l
        dy = zero
        ddx = zero
        ddy = zero
        alpha = zero
        ald = zero
        for j in range(n):
            qj = q[qo + j]
            qdj = v[qo + j]
            sy += modal[oP + j] * qj
            sdy += modal[oP + j] * qdj
            hq += modal[oH + j] * qdj
            dy += modal[oPt + j] * qj
            ddy += modal[oPt + j] * qdj
            alpha += modal[oDt + j] * qj
            ald += modal[oDt + j] * qdj
            for k in range(n):
                qk = q[qo + k]
                qdk = v[qo + k]
                J += modal[oM + j * n + k] * qj * qk
                rdrd += modal[oM + j * n + k] * qdj * qdk
                Ve += 0.5 * modal[oK + j * n + k] * qj * qk
                sx -= 0.5 * modal[oG1 + j * n + k] * qj * qk
                sdx -= modal[oG1 + j * n + k] * qj * qdk
                J -= modal[oG2 + j * n + k] * qj * qk
                dx -= 0.5 * modal[oSt + j * n + k] * qj * qk
                ddx -= modal[oSt + j * n + k] * qj * qdk
                for mm in range(n):
                    g3 = modal[oG3 + (j * n + k) * n + mm]
                    # int rho u w_dot = -1/2 G3 q q qd ; -int rho w u_dot = G3 q qd q
                    hq += g3 * (q[qo + mm] * qj * qdk - 0.5 * qj * qk * v[qo + mm])
                    for ll in range(n):
                        g4 = modal[oG4 + ((j * n + k) * n + mm) * n + ll]
                        J += 0.25 * g4 * qj * qk * q[qo + mm] * q[qo + ll]
                        rdrd += g4 * qj * qdk * q[qo + mm] * v[qo + ll]
        # origin velocity in the link frame
        vxl = c * vx + s * vy
        vyl = -s * vx + c * vy
        T += 0.5 * (m * (vxl * vxl + vyl * vyl)
                    + 2.0 * (vxl * (-wd * sy + sdx) + vyl * (wd * sx + sdy))
                    + wd * wd * J + 2.0 * wd * hq + rdrd)
        Vg -= gx * (m * px + c * sx - s * sy) + gy * (m * py + s * sx + c * sy)
        # rotor of this link's joint
        Jr = flink[i, ROTOR_INERTIA]
        N = flink[i, GEAR_RATIO]
        if complete:
            psid = w0 + N * joint_rate
        else:
            psid = N * joint_rate
        T += 0.5 * Jr * psid * psid
        # tip point
        px = px + c * dx - s * dy
        py = py + s * dx + c * dy
        tvx = -wd * dy + ddx
        tvy = wd * dx + ddy
        vx = vx + c * tvx - s * tvy
        vy = vy + s * tvx + c * tvy
        mt = flink[i, TIP_MASS]
        T += 0.5 * mt * (vx * vx + vy * vy) + 0.5 * flink[i, TIP_INERTIA] * (wd + ald) * (wd + ald)
        Vg -= mt * (gx * px + gy * py)
        phi0 = phi + alpha
        w0 = wd + ald
    out[0] = T
    out[1] = Ve
    out[2] = Vg


energy_inlined = njit(inline="always")(getattr(energy_pass, "py_func", energy_pass))
""":func:`energy_pass` for a compiled caller to inline (the rows of the closed loop's
post-processing: a compiled unit less on a first run)."""
