"""Forward dynamics in O(bodies) by the articulated-body recursion for the planar flexible chain
(docs/dynamics.md section 7b): every body's elastic coordinates and its joint are eliminated in
one backward sweep, the accelerations follow in one forward sweep. Reads the position pass and
the bias accelerations of :func:`flexarm.engine.rnea.rnea_forward` (a = 0) from ``work``.

    articulated_pass(ilink, flink, modal, glob, work, tau, out)   -> int status

Spatial vectors are planar: a motion ``(w'', a_x, a_y)`` (angular and linear acceleration of a
point), a force ``(n, f_x, f_y)`` (moment about that point and force); an inertia is symmetric
3 x 3, passed as its six entries ``(i00, i01, i02, i11, i12, i22)``.
"""

from __future__ import annotations

from flexarm.jit import njit
from flexarm.engine.cholesky import PIVOT_RTOL, back_substitute, cholesky_factor, forward_substitute
from flexarm.engine.layout import (COMPLETE_MOTOR, GEAR_RATIO, JOINT_FIXED, JOINT_KIND, JOINT_PRISMATIC,
                                   JOINT_Q, JOINT_REVOLUTE, MASS, N_MODES, OFF_ART_M, OFF_ART_YW,
                                   OFF_ART_YX, OFF_ART_YY, OFF_ART_Z, OFF_DPHI_TIP, OFF_G1Q,
                                   OFF_HQ, OFF_MEFF, OFF_P, OFF_PHI_TIP, OFF_SQ, OFF_WORK, Q0,
                                   ROTOR_INERTIA, TIP_INERTIA, TIP_MASS, W_ALDD, W_C, W_DJ, W_DX,
                                   W_DY, W_FX, W_FY, W_J, W_JD, W_MC, W_MS, W_N, W_PSIDD, W_S,
                                   W_SX, W_SY, W_TAX, W_TAY, W_UJ, W_UW, W_UX, W_UY, W_WDD)


@njit(cache=True, inline="always")
def rotate_inertia(c, s, I):
    """The inertia I in axes turned by the angle (cos c, sin s): ``R I R^T`` (pass -s for R^T I R)."""
    i00, i01, i02, i11, i12, i22 = I
    return (i00, c * i01 - s * i02, s * i01 + c * i02,
            c * c * i11 - 2.0 * c * s * i12 + s * s * i22,
            c * s * (i11 - i22) + (c * c - s * s) * i12,
            s * s * i11 + 2.0 * c * s * i12 + c * c * i22)


@njit(cache=True, inline="always")
def shift_inertia(rx, ry, I):
    """``X^T I X``: an inertia about the point p + r seen from p, where X (a_{p+r} = a_p +
    w'' k x r) carries motions from p to p + r."""
    i00, i01, i02, i11, i12, i22 = I
    w1 = -ry * i11 + rx * i12
    w2 = -ry * i12 + rx * i22
    w0 = -ry * i01 + rx * i02
    return (i00 + 2.0 * w0 - ry * w1 + rx * w2, i01 + w1, i02 + w2, i11, i12, i22)


