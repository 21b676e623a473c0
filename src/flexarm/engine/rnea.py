"""Compiled kernels: recursive Newton-Euler inverse dynamics, mass matrix, forward dynamics, energy.

Everything here is ``@njit(cache=True)`` on the flat arrays packed by :func:`flexarm.engine.model.build_model`
and allocates nothing (the caller passes ``work``, of size ``model.work_size``). The equations are
written out in docs/dynamics.md; this module's comments refer to its section numbers.

Kernel signature (the same leading four model arrays everywhere, ``model.kernel_args``)::

    rnea_kernel(ilink, flink, modal, glob, work, q, v, a, gravity, out)            -> None
    bias_kernel(ilink, flink, modal, glob, work, q, v, out)                        -> None
    mass_matrix_kernel(ilink, flink, modal, glob, work, q, M)                     -> None
    forward_dynamics_kernel(ilink, flink, modal, glob, work, q, v, tau, out)      -> int status
    energy_kernel(ilink, flink, modal, glob, q, v, out)                            -> None

Packed model arrays
-------------------
``ilink`` int64 (n_links, 4): per link ``[n_modes, q offset of its first elastic coordinate,
offset of its block in modal, offset of its block in work]``.

``flink`` float64 (n_links, 8): per link ``[length, mass, first_moment, second_moment,
tip_mass, tip_inertia, rotor_inertia, gear_ratio]`` (tip_* are the totals at the link's tip: its
tip body + the next joint's stator + the payload on the last link; rotor_* are those of the motor
at the link's own joint, 0 and 1 without a motor).

``modal`` float64: per link, at its offset, ``P, H, phi_tip, dphi_tip, D (diagonal damping),
Mee, Kee, S_tip, G1, G2, G3, G4`` flattened in C order (sizes n, n, n, n, n, n^2 x 5, n^3,
n^4). With geometric stiffening off S_tip and G1..G4 are stored as zeros.

``glob`` float64 (4,): ``[gx, gy, geometric_stiffening (1/0), complete_motor_model (1/0)]``.
"""

from __future__ import annotations

import numpy as np
from flexarm.jit import njit

__all__ = [
    "rnea_kernel",
    "bias_kernel",
    "mass_matrix_kernel",
    "forward_dynamics_kernel",
    "energy_kernel",
    "modal_block_size",
    "work_block_size",
    "WORK_SCALARS",
    "PIVOT_RTOL",
]

# ---- per-link scalar slots in work ----------------------------------------------------------
W_C, W_S = 0, 1            # cos, sin of the absolute link angle phi_i
W_DX, W_DY = 2, 3          # tip vector d in the link frame
W_SX, W_SY = 4, 5          # first moment s (link frame)
W_J = 6                    # int rho r.r
W_PHI, W_ALPHA = 7, 8      # absolute link angle, tip rotation alpha
W_WD, W_WDD = 9, 10        # phi_i', phi_i''
W_AX, W_AY = 11, 12        # world acceleration of the link origin
W_ALD, W_ALDD = 13, 14     # alpha', alpha''
W_FX, W_FY = 15, 16        # the link's own resultant inertial force (world)
W_N = 17                   # the link's own inertial moment about its origin
W_PSIDD = 18               # rotor acceleration psi'' of this link's joint
W_TAX, W_TAY = 19, 20      # world acceleration of the tip point
WORK_SCALARS = 24

PIVOT_RTOL = 1e-11
"""A Cholesky pivot <= PIVOT_RTOL x its diagonal entry of M counts as zero (M not positive definite)."""


def modal_block_size(n: int) -> int:
    """Length of one link's block in ``modal`` for n modes."""
    return 5 * n + 5 * n * n + n**3 + n**4


def work_block_size(n: int) -> int:
    """Length of one link's block in ``work`` for n modes."""
    return WORK_SCALARS + 4 * n + 3 * n * n


