"""Spatial forward dynamics in O(n): an articulated-body recursion over flexible links with
geared rotors (docs/spatial.md section 6).

Backward, from the last link: the tip's articulated inertia ``I_tip`` and bias ``p_tip`` (tip
bodies, plus each child link's ``IA, pA`` with its joint and rotor eliminated:
``u = IA s + N J_r s``, ``D = s.IA s + N^2 J_r``, ``IA + J_r s s^T - u u^T / D``), then the link's
own elastic coordinates eliminated: ``E = M_ee + T_eta^T I_tip T_eta``, ``G = M_er + T_eta^T
I_tip T_A``, ``IA = M_rr + T_A^T I_tip T_A - G^T E^-1 G``. Forward: ``theta''`` from the joint
row, the frame acceleration, ``q_e'' = -E^-1 (G A + h)``, the tip acceleration.
"""

from __future__ import annotations

import numpy as np

from flexarm.engine import spatial_layout as L
from flexarm.engine.spatial_passes import position_pass, velocity_pass
from flexarm.engine.spatial_rnea import (add_joint_motion, frame_acceleration, joint_component,
                                         tip_acceleration)
from flexarm.jit import njit

__all__ = ["spatial_forward_dynamics_kernel"]

# rows of SpatialWork.vec6 here: the tip's bias b_tip (then the parent's acceleration), a child's
# articulated bias pa (then a joint's bias); after spatial_rnea's rows
_BT, _PA = 4, 5


@njit(cache=True, inline="always")
def _joint_bias(w, c, out):
    """``out = IA c_joint + pA`` of link c."""
    for r in range(6):
        total = w.pA[c, r]
        for k in range(6):
            total += w.IA[c, r, k] * w.c_joint[c, k]
        out[r] = total


@njit(cache=True, inline="always")
def _add_child(m, w, i, c, tau, complete, Ia, pa, tmp):
    """Add link c (joint and rotor eliminated; for the base's child u = 0 and D = 1, so it passes
    on whole) to the articulated tip of row i. Ia (2, 6, 6) scratch."""
    J, D = m.rotor_inertia[c], w.dj[c]
    _joint_bias(w, c, pa)
    coef = (tau[m.ints[c, L.Q_JOINT]] - joint_component(m, c, pa)) / D
    for r in range(6):
        pa[r] += w.u[c, r] * coef
        for k in range(6):
            Ia[0, r, k] = w.IA[c, r, k] - w.u[c, r] * w.u[c, k] / D
    if complete:
        for r in range(3):
            pa[r] += w.gyro[c, r]
            for k in range(3):
                Ia[0, r, k] += J * m.rotor_axis[c, r] * m.rotor_axis[c, k]
    _carry_to_mount(w, c, Ia, pa, tmp)
    # I_tip += X Ia X^T, p_tip += X pa with X = diag(C, C)
    C = w.C
    for r in range(3):
        for k in range(6):
            tmp[r, k] = C[c, r, 0] * Ia[0, 0, k] + C[c, r, 1] * Ia[0, 1, k] + C[c, r, 2] * Ia[0, 2, k]
            tmp[3 + r, k] = C[c, r, 0] * Ia[0, 3, k] + C[c, r, 1] * Ia[0, 4, k] + C[c, r, 2] * Ia[0, 5, k]
    for r in range(6):
        for b in range(2):
            for k in range(3):
                w.I_tip[i, r, 3 * b + k] += (tmp[r, 3 * b] * C[c, k, 0] + tmp[r, 3 * b + 1] * C[c, k, 1]
                                             + tmp[r, 3 * b + 2] * C[c, k, 2])
    for b in range(2):
        for r in range(3):
            w.p_tip[i, 3 * b + r] += (C[c, r, 0] * pa[3 * b] + C[c, r, 1] * pa[3 * b + 1]
                                      + C[c, r, 2] * pa[3 * b + 2])