@njit(cache=True, inline="always")
def _eliminate_elastic(ilink, flink, modal, work, i, tau, out, I, p):
    """Body i in its own frame: with the inertia I and bias p at its tip (local axes), eliminate
    its elastic coordinates. Stores ``Y = Mbar^-1 C`` and ``z = Mbar^-1 r`` for the forward
    sweep and returns (status, the articulated inertia and bias at its origin, local axes)."""
    n = ilink[i, N_MODES]
    qo = ilink[i, Q0]
    wo = ilink[i, OFF_WORK]
    oM, oMe = ilink[i, OFF_ART_M], ilink[i, OFF_MEFF]
    oYw, oYx, oYy, oZ = ilink[i, OFF_ART_YW], ilink[i, OFF_ART_YX], ilink[i, OFF_ART_YY], ilink[i, OFF_ART_Z]
    oP, oPt, oDt = ilink[i, OFF_P], ilink[i, OFF_PHI_TIP], ilink[i, OFF_DPHI_TIP]
    oSq, oG1q, oHq = ilink[i, OFF_SQ], ilink[i, OFF_G1Q], ilink[i, OFF_HQ]
    i00, i01, i02, i11, i12, i22 = I
    p0, p1, p2 = p
    dx, dy = work[wo + W_DX], work[wo + W_DY]
    # Mbar = Meff + Phi^T I Phi, C = M_er + Phi^T I X_tip, r = g_e - Q^0 - Phi^T p (local axes;
    # column j of Phi: the tip motion (dphi_tip_j, -(S_tip q)_j, phi_tip_j) of a unit q_j'')
    for j in range(n):
        fw, fx, fy = modal[oDt + j], -work[oSq + j], modal[oPt + j]
        hw = i00 * fw + i01 * fx + i02 * fy
        hx = i01 * fw + i11 * fx + i12 * fy
        hy = i02 * fw + i12 * fx + i22 * fy
        for k in range(j + 1):
            work[oM + j * n + k] = (work[oMe + j * n + k] + modal[oDt + k] * hw
                                    - work[oSq + k] * hx + modal[oPt + k] * hy)
        work[oYw + j] = work[oHq + j] + hw - dy * hx + dx * hy
        work[oYx + j] = -work[oG1q + j] + hx
        work[oYy + j] = modal[oP + j] + hy
        g = tau[qo + j] if qo + j < tau.size else 0.0
        work[oZ + j] = g - out[qo + j] - (fw * p0 + fx * p1 + fy * p2)
    status = cholesky_factor(work, oM, n)
    if status != 0:
        return status + qo, I, p
    # I^A = I_o - C^T Mbar^-1 C, p^A = b_o + C^T Mbar^-1 r, by W = L^-1 C and w = L^-1 r
    for o in (oYw, oYx, oYy, oZ):
        forward_substitute(work, oM, n, work, o, 1)
    c, s = work[wo + W_C], work[wo + W_S]
    m, sx, sy = flink[i, MASS], work[wo + W_SX], work[wo + W_SY]
    fxl = c * work[wo + W_FX] + s * work[wo + W_FY]
    fyl = -s * work[wo + W_FX] + c * work[wo + W_FY]
    a00, a01, a02, a11, a12, a22 = shift_inertia(dx, dy, I)
    a00 += work[wo + W_J]
    a01 -= sy
    a02 += sx
    a11 += m
    a22 += m
    b0 = work[wo + W_N] + p0 - dy * p1 + dx * p2
    b1 = fxl + p1
    b2 = fyl + p2
    for j in range(n):
        yw, yx, yy, z = work[oYw + j], work[oYx + j], work[oYy + j], work[oZ + j]
        a00 -= yw * yw
        a01 -= yw * yx
        a02 -= yw * yy
        a11 -= yx * yx
        a12 -= yx * yy
        a22 -= yy * yy
        b0 += yw * z
        b1 += yx * z
        b2 += yy * z
    for o in (oYw, oYx, oYy, oZ):
        back_substitute(work, oM, n, work, o, 1)
    return 0, (a00, a01, a02, a11, a12, a22), (b0, b1, b2)


@njit(cache=True, inline="always")
def _eliminate_joint(ilink, flink, work, i, complete, tau, rigid, I, p):
    """The joint of body i (world axes): with the articulated inertia I and bias p at the body's
    origin, eliminate the joint coordinate and its rotor. Stores U, D, u; returns (status, the
    inertia and bias the joint hands to the parent's tip, in world axes)."""
    wo = ilink[i, OFF_WORK]
    kind = ilink[i, JOINT_KIND]
    i00, i01, i02, i11, i12, i22 = I
    p0, p1, p2 = p
    rx = ry = 0.0
    if kind == JOINT_PRISMATIC:
        # the origin slides by d along the mounting frame's x axis e: S = (0, e)
        sw, sx, sy = 0.0, work[wo + W_MC], work[wo + W_MS]
        rx, ry = work[wo + W_JD] * sx, work[wo + W_JD] * sy
    elif kind == JOINT_REVOLUTE:
        sw, sx, sy = 1.0, 0.0, 0.0
    else:
        return 0, I, p
    jr, ratio = flink[i, ROTOR_INERTIA], flink[i, GEAR_RATIO]
    hw = i00 * sw + i01 * sx + i02 * sy
    hx = i01 * sw + i11 * sx + i12 * sy
    hy = i02 * sw + i12 * sx + i22 * sy
    rotor = ratio * ratio * jr
    D = sw * hw + sx * hx + sy * hy + rotor
    if not D > PIVOT_RTOL * (rigid + rotor):
        return 1 + ilink[i, JOINT_Q], I, p
    # the rotor turns with psi = (parent tip angle) + N q_j (complete): it adds J_r N to U
    Uw = hw - ry * hx + rx * hy + (jr * ratio if complete else 0.0)
    Ux, Uy = hx, hy
    psi_bias = work[wo + W_PSIDD]
    g = tau[ilink[i, JOINT_Q]] if ilink[i, JOINT_Q] < tau.size else 0.0
    u = g - (sw * p0 + sx * p1 + sy * p2) - ratio * jr * psi_bias
    work[wo + W_UW], work[wo + W_UX], work[wo + W_UY] = Uw, Ux, Uy
    work[wo + W_DJ], work[wo + W_UJ] = D, u
    a00, a01, a02, a11, a12, a22 = shift_inertia(rx, ry, I)
    b0 = p0 - ry * p1 + rx * p2
    if complete:
        a00 += jr
        b0 += jr * psi_bias
    k = u / D
    return 0, (a00 - Uw * Uw / D, a01 - Uw * Ux / D, a02 - Uw * Uy / D, a11 - Ux * Ux / D,
               a12 - Ux * Uy / D, a22 - Uy * Uy / D), (b0 + Uw * k, p1 + Ux * k, p2 + Uy * k)