# =============================================================================================
# q-only pass (docs/dynamics.md section 3)
# =============================================================================================
@njit(cache=True)
def _q_pass(ilink, flink, modal, glob, q, work):
    """Everything that depends on q only: link angles, tip vectors, s, J, Hq, Jg, Meff, E, G3q."""
    nl = ilink.shape[0]
    stiff = glob[2] > 0.5
    prev = 0.0  # phi_{i-1} + alpha_{i-1}
    for i in range(nl):
        n = ilink[i, 0]
        qo = ilink[i, 1]
        mo = ilink[i, 2]
        wo = ilink[i, 3]
        l = flink[i, 0]
        oP = mo
        oH = mo + n
        oPt = mo + 2 * n
        oDt = mo + 3 * n
        n2 = n * n
        oM = mo + 5 * n
        oSt = oM + 2 * n2
        oG1 = oSt + n2
        oG2 = oG1 + n2
        oG3 = oG2 + n2
        oG4 = oG3 + n2 * n
        oSq = wo + WORK_SCALARS
        oG1q = oSq + n
        oHq = oG1q + n
        oJg = oHq + n
        oMe = oJg + n
        oE = oMe + n2
        oG3q = oE + n2

        phi = prev + q[i]
        work[wo + W_PHI] = phi
        work[wo + W_C] = np.cos(phi)
        work[wo + W_S] = np.sin(phi)

        dy = 0.0
        alpha = 0.0
        sy = 0.0
        qMq = 0.0
        for j in range(n):
            qj = q[qo + j]
            dy += modal[oPt + j] * qj
            alpha += modal[oDt + j] * qj
            sy += modal[oP + j] * qj
            mq = 0.0
            for k in range(n):
                mq += modal[oM + j * n + k] * q[qo + k]
            qMq += qj * mq
            work[oJg + j] = mq
            work[oHq + j] = modal[oH + j]
            for k in range(n):
                work[oMe + j * n + k] = modal[oM + j * n + k]
        dx = l
        sx = flink[i, 2]
        J = flink[i, 3] + qMq
        if stiff and n > 0:
            qSq = 0.0
            qG1q = 0.0
            qG2q = 0.0
            for j in range(n):
                a1 = 0.0
                a2 = 0.0
                a3 = 0.0
                for k in range(n):
                    qk = q[qo + k]
                    a1 += modal[oSt + j * n + k] * qk
                    a2 += modal[oG1 + j * n + k] * qk
                    a3 += modal[oG2 + j * n + k] * qk
                work[oSq + j] = a1
                work[oG1q + j] = a2
                qj = q[qo + j]
                qSq += qj * a1
                qG1q += qj * a2
                qG2q += qj * a3
                work[oJg + j] -= a3                       # Jg = Mee q - G2 q + 1/2 G4qqq
            dx -= 0.5 * qSq
            sx -= 0.5 * qG1q
            J -= qG2q
            # G3 contractions: E[l,m] = sum_k G3[k,l,m] q_k, G3q[j,k] = sum_m G3[j,k,m] q_m
            for a in range(n):
                for b in range(n):
                    e = 0.0
                    g = 0.0
                    for c in range(n):
                        e += modal[oG3 + (c * n + a) * n + b] * q[qo + c]
                        g += modal[oG3 + (a * n + b) * n + c] * q[qo + c]
                    work[oE + a * n + b] = e
                    work[oG3q + a * n + b] = g
            # Hq = H - 1/2 A + B,  A_m = sum_l E[l,m] q_l,  B_j = sum_k G3q[j,k] q_k
            for j in range(n):
                am = 0.0
                bj = 0.0
                for k in range(n):
                    am += work[oE + k * n + j] * q[qo + k]
                    bj += work[oG3q + j * n + k] * q[qo + k]
                work[oHq + j] += bj - 0.5 * am
            # W[j,m] = sum_kl G4[j,k,l,m] q_k q_l ; Meff = Mee + W ; G4qqq = W q
            qWq = 0.0
            for j in range(n):
                g4qqq = 0.0
                for m in range(n):
                    w = 0.0
                    for k in range(n):
                        qk = q[qo + k]
                        base = oG4 + ((j * n + k) * n) * n + m
                        t = 0.0
                        for l2 in range(n):
                            t += modal[base + l2 * n] * q[qo + l2]
                        w += t * qk
                    work[oMe + j * n + m] += w
                    g4qqq += w * q[qo + m]
                work[oJg + j] += 0.5 * g4qqq
                qWq += q[qo + j] * g4qqq
            J += 0.25 * qWq
        else:
            for j in range(n):
                work[oSq + j] = 0.0
                work[oG1q + j] = 0.0
                for k in range(n):
                    work[oE + j * n + k] = 0.0
                    work[oG3q + j * n + k] = 0.0
        work[wo + W_DX] = dx
        work[wo + W_DY] = dy
        work[wo + W_SX] = sx
        work[wo + W_SY] = sy
        work[wo + W_J] = J
        work[wo + W_ALPHA] = alpha
        prev = phi + alpha


