"""Recursive Newton-Euler inverse dynamics (docs/dynamics.md sections 4-6), compiled over the
packed arrays of :mod:`flexarm.engine.layout`; allocates nothing (the caller passes ``work``).

    rnea_kernel(ilink, flink, modal, glob, work, q, v, a, gravity, out)   -> None
    bias_kernel(ilink, flink, modal, glob, work, q, v, out)               -> None
"""

from __future__ import annotations


from flexarm.jit import njit
from flexarm.engine.positions import position_pass
from flexarm.engine.layout import (BASE_AX, BASE_AY, BASE_STATE, BASE_W, BASE_WD, ROOT_FX,
                                   ROOT_FY, ROOT_NZ, COMPLETE_MOTOR, GEAR_RATIO, GRAVITY_X, GRAVITY_Y, JOINT_KIND,
                                   JOINT_PRISMATIC, JOINT_Q, JOINT_REVOLUTE, MASS, W_JD, W_MC, W_MS,
                                   N_MODES, N_RANK, OFF_BQ, OFF_DAMPING, OFF_DPHI_TIP, OFF_G1,
                                   OFF_G1Q, OFF_HQ, OFF_JG, OFF_KEE, OFF_MEFF, OFF_QG, OFF_SB,
                                   OFF_SU, OFF_UQ,
                                   OFF_P, OFF_PHI_TIP, OFF_SQ, OFF_S_TIP, OFF_WORK, Q0,
                                   ROTOR_INERTIA, STIFFENING, TIP_INERTIA, TIP_MASS, W_ALD,
                                   W_ALDD, W_AX, W_AY, W_C, W_DX, W_DY, W_FX, W_FY, W_J, W_N,
                                   W_PSIDD, W_S, W_SX, W_SY, W_TAX, W_TAY, W_WD, W_WDD)


@njit(cache=True, inline="always")
def backward_step(ilink, flink, modal, work, i, complete, fx, fy, nz, target, at, stride):
    """One link of the backward recursion (docs/dynamics.md section 6), shared by inverse
    dynamics and the mass matrix (Pinocchio's RneaBackwardStep).

    ``(fx, fy, nz)``: the world force and moment that the links outboard of link i's tip exert
    on it. Link i's tip bodies (and the next joint's rotor) are added, the generalised forces of
    link i's elastic coordinates are added into ``target[at + j * stride]``, and the loads are
    carried to the link's root (for a prismatic joint, on to its mounting point). Returns
    (fx, fy, nz) there and the joint's generalised force (torque, or force along a slide).
    """
    n = ilink[i, N_MODES]
    wo = ilink[i, OFF_WORK]
    oPt = ilink[i, OFF_PHI_TIP]
    oDt = ilink[i, OFF_DPHI_TIP]
    oSq = ilink[i, OFF_SQ]
    c = work[wo + W_C]
    s = work[wo + W_S]
    mt = flink[i, TIP_MASS]
    fx += mt * work[wo + W_TAX]
    fy += mt * work[wo + W_TAY]
    nz += flink[i, TIP_INERTIA] * (work[wo + W_WDD] + work[wo + W_ALDD])
    if complete and i + 1 < ilink.shape[0]:
        nz += flink[i + 1, ROTOR_INERTIA] * work[ilink[i + 1, OFF_WORK] + W_PSIDD]
    flx = c * fx + s * fy
    fly = -s * fx + c * fy
    for j in range(n):
        target[at + j * stride] += -work[oSq + j] * flx + modal[oPt + j] * fly + modal[oDt + j] * nz
    nz += work[wo + W_DX] * fly - work[wo + W_DY] * flx + work[wo + W_N]
    fx += work[wo + W_FX]
    fy += work[wo + W_FY]
    rotor = flink[i, GEAR_RATIO] * flink[i, ROTOR_INERTIA] * work[wo + W_PSIDD]
    if ilink[i, JOINT_KIND] == JOINT_PRISMATIC:
        # the force along the slide; the moment is carried to the mounting point, d_i back
        mc = work[wo + W_MC]
        ms = work[wo + W_MS]
        torque = mc * fx + ms * fy + rotor
        nz += work[wo + W_JD] * (mc * fy - ms * fx)
    else:
        torque = nz + rotor
    return fx, fy, nz, torque


