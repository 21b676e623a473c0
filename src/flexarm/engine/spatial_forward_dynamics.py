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
from flexarm.engine.spatial_rnea import base_acceleration, joint_acceleration, tip_acceleration
from flexarm.jit import njit

__all__ = ["spatial_forward_dynamics_kernel"]


@njit(cache=True)
def _tip_maps(w, i, ne, TA, Te):
    """``T_A`` (6, 6): frame acceleration -> tip acceleration; ``T_eta`` (6, ne)."""
    d = w.d[i]
    TA[:, :] = 0.0
    for k in range(6):
        TA[k, k] = 1.0
    # a_tip = a + w_dot x d = a - [d]x w_dot
    TA[3, 1], TA[3, 2] = d[2], -d[1]
    TA[4, 0], TA[4, 2] = -d[2], d[0]
    TA[5, 0], TA[5, 1] = d[1], -d[0]
    for j in range(ne):
        for r in range(3):
            Te[r, j] = w.T_rot[i, r, j]
            Te[3 + r, j] = w.T_pos[i, r, j]


@njit(cache=True)
def _add_child(m, w, i, c, tau, complete):
    """Add link c (joint and rotor eliminated) to the articulated tip of link i."""
    s = np.zeros(6)
    s[:3] = m.axis[c]
    IA, J = w.IA[c], m.rotor_inertia[c]
    bias = IA @ w.c_joint[c] + w.pA[c]
    u, D = w.u[c], w.dj[c]
    Ia = IA - np.outer(u, u) / D
    pa = bias + u * ((tau[m.ints[c, L.Q_JOINT]] - s @ bias) / D)
    if complete:
        Ia += J * np.outer(s, s)
        pa[:3] += w.gyro[c]
    X = np.zeros((6, 6))
    X[:3, :3] = w.C[c]
    X[3:, 3:] = w.C[c]
    w.I_tip[i] += X @ Ia @ X.T
    w.p_tip[i] += X @ pa


@njit(cache=True)
def _cholesky(A, n):
    """In place lower Cholesky factor of A[:n, :n]; False when a pivot is not positive."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        A[j, j] = np.sqrt(s)
        for r in range(j + 1, n):
            t = A[r, j]
            for k in range(j):
                t -= A[r, k] * A[j, k]
            A[r, j] = t / A[j, j]
    return True


@njit(cache=True)
def _solve(Lf, n, b):
    """``b <- A^-1 b`` with A = Lf Lf^T (b (n,) view)."""
    for r in range(n):
        t = b[r]
        for k in range(r):
            t -= Lf[r, k] * b[k]
        b[r] = t / Lf[r, r]
    for r in range(n - 1, -1, -1):
        t = b[r]
        for k in range(r + 1, n):
            t -= Lf[k, r] * b[k]
        b[r] = t / Lf[r, r]


@njit(cache=True)
def _eliminate_link(m, w, i, q, v, tau, full):
    """Link i's articulated inertia IA, bias pA from its tip's, its elastic rows eliminated.
    Returns False when the elastic block is not positive definite."""
    ne, q0 = m.ints[i, L.NE], m.ints[i, L.Q0]
    TA, Te = np.empty((6, 6)), np.empty((6, ne))
    _tip_maps(w, i, ne, TA, Te)
    It = w.I_tip[i]
    bt = It @ w.c_tip[i] + w.p_tip[i]
    ItTA = It @ TA
    ItTe = It @ Te if ne else np.zeros((6, 0))
    Mb = w.body[i]
    IA = Mb[:6, :6] + TA.T @ ItTA
    pA = w.body_bias[i, :6] + TA.T @ bt
    if ne:
        E = np.empty((ne, ne))
        G = np.empty((ne, 6))
        h = np.empty(ne)
        for j in range(ne):
            for k in range(ne):
                E[j, k] = Mb[6 + j, 6 + k]
            for k in range(6):
                G[j, k] = Mb[6 + j, k]
            h[j] = w.body_bias[i, 6 + j] - (tau[q0 + j] if full else 0.0)
            for k in range(ne):
                h[j] += m.K[i, j, k] * q[q0 + k] + m.D[i, j, k] * v[q0 + k]
        E += Te.T @ ItTe
        G += Te.T @ ItTA
        h += Te.T @ bt
        Lf = w.chol[i]
        Lf[:ne, :ne] = E
        if not _cholesky(Lf, ne):
            return False
        for k in range(6):
            col = G[:, k].copy()
            _solve(Lf, ne, col)
            w.EG[i, :ne, k] = col
        eh = h.copy()
        _solve(Lf, ne, eh)
        w.Eh[i, :ne] = eh
        IA -= G.T @ np.ascontiguousarray(w.EG[i, :ne, :])
        pA -= G.T @ eh
    w.IA[i] = IA
    w.pA[i] = pA
    s = np.zeros(6)
    s[:3] = m.axis[i]
    J, N = m.rotor_inertia[i], m.gear_ratio[i]
    w.u[i] = IA @ s + (N * J * s if m.glob[L.COMPLETE_MOTOR] > 0.5 else 0.0 * s)
    w.dj[i] = s @ (IA @ s) + N * N * J
    return True


@njit(cache=True)
def spatial_forward_dynamics_kernel(m, w, q, v, tau, out):
    """Accelerations ``out`` (nq,) under joint torques ``tau`` (n_links,) or a full generalised
    force (nq,), gravity on. Returns 0, or 1 + the index of the coordinate whose pivot failed."""
    nl = m.ints.shape[0]
    full = tau.shape[0] != nl
    complete = m.glob[L.COMPLETE_MOTOR] > 0.5
    position_pass(m, w, q)
    velocity_pass(m, w, q, v)
    for i in range(nl - 1, -1, -1):
        w.I_tip[i] = 0.0
        w.I_tip[i, :3, :3] = w.tip_I[i]
        for k in range(3):
            w.I_tip[i, 3 + k, 3 + k] = m.tip_mass[i]
        w.p_tip[i] = 0.0
        w.p_tip[i, :3] = w.tip_bias[i]
        if i + 1 < nl:
            _add_child(m, w, i, i + 1, tau, complete)
        if not _eliminate_link(m, w, i, q, v, tau, full):
            return 1 + m.ints[i, L.Q0]
        if not w.dj[i] > 1e-300:
            return 1 + m.ints[i, L.Q_JOINT]
    parent = np.empty(6)
    s = np.zeros(6)
    for i in range(nl):
        q0, ne, qj = m.ints[i, L.Q0], m.ints[i, L.NE], m.ints[i, L.Q_JOINT]
        if i == 0:
            base_acceleration(m, w, True, parent)
        else:
            joint_acceleration(m, w, i, w.acc_tip[i - 1], parent)
        s[:3] = m.axis[i]
        bias = w.IA[i] @ w.c_joint[i] + w.pA[i]
        thdd = (tau[qj] - w.u[i] @ parent - s @ bias) / w.dj[i]
        out[qj] = thdd
        w.acc[i] = parent + w.c_joint[i] + thdd * s
        for j in range(ne):
            out[q0 + j] = -(w.EG[i, j, :] @ w.acc[i] + w.Eh[i, j])
        tip_acceleration(w, i, w.acc[i], out, q0, ne, w.acc_tip[i])
    return 0