# =============================================================================================
# Velocity/acceleration pass (docs/dynamics.md sections 4-6); needs _q_pass first
# =============================================================================================
@njit(cache=True)
def _rnea_pass(ilink, flink, modal, glob, work, q, v, a, use_a, a0x, a0y, with_kd, out):
    nl = ilink.shape[0]
    stiff = glob[2] > 0.5
    complete = glob[3] > 0.5
    # ---------------- forward: kinematics and each link's own inertial loads ----------------
    ax = a0x
    ay = a0y
    wd_prev = 0.0   # phi_{i-1}' + alpha_{i-1}'
    wdd_prev = 0.0  # phi_{i-1}'' + alpha_{i-1}''
    for i in range(nl):
        n = ilink[i, 0]
        qo = ilink[i, 1]
        mo = ilink[i, 2]
        wo = ilink[i, 3]
        n2 = n * n
        oP = mo
        oPt = mo + 2 * n
        oDt = mo + 3 * n
        oD = mo + 4 * n
        oM = mo + 5 * n
        oK = oM + n2
        oSt = oK + n2
        oG1 = oSt + n2
        oG4 = oG1 + 2 * n2 + n2 * n
        oSq = wo + WORK_SCALARS
        oG1q = oSq + n
        oHq = oG1q + n
        oJg = oHq + n
        oMe = oJg + n
        oE = oMe + n2
        oG3q = oE + n2
        m = flink[i, 1]
        c = work[wo + W_C]
        s = work[wo + W_S]
        dx = work[wo + W_DX]
        dy = work[wo + W_DY]
        sx = work[wo + W_SX]
        sy = work[wo + W_SY]
        J = work[wo + W_J]

        thdd = a[i] if use_a else 0.0
        wd = wd_prev + v[i]
        wdd = wdd_prev + thdd
        work[wo + W_WD] = wd
        work[wo + W_WDD] = wdd
        work[wo + W_AX] = ax
        work[wo + W_AY] = ay
        if complete:
            work[wo + W_PSIDD] = wdd_prev + flink[i, 7] * thdd
        else:
            work[wo + W_PSIDD] = flink[i, 7] * thdd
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
                t3 = 0.0
                for k in range(n):
                    qdk = v[qo + k]
                    t1 += modal[oG1 + j * n + k] * qdk
                    t2 += modal[oSt + j * n + k] * qdk
                    t3 += work[oG3q + j * n + k] * qdk
                sddx -= qdj * t1
                dddx -= qdj * t2
                rxr += qdj * t3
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
                Q -= axl * work[oG1q + j]
                gy = 0.0
                for k in range(n):
                    gy += (work[oE + j * n + k] - work[oE + k * n + j]) * v[qo + k]
                Q += 2.0 * wd * gy
                # sum_{k,l,m} G4[j,k,l,m] q_k qd_l qd_m
                g4 = 0.0
                for k in range(n):
                    qk = q[qo + k]
                    base = oG4 + (j * n + k) * n2
                    t = 0.0
                    for l2 in range(n):
                        u = 0.0
                        for m2 in range(n):
                            u += modal[base + l2 * n + m2] * v[qo + m2]
                        t += u * v[qo + l2]
                    g4 += t * qk
                Q += g4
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
    # ---------------- backward: forces and moments ----------------
    fx = 0.0
    fy = 0.0
    nz = 0.0
    for i in range(nl - 1, -1, -1):
        n = ilink[i, 0]
        qo = ilink[i, 1]
        mo = ilink[i, 2]
        wo = ilink[i, 3]
        oPt = mo + 2 * n
        oDt = mo + 3 * n
        oSq = wo + WORK_SCALARS
        c = work[wo + W_C]
        s = work[wo + W_S]
        mt = flink[i, 4]
        fx += mt * work[wo + W_TAX]
        fy += mt * work[wo + W_TAY]
        nz += flink[i, 5] * (work[wo + W_WDD] + work[wo + W_ALDD])
        if complete and i + 1 < nl:
            nz += flink[i + 1, 6] * work[ilink[i + 1, 3] + W_PSIDD]
        flx = c * fx + s * fy
        fly = -s * fx + c * fy
        for j in range(n):
            out[qo + j] += -work[oSq + j] * flx + modal[oPt + j] * fly + modal[oDt + j] * nz
        nz += work[wo + W_DX] * fly - work[wo + W_DY] * flx + work[wo + W_N]
        fx += work[wo + W_FX]
        fy += work[wo + W_FY]
        out[i] = nz + flink[i, 7] * flink[i, 6] * work[wo + W_PSIDD]