@njit(cache=True, inline="always")
def stiffening_rates(ilink, modal, work, i, v, wd):
    """The velocity terms of the stiffening integrals of body i (docs/dynamics.md sections 3, 5),
    by the factors, O(R n^2): into work[OFF_QG + j] the elastic rows
    ``2 wd ((E - E^T) qd)_j + G4[j,k,l,m] q_k qd_l qd_m = sum_r a_r[j] (2 wd B_r.qd + qd.U_r.qd)
    - 2 wd B_r[j] (a_r.qd)``; returns the moment term ``qd.G3q.qd = sum_r b_r qd.U_r.qd``."""
    n = ilink[i, N_MODES]
    qo = ilink[i, Q0]
    oU = ilink[i, OFF_SU]
    oB = ilink[i, OFF_SB]
    oUq = ilink[i, OFF_UQ]
    oBq = ilink[i, OFF_BQ]
    oQg = ilink[i, OFF_QG]
    for j in range(n):
        work[oQg + j] = 0.0
    moment = 0.0
    for r in range(ilink[i, N_RANK]):
        ar = oUq + r * n
        br = oB + r * n
        vUv = 0.0
        bv = 0.0
        av = 0.0
        for j in range(n):
            t = 0.0
            for k in range(n):
                t += modal[oU + (r * n + j) * n + k] * v[qo + k]
            vj = v[qo + j]
            vUv += t * vj
            bv += modal[br + j] * vj
            av += work[ar + j] * vj
        moment += work[oBq + r] * vUv
        along = 2.0 * wd * bv + vUv
        across = 2.0 * wd * av
        for j in range(n):
            work[oQg + j] += work[ar + j] * along - modal[br + j] * across
    return moment