@njit(cache=True, inline="always")
def _carry_to_mount(w, c, Ia, pa, tmp):
    """Move link c's articulated inertia ``Ia[0]`` and bias ``pa`` from its origin to its
    prismatic joint's mounting point, ``o = n d`` behind it: ``T^T Ia T`` (T = [[I, 0], [-[o]x,
    I]]) and the moment ``+ o x f`` (o = 0 on other joints: done anyway, branch-free)."""
    o0, o1, o2 = w.offset[c, 0], w.offset[c, 1], w.offset[c, 2]
    for r in range(6):
        for k in range(6):
            Ia[1, r, k] = 0.0
    _shift_add(Ia, 0, o0, o1, o2, Ia, 1, tmp)
    for r in range(6):
        for k in range(6):
            Ia[0, r, k] = Ia[1, r, k]
    f0, f1, f2 = pa[3], pa[4], pa[5]
    pa[0] += o1 * f2 - o2 * f1
    pa[1] += o2 * f0 - o0 * f2
    pa[2] += o0 * f1 - o1 * f0


@njit(cache=True, inline="always")
def _cholesky(A, i, n):
    """In place lower Cholesky factor of A[i, :n, :n]; False when a pivot is not positive."""
    for j in range(n):
        s = A[i, j, j]
        for k in range(j):
            s -= A[i, j, k] * A[i, j, k]
        if not s > 0.0:
            return False
        A[i, j, j] = np.sqrt(s)
        for r in range(j + 1, n):
            t = A[i, r, j]
            for k in range(j):
                t -= A[i, r, k] * A[i, j, k]
            A[i, r, j] = t / A[i, j, j]
    return True


@njit(cache=True, inline="always")
def _solve_columns(Lf, i, n, B):
    """``B[i, :n, :] <- A^-1 B[i, :n, :]`` with A = Lf[i] Lf[i]^T (lower Cholesky factor)."""
    for c in range(B.shape[2]):
        for r in range(n):
            t = B[i, r, c]
            for k in range(r):
                t -= Lf[i, r, k] * B[i, k, c]
            B[i, r, c] = t / Lf[i, r, r]
        for r in range(n - 1, -1, -1):
            t = B[i, r, c]
            for k in range(r + 1, n):
                t -= Lf[i, k, r] * B[i, k, c]
            B[i, r, c] = t / Lf[i, r, r]


@njit(cache=True, inline="always")
def _shift_add(It, i, d0, d1, d2, IA, j, sc):
    """``IA[j] += T^T It[i] T``: a 6x6 inertia about a point moved to one ``d`` behind it, with
    ``T = [[I, 0], [D, I]]``, ``D = -[d]x``: ``A + B D + D^T (B^T + C D)``, ``B + D^T C``, ``C``
    (sc: (6, 6) scratch, D in its first three rows, B^T + C D in the next three)."""
    sc[0, 0], sc[0, 1], sc[0, 2] = 0.0, d2, -d1
    sc[1, 0], sc[1, 1], sc[1, 2] = -d2, 0.0, d0
    sc[2, 0], sc[2, 1], sc[2, 2] = d1, -d0, 0.0
    for r in range(3):
        for c in range(3):
            total = It[i, 3 + r, c]
            for k in range(3):
                total += It[i, 3 + r, 3 + k] * sc[k, c]
            sc[3 + r, c] = total                          # B^T + C D
    for r in range(3):
        for c in range(3):
            top, right = It[i, r, c], It[i, r, 3 + c]
            for k in range(3):
                top += It[i, r, 3 + k] * sc[k, c] + sc[k, r] * sc[3 + k, c]
                right += sc[k, r] * It[i, 3 + k, 3 + c]
            IA[j, r, c] += top
            IA[j, r, 3 + c] += right
            IA[j, 3 + r, c] += sc[3 + r, c]
            IA[j, 3 + r, 3 + c] += It[i, 3 + r, 3 + c]