@njit(cache=True)
def rnea_kernel(ilink, flink, modal, glob, work, q, v, a, gravity, out):
    """Inverse dynamics: out = M(q) a + c(q, v) + K q + D v [+ gravity]; tau = out[:n]."""
    gx = -glob[0] if gravity else 0.0
    gy = -glob[1] if gravity else 0.0
    _q_pass(ilink, flink, modal, glob, q, work)
    _rnea_pass(ilink, flink, modal, glob, work, q, v, a, True, gx, gy, True, out)


@njit(cache=True)
def bias_kernel(ilink, flink, modal, glob, work, q, v, out):
    """out = rnea(q, v, 0) with gravity: Coriolis/centrifugal + K q + D v + gravity."""
    _q_pass(ilink, flink, modal, glob, q, work)
    _rnea_pass(ilink, flink, modal, glob, work, q, v, v, False, -glob[0], -glob[1], True, out)


# =============================================================================================
# Mass matrix by unit-acceleration columns on the q-pass quantities (docs/dynamics.md section 7)
# =============================================================================================
@njit(cache=True)
def _mass_pass(ilink, flink, modal, glob, work, M, mo_off, nq):
    """Fill M (flat, row-major at M[mo_off + r*nq + c]) from the q-pass stored in work."""
    nl = ilink.shape[0]
    complete = glob[3] > 0.5
    for k in range(nl):
        nk = ilink[k, 0]
        for seed in range(-1, nk):
            # seed -1: theta_k; seed j >= 0: elastic coordinate j of link k
            col = k if seed < 0 else ilink[k, 1] + seed
            ax = 0.0
            ay = 0.0
            wdd_prev = 0.0
            for i in range(k, nl):
                n = ilink[i, 0]
                qo = ilink[i, 1]
                mo = ilink[i, 2]
                wo = ilink[i, 3]
                n2 = n * n
                oP = mo
                oPt = mo + 2 * n
                oDt = mo + 3 * n
                oSq = wo + WORK_SCALARS
                oG1q = oSq + n
                oHq = oG1q + n
                oMe = oHq + 2 * n
                m = flink[i, 1]
                c = work[wo + W_C]
                s = work[wo + W_S]
                here = i == k
                if here:
                    # unit theta_k'': phi_k'' = 1 and psi_k'' = N_k (both motor models)
                    wdd = 1.0 if seed < 0 else 0.0
                    work[wo + W_PSIDD] = flink[i, 7] * wdd
                else:
                    # outboard of k: psi_i'' = phi_{i-1}'' + alpha_{i-1}'' = phi_i'' (complete)
                    wdd = wdd_prev
                    work[wo + W_PSIDD] = wdd if complete else 0.0
                work[wo + W_WDD] = wdd
                axl = c * ax + s * ay
                ayl = -s * ax + c * ay
                sx = work[wo + W_SX]
                sy = work[wo + W_SY]
                Fx = m * axl - wdd * sy
                Fy = m * ayl + wdd * sx
                N = sx * ayl - sy * axl + wdd * work[wo + W_J]
                tx = -wdd * work[wo + W_DY]
                ty = wdd * work[wo + W_DX]
                aldd = 0.0
                el = here and seed >= 0
                if el:
                    Fx -= work[oG1q + seed]
                    Fy += modal[oP + seed]
                    N += work[oHq + seed]
                    tx -= work[oSq + seed]
                    ty += modal[oPt + seed]
                    aldd = modal[oDt + seed]
                for j in range(n):
                    Q = modal[oP + j] * ayl - axl * work[oG1q + j] + wdd * work[oHq + j]
                    if el:
                        Q += work[oMe + j * n + seed]
                    M[mo_off + (qo + j) * nq + col] = Q
                work[wo + W_FX] = c * Fx - s * Fy
                work[wo + W_FY] = s * Fx + c * Fy
                work[wo + W_N] = N
                ax = ax + c * tx - s * ty
                ay = ay + s * tx + c * ty
                work[wo + W_TAX] = ax
                work[wo + W_TAY] = ay
                work[wo + W_ALDD] = aldd
                wdd_prev = wdd + aldd
            fx = 0.0
            fy = 0.0
            nz = 0.0
            for i in range(nl - 1, k - 1, -1):
                n = ilink[i, 0]
                qo = ilink[i, 1]
                mo = ilink[i, 2]
                wo = ilink[i, 3]
                oPt = mo + 2 * n
                oDt = mo + 3 * n
                oSq = wo + WORK_SCALARS
                c = work[wo + W_C]
                s = work[wo + W_S]
                mt = flink[i, 4]
                fx += mt * work[wo + W_TAX]
                fy += mt * work[wo + W_TAY]
                nz += flink[i, 5] * (work[wo + W_WDD] + work[wo + W_ALDD])
                if complete and i + 1 < nl:
                    nz += flink[i + 1, 6] * work[ilink[i + 1, 3] + W_PSIDD]
                flx = c * fx + s * fy
                fly = -s * fx + c * fy
                for j in range(n):
                    r = mo_off + (qo + j) * nq + col
                    val = M[r] - work[oSq + j] * flx + modal[oPt + j] * fly + modal[oDt + j] * nz
                    M[r] = val
                    M[mo_off + col * nq + qo + j] = val
                nz += work[wo + W_DX] * fly - work[wo + W_DY] * flx + work[wo + W_N]
                fx += work[wo + W_FX]
                fy += work[wo + W_FY]
                val = nz + flink[i, 7] * flink[i, 6] * work[wo + W_PSIDD]
                M[mo_off + i * nq + col] = val
                M[mo_off + col * nq + i] = val