@njit(cache=True)
def rnea_forward(ilink, flink, modal, glob, work, q, v, a, use_a, a0x, a0y, with_kd, out):
    """The forward recursion (docs/dynamics.md sections 4-5): every body's accelerations and its
    own inertial loads into work (W_WDD, W_AX, W_TAX, W_FX, W_N, W_PSIDD, ...), the link's own
    elastic generalised forces (+ K q + D v if with_kd) into out[Q0 + j].

    ``use_a`` reaches it as a constant (a compiled recursion for each value): False, the bias of
    forward dynamics, drops the acceleration terms, which a run-time flag would keep (forward
    dynamics 1.15 -> 1.76 us on the Damaren arm)."""
    nl = ilink.shape[0]
    stiff = glob[STIFFENING] > 0.5
    complete = glob[COMPLETE_MOTOR] > 0.5
    # ---------------- forward: kinematics and each link's own inertial loads ----------------
    ax = a0x
    ay = a0y
    wd_prev = work[BASE_STATE + BASE_W]    # phi_{i-1}' + alpha_{i-1}': the base frame's first
    wdd_prev = work[BASE_STATE + BASE_WD]  # phi_{i-1}'' + alpha_{i-1}''
    for i in range(nl):
        n = ilink[i, N_MODES]
        qo = ilink[i, Q0]
        wo = ilink[i, OFF_WORK]
        oP = ilink[i, OFF_P]
        oPt = ilink[i, OFF_PHI_TIP]
        oDt = ilink[i, OFF_DPHI_TIP]
        oD = ilink[i, OFF_DAMPING]
        oK = ilink[i, OFF_KEE]
        oSt = ilink[i, OFF_S_TIP]
        oG1 = ilink[i, OFF_G1]
        oSq = ilink[i, OFF_SQ]
        oG1q = ilink[i, OFF_G1Q]
        oHq = ilink[i, OFF_HQ]
        oJg = ilink[i, OFF_JG]
        oMe = ilink[i, OFF_MEFF]
        oQg = ilink[i, OFF_QG]
        m = flink[i, MASS]
        c = work[wo + W_C]
        s = work[wo + W_S]
        dx = work[wo + W_DX]
        dy = work[wo + W_DY]
        sx = work[wo + W_SX]
        sy = work[wo + W_SY]
        J = work[wo + W_J]

        kind = ilink[i, JOINT_KIND]
        jq = ilink[i, JOINT_Q]
        thd = v[jq] if jq >= 0 else 0.0
        thdd = a[jq] if use_a and jq >= 0 else 0.0
        if kind == JOINT_REVOLUTE:
            wd = wd_prev + thd
            wdd = wdd_prev + thdd
        else:
            wd = wd_prev
            wdd = wdd_prev
            if kind == JOINT_PRISMATIC:
                # origin p_i = p_tip + d e: a_i = a_tip + (d'' - d w^2) e + (2 d' w + d w') k x e
                d = work[wo + W_JD]
                along = thdd - d * wd_prev * wd_prev
                across = 2.0 * thd * wd_prev + d * wdd_prev
                mc = work[wo + W_MC]
                ms = work[wo + W_MS]
                ax += along * mc - across * ms
                ay += along * ms + across * mc
        work[wo + W_WD] = wd
        work[wo + W_WDD] = wdd
        work[wo + W_AX] = ax
        work[wo + W_AY] = ay
        if complete:
            work[wo + W_PSIDD] = wdd_prev + flink[i, GEAR_RATIO] * thdd
        else:
            work[wo + W_PSIDD] = flink[i, GEAR_RATIO] * thdd
        axl = c * ax + s * ay
        ayl = -s * ax + c * ay

        sdx = 0.0
        sdy = 0.0
        sddx = 0.0
        sddy = 0.0
        ddx = 0.0
        ddy = 0.0
        dddx = 0.0
        dddy = 0.0
        ald = 0.0
        aldd = 0.0
        Jd = 0.0
        rxr = 0.0
        for j in range(n):
            qdj = v[qo + j]
            qddj = a[qo + j] if use_a else 0.0
            sdy += modal[oP + j] * qdj
            sddy += modal[oP + j] * qddj
            ddy += modal[oPt + j] * qdj
            dddy += modal[oPt + j] * qddj
            ald += modal[oDt + j] * qdj
            aldd += modal[oDt + j] * qddj
            Jd += work[oJg + j] * qdj
            rxr += work[oHq + j] * qddj
            if stiff:
                g1q = work[oG1q + j]
                sq = work[oSq + j]
                sdx -= g1q * qdj
                sddx -= g1q * qddj
                ddx -= sq * qdj
                dddx -= sq * qddj
                t1 = 0.0
                t2 = 0.0
                for k in range(n):
                    qdk = v[qo + k]
                    t1 += modal[oG1 + j * n + k] * qdk
                    t2 += modal[oSt + j * n + k] * qdk
                sddx -= qdj * t1
                dddx -= qdj * t2
        if stiff:
            rxr += stiffening_rates(ilink, modal, work, i, v, wd)
        Jd *= 2.0
        wd2 = wd * wd
        Fx = m * axl - wdd * sy - wd2 * sx - 2.0 * wd * sdy + sddx
        Fy = m * ayl + wdd * sx - wd2 * sy + 2.0 * wd * sdx + sddy
        work[wo + W_FX] = c * Fx - s * Fy
        work[wo + W_FY] = s * Fx + c * Fy
        work[wo + W_N] = sx * ayl - sy * axl + wdd * J + wd * Jd + rxr
        # elastic rows, the link's own part
        for j in range(n):
            Q = modal[oP + j] * ayl + wdd * work[oHq + j] - wd2 * work[oJg + j]
            mq = 0.0
            for k in range(n):
                qddk = a[qo + k] if use_a else 0.0
                mq += work[oMe + j * n + k] * qddk
            Q += mq
            if stiff:
                Q += work[oQg + j] - axl * work[oG1q + j]
            if with_kd:
                kq = 0.0
                for k in range(n):
                    kq += modal[oK + j * n + k] * q[qo + k]
                Q += kq + modal[oD + j] * v[qo + j]
            out[qo + j] = Q
        # tip acceleration (world)
        tx = -wdd * dy - wd2 * dx - 2.0 * wd * ddy + dddx
        ty = wdd * dx - wd2 * dy + 2.0 * wd * ddx + dddy
        ax = ax + c * tx - s * ty
        ay = ay + s * tx + c * ty
        work[wo + W_TAX] = ax
        work[wo + W_TAY] = ay
        work[wo + W_ALD] = ald
        work[wo + W_ALDD] = aldd
        wd_prev = wd + ald
        wdd_prev = wdd + aldd