@njit(cache=True, inline="always")
def _eliminate_elastic(m, w, i, q, v, tau, full):
    """Eliminate link i's elastic rows from its IA, pA (E, G, h of section 6); False when E is
    not positive definite. ``EG[i] = E^-1 [G | h]``."""
    ne, q0 = m.ints[i, L.NE], m.ints[i, L.Q0]
    Mb, Tr, Tp, d0, d1, d2 = w.body, w.T_rot, w.T_pos, w.d[i, 0], w.d[i, 1], w.d[i, 2]
    ItTe, bt, EG = w.ItTe, w.vec6[_BT], w.EG
    for j in range(ne):
        # G = M_er + (It T_eta)^T T_A, h = bias_e + K q + D v - tau_e + T_eta^T b_tip
        EG[i, j, 0] = ItTe[0, j] + d1 * ItTe[5, j] - d2 * ItTe[4, j]
        EG[i, j, 1] = ItTe[1, j] + d2 * ItTe[3, j] - d0 * ItTe[5, j]
        EG[i, j, 2] = ItTe[2, j] + d0 * ItTe[4, j] - d1 * ItTe[3, j]
        EG[i, j, 3], EG[i, j, 4], EG[i, j, 5] = ItTe[3, j], ItTe[4, j], ItTe[5, j]
        hj = w.body_bias[i, 6 + j] - (tau[q0 + j] if full else 0.0)
        for r in range(3):
            hj += Tr[i, r, j] * bt[r] + Tp[i, r, j] * bt[3 + r]
        for k in range(6):
            EG[i, j, k] += Mb[i, 6 + j, k]
        for k in range(ne):
            hj += m.K[i, j, k] * q[q0 + k] + m.D[i, j, k] * v[q0 + k]
            e = Mb[i, 6 + j, 6 + k]
            for r in range(3):
                e += Tr[i, r, j] * ItTe[r, k] + Tp[i, r, j] * ItTe[3 + r, k]
            w.chol[i, j, k] = e                           # E = M_ee + T_eta^T It T_eta
        EG[i, j, 6] = hj
    if not _cholesky(w.chol, i, ne):
        return False
    G = w.G
    for j in range(ne):
        for k in range(7):
            G[j, k] = EG[i, j, k]
    _solve_columns(w.chol, i, ne, EG)
    for r in range(6):
        for j in range(ne):
            w.pA[i, r] -= G[j, r] * EG[i, j, 6]
            for k in range(6):
                w.IA[i, r, k] -= G[j, r] * EG[i, j, k]
    return True