@njit(cache=True)
def mass_matrix_kernel(ilink, flink, modal, glob, work, q, M):
    """M (nq, nq), C-contiguous: the symmetric mass matrix at q."""
    nq = q.size
    _q_pass(ilink, flink, modal, glob, q, work)
    _mass_pass(ilink, flink, modal, glob, work, M.reshape(nq * nq), 0, nq)


@njit(cache=True)
def _cholesky_solve(A, nq, b):
    """In place: A (flat nq x nq, lower triangle used) -> L; b -> A^{-1} b. Returns 0 or 1 + the
    index of the first pivot that is not positive (<= PIVOT_RTOL x the diagonal entry)."""
    for j in range(nq):
        d = A[j * nq + j]
        dj = d
        for k in range(j):
            d -= A[j * nq + k] * A[j * nq + k]
        if not d > PIVOT_RTOL * dj:
            return j + 1
        d = np.sqrt(d)
        A[j * nq + j] = d
        inv = 1.0 / d
        for i in range(j + 1, nq):
            t = A[i * nq + j]
            for k in range(j):
                t -= A[i * nq + k] * A[j * nq + k]
            A[i * nq + j] = t * inv
    for i in range(nq):
        t = b[i]
        for k in range(i):
            t -= A[i * nq + k] * b[k]
        b[i] = t / A[i * nq + i]
    for i in range(nq - 1, -1, -1):
        t = b[i]
        for k in range(i + 1, nq):
            t -= A[k * nq + i] * b[k]
        b[i] = t / A[i * nq + i]
    return 0