@njit(cache=True)
def rnea_pass(ilink, flink, modal, glob, work, q, v, a, use_a, a0x, a0y, with_kd, out):
    """The forward recursion, then the backward one: out <- the generalised forces."""
    rnea_forward(ilink, flink, modal, glob, work, q, v, a, use_a, a0x, a0y, with_kd, out)
    complete = glob[COMPLETE_MOTOR] > 0.5
    nl = ilink.shape[0]
    fx = 0.0
    fy = 0.0
    nz = 0.0
    for i in range(nl - 1, -1, -1):
        fx, fy, nz, torque = backward_step(ilink, flink, modal, work, i, complete, fx, fy, nz,
                                           out, ilink[i, Q0], 1)
        if ilink[i, JOINT_Q] >= 0:
            out[ilink[i, JOINT_Q]] = torque
    # the wrench of the base on the arm, with the inertia of the rotor the base carries
    if complete:
        nz += flink[0, ROTOR_INERTIA] * work[ilink[0, OFF_WORK] + W_PSIDD]
    work[BASE_STATE + ROOT_FX] = fx
    work[BASE_STATE + ROOT_FY] = fy
    work[BASE_STATE + ROOT_NZ] = nz


@njit(cache=True, inline="always")
def root_acceleration(glob, work, gravity):
    """The acceleration the recursion starts from (world): the base frame's linear
    acceleration, minus gravity when ``gravity`` (docs/dynamics.md sections 4 and 13)."""
    gx = glob[GRAVITY_X] if gravity else 0.0
    gy = glob[GRAVITY_Y] if gravity else 0.0
    return work[BASE_STATE + BASE_AX] - gx, work[BASE_STATE + BASE_AY] - gy


@njit(cache=True, native=True)
def rnea_kernel(ilink, flink, modal, glob, work, q, v, a, gravity, out):
    """Inverse dynamics: out = M(q) a + c(q, v) + K q + D v [+ gravity]; tau = out[:n]; with the
    base state at the head of work (its inertial terms are there with or without gravity) and
    the base's wrench on the arm left in its ROOT_* slots."""
    a0x, a0y = root_acceleration(glob, work, gravity)
    position_pass(ilink, flink, modal, glob, q, work)
    rnea_pass(ilink, flink, modal, glob, work, q, v, a, True, a0x, a0y, True, out)


rnea_inlined = njit(inline="always")(getattr(rnea_kernel, "py_func", rnea_kernel))
""":func:`rnea_kernel` for a compiled caller to inline (the closed loop: a compiled unit less on
a first run); unlike rnea_kernel it cannot be called with ``*args``. (``py_func``: the plain
function; under NUMBA_DISABLE_JIT njit returns that function itself.)"""


@njit(cache=True, native=True)
def bias_kernel(ilink, flink, modal, glob, work, q, v, out):
    """out = rnea(q, v, 0) with gravity: Coriolis/centrifugal + K q + D v + gravity."""
    a0x, a0y = root_acceleration(glob, work, True)
    position_pass(ilink, flink, modal, glob, q, work)
    rnea_pass(ilink, flink, modal, glob, work, q, v, v, False, a0x, a0y, True, out)