@njit(cache=True)
def articulated_pass(ilink, flink, modal, glob, work, tau, out):
    """out <- the accelerations (nq,) under the generalised force ``[tau; 0]`` (tau of size n or
    nq), given :func:`position_pass` and ``rnea_forward(a=0)`` with gravity, K and D (whose own
    elastic forces are in out). Returns 0, or 1 + the index of the coordinate whose pivot failed."""
    nb = ilink.shape[0]
    complete = glob[COMPLETE_MOTOR] > 0.5
    # ---- backward: articulated inertias and biases, tip to root ----
    I = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    p = (0.0, 0.0, 0.0)
    for i in range(nb - 1, -1, -1):
        wo = ilink[i, OFF_WORK]
        c, s = work[wo + W_C], work[wo + W_S]
        mt, jt = flink[i, TIP_MASS], flink[i, TIP_INERTIA]
        # the tip bodies at the tip point, with their bias accelerations
        I = (I[0] + jt, I[1], I[2], I[3] + mt, I[4], I[5] + mt)
        p = (p[0] + jt * (work[wo + W_WDD] + work[wo + W_ALDD]), p[1] + mt * work[wo + W_TAX],
             p[2] + mt * work[wo + W_TAY])
        local = rotate_inertia(c, -s, I)
        status, I, p = _eliminate_elastic(ilink, flink, modal, work, i, tau, out, local,
                                          (p[0], c * p[1] + s * p[2], -s * p[1] + c * p[2]))
        if status != 0:
            return status
        rigid = _joint_rigid_inertia(ilink, flink, work, i, c, s)
        I = rotate_inertia(c, s, I)
        p = (p[0], c * p[1] - s * p[2], s * p[1] + c * p[2])
        status, I, p = _eliminate_joint(ilink, flink, work, i, complete, tau, rigid, I, p)
        if status != 0:
            return status
    # ---- forward: accelerations, root to tip (deviations from the bias accelerations) ----
    tw = tx = ty = 0.0
    for i in range(nb):
        tw, tx, ty = _accelerate_body(ilink, modal, work, i, out, tw, tx, ty)
    return 0


@njit(cache=True, inline="always")
def _joint_rigid_inertia(ilink, flink, work, i, c, s):
    """S^T I S of body i's joint for the body alone (rigid, its own mass and tip bodies): the
    scale against which the joint's articulated pivot counts as zero."""
    wo = ilink[i, OFF_WORK]
    mass = flink[i, MASS] + flink[i, TIP_MASS]
    if ilink[i, JOINT_KIND] == JOINT_PRISMATIC:
        return mass
    dx, dy = work[wo + W_DX], work[wo + W_DY]
    return work[wo + W_J] + flink[i, TIP_INERTIA] + flink[i, TIP_MASS] * (dx * dx + dy * dy)


@njit(cache=True, inline="always")
def _accelerate_body(ilink, modal, work, i, out, tw, tx, ty):
    """From the motion (tw, tx, ty) of the parent's tip (world): body i's joint and elastic
    accelerations into out; returns the motion of its own tip."""
    n = ilink[i, N_MODES]
    qo = ilink[i, Q0]
    wo = ilink[i, OFF_WORK]
    kind = ilink[i, JOINT_KIND]
    aw, ax, ay = tw, tx, ty
    if kind != JOINT_FIXED:
        acc = (work[wo + W_UJ] - work[wo + W_UW] * tw - work[wo + W_UX] * tx
               - work[wo + W_UY] * ty) / work[wo + W_DJ]
        out[ilink[i, JOINT_Q]] = acc
        if kind == JOINT_REVOLUTE:
            aw += acc
        else:
            mc, ms, d = work[wo + W_MC], work[wo + W_MS], work[wo + W_JD]
            ax += -d * ms * tw + acc * mc
            ay += d * mc * tw + acc * ms
    c, s = work[wo + W_C], work[wo + W_S]
    axl = c * ax + s * ay
    ayl = -s * ax + c * ay
    oYw, oYx, oYy, oZ = ilink[i, OFF_ART_YW], ilink[i, OFF_ART_YX], ilink[i, OFF_ART_YY], ilink[i, OFF_ART_Z]
    oPt, oDt, oSq = ilink[i, OFF_PHI_TIP], ilink[i, OFF_DPHI_TIP], ilink[i, OFF_SQ]
    bw = aw
    bx = axl - work[wo + W_DY] * aw
    by = ayl + work[wo + W_DX] * aw
    for j in range(n):
        e = work[oZ + j] - work[oYw + j] * aw - work[oYx + j] * axl - work[oYy + j] * ayl
        out[qo + j] = e
        bw += modal[oDt + j] * e
        bx -= work[oSq + j] * e
        by += modal[oPt + j] * e
    return bw, c * bx - s * by, s * bx + c * by