@njit(cache=True)
def forward_dynamics_kernel(ilink, flink, modal, glob, work, q, v, tau, out):
    """out = M^{-1} ([tau; 0] - bias(q, v)) with gravity, stiffness and damping.

    ``tau`` is (n_links,) joint torques, or (nq,) a full generalised force (then the elastic
    entries act on the elastic coordinates: ``forward_dynamics(rnea(a)) = a``).

    Returns 0 on success, else 1 + the index of the coordinate whose Cholesky pivot failed
    (M not positive definite); ``out`` is then undefined.
    """
    nq = q.size
    nl = ilink.shape[0]
    _q_pass(ilink, flink, modal, glob, q, work)
    _rnea_pass(ilink, flink, modal, glob, work, q, v, v, False, -glob[0], -glob[1], True, out)
    for i in range(nq):
        out[i] = -out[i]
    for i in range(min(tau.size, nq)):
        out[i] += tau[i]
    _mass_pass(ilink, flink, modal, glob, work, work, 0, nq)
    return _cholesky_solve(work, nq, out)


# =============================================================================================
# Energy (docs/dynamics.md section 8): written independently of the recursions above, generic in
# the number type (float64 or complex128: complex-step derivatives in the tests)
# =============================================================================================
@njit(cache=True)
def energy_kernel(ilink, flink, modal, glob, q, v, out):
    """out[0..2] = kinetic, elastic, gravitational energy (gravitational = -sum m g . p_cm)."""
    nl = ilink.shape[0]
    complete = glob[3] > 0.5
    gx = glob[0]
    gy = glob[1]
    zero = q[0] * 0.0
    T = zero
    Ve = zero
    Vg = zero
    px = zero
    py = zero
    vx = zero
    vy = zero
    phi0 = zero      # phi_{i-1} + alpha_{i-1}
    w0 = zero        # its rate
    for i in range(nl):
        n = ilink[i, 0]
        qo = ilink[i, 1]
        mo = ilink[i, 2]
        n2 = n * n
        oP = mo
        oH = mo + n
        oPt = mo + 2 * n
        oDt = mo + 3 * n
        oM = mo + 5 * n
        oK = oM + n2
        oSt = oK + n2
        oG1 = oSt + n2
        oG2 = oG1 + n2
        oG3 = oG2 + n2
        oG4 = oG3 + n2 * n
        l = flink[i, 0]
        m = flink[i, 1]
        phi = phi0 + q[i]
        wd = w0 + v[i]
        c = np.cos(phi)
        s = np.sin(phi)
        # link-frame quantities
        sx = zero + flink[i, 2]
        sy = zero
        sdx = zero
        sdy = zero
        J = zero + flink[i, 3]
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
        Jr = flink[i, 6]
        N = flink[i, 7]
        if complete:
            psid = w0 + N * v[i]
        else:
            psid = N * v[i]
        T += 0.5 * Jr * psid * psid
        # tip point
        px = px + c * dx - s * dy
        py = py + s * dx + c * dy
        tvx = -wd * dy + ddx
        tvy = wd * dx + ddy
        vx = vx + c * tvx - s * tvy
        vy = vy + s * tvx + c * tvy
        mt = flink[i, 4]
        T += 0.5 * mt * (vx * vx + vy * vy) + 0.5 * flink[i, 5] * (wd + ald) * (wd + ald)
        Vg -= mt * (gx * px + gy * py)
        phi0 = phi + alpha
        w0 = wd + ald
    out[0] = T
    out[1] = Ve
    out[2] = Vg