@njit(cache=True, inline="always")
def _eliminate_link(m, w, i, q, v, tau, full):
    """Link i's articulated inertia IA, bias pA from its tip's, its elastic rows eliminated.
    Returns False when the elastic block is not positive definite."""
    ne = m.ints[i, L.NE]
    It, bt, ItTe = w.I_tip, w.vec6[_BT], w.ItTe
    for r in range(6):
        total = w.p_tip[i, r]
        for k in range(6):
            total += It[i, r, k] * w.c_tip[i, k]
        bt[r] = total                                     # It c_tip + p_tip
        for j in range(ne):
            total = 0.0
            for k in range(3):
                total += It[i, r, k] * w.T_rot[i, k, j] + It[i, r, 3 + k] * w.T_pos[i, k, j]
            ItTe[r, j] = total
    for r in range(6):
        w.pA[i, r] = w.body_bias[i, r] + bt[r]
        for k in range(6):
            w.IA[i, r, k] = w.body[i, r, k]
    _shift_add(w.I_tip, i, w.d[i, 0], w.d[i, 1], w.d[i, 2], w.IA, i, w.tmp)
    d0, d1, d2 = w.d[i, 0], w.d[i, 1], w.d[i, 2]
    w.pA[i, 0] += d1 * bt[5] - d2 * bt[4]                 # T_A^T b_tip: moment about the origin
    w.pA[i, 1] += d2 * bt[3] - d0 * bt[5]
    w.pA[i, 2] += d0 * bt[4] - d1 * bt[3]
    if ne and not _eliminate_elastic(m, w, i, q, v, tau, full):
        return False
    # the joint: u = IA s + [complete] N J_r (r, 0), D = s.IA s + N^2 J_r (the base: s = 0, r =
    # 0, J_r = 0, so u = 0, and D = 1)
    kind = m.ints[i, L.KIND]
    J, N = m.rotor_inertia[i], m.gear_ratio[i]
    rotor = N * J if m.glob[L.COMPLETE_MOTOR] > 0.5 else 0.0
    at = 3 * (kind == L.PRISMATIC)
    sIAs = 0.0
    for r in range(6):
        total = (w.IA[i, r, at] * m.axis[i, 0] + w.IA[i, r, at + 1] * m.axis[i, 1]
                 + w.IA[i, r, at + 2] * m.axis[i, 2])
        if at <= r < at + 3:
            sIAs += m.axis[i, r - at] * total
        if r < 3:
            total += rotor * m.rotor_axis[i, r]
        w.u[i, r] = total
    w.dj[i] = sIAs + N * N * J + 1.0 * (kind == L.FIXED)
    return True


@njit(cache=True)
def spatial_forward_dynamics_kernel(m, w, q, v, tau, out):
    """Accelerations ``out`` (nq,) under joint torques (forces on prismatic joints) ``tau``
    (n_links,) or a full generalised force (nq,), gravity on. Returns 0, or 1 + the index of the
    coordinate whose pivot failed."""
    nl = m.ints.shape[0]
    full = tau.shape[0] == out.shape[0]
    complete = m.glob[L.COMPLETE_MOTOR] > 0.5
    position_pass(m, w, q)
    velocity_pass(m, w, q, v)
    for row in range(nl - 1, -1, -1):
        i = m.ints[row, L.CHAIN]
        child = m.ints[i, L.CHILD]
        w.I_tip[i] = 0.0
        w.p_tip[i] = 0.0
        for r in range(3):
            w.I_tip[i, 3 + r, 3 + r] = m.tip_mass[i]
            w.p_tip[i, r] = w.tip_bias[i, r]
            for k in range(3):
                w.I_tip[i, r, k] = w.tip_I[i, r, k]
        if child >= 0:
            _add_child(m, w, i, child, tau, complete, w.Ia, w.vec6[_PA], w.tmp)
        if not _eliminate_link(m, w, i, q, v, tau, full):
            return 1 + m.ints[i, L.Q0]
        if not w.dj[i] > 1e-300:
            return 1 + m.ints[i, L.Q_JOINT]
    parent, bias = w.vec6[_BT], w.vec6[_PA]
    for row in range(nl):
        i = m.ints[row, L.CHAIN]
        q0, ne = m.ints[i, L.Q0], m.ints[i, L.NE]
        frame_acceleration(m, w, i, True, parent)
        _joint_bias(w, i, bias)
        qj = m.ints[i, L.Q_JOINT]                         # -1: the base, no joint
        thdd = tau[qj] - joint_component(m, i, bias)
        for k in range(6):
            thdd -= w.u[i, k] * parent[k]
        thdd *= 1.0 * (qj >= 0) / w.dj[i]
        if qj >= 0:
            out[qj] = thdd
        for k in range(6):
            w.acc[i, k] = parent[k] + w.c_joint[i, k]
        add_joint_motion(m, i, thdd, w.acc[i])
        for j in range(ne):
            total = w.EG[i, j, 6]
            for k in range(6):
                total += w.EG[i, j, k] * w.acc[i, k]
            out[q0 + j] = -total
        tip_acceleration(w, i, w.acc[i], out, q0, ne, w.acc_tip[i])
    return 0
