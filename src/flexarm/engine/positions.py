"""The position pass: everything the recursions need that depends on q only (docs/dynamics.md
section 3): link angles, tip vectors, first and second moments, and the stiffening contractions,
stored per link in ``work`` (slots in :mod:`flexarm.engine.layout`)."""

from __future__ import annotations

import numpy as np

from flexarm.jit import njit
from flexarm.engine.layout import (BASE_ANGLE, BASE_STATE, FIRST_MOMENT, JOINT_ANGLE, JOINT_KIND,
                                   JOINT_PRISMATIC, JOINT_Q, JOINT_REVOLUTE, LENGTH, N_MODES, N_RANK,
                                   OFF_BQ, OFF_DPHI_TIP, OFF_G1, OFF_G1Q, OFF_G2, OFF_H, OFF_HQ,
                                   OFF_JG, OFF_MEE, OFF_MEFF, OFF_P, OFF_PHI_TIP, OFF_SB, OFF_SQ,
                                   OFF_SU, OFF_UQ,
                                   OFF_S_TIP, OFF_WORK, Q0, SECOND_MOMENT, STIFFENING, W_ALPHA,
                                   W_C, W_DX, W_DY, W_J, W_JD, W_MC, W_MS, W_PHI, W_S, W_SX, W_SY)


@njit(cache=True, native=True)
def position_pass(ilink, flink, modal, glob, q, work):
    """Everything that depends on q only: body angles (from the base frame's angle at the head of
    work), mounting frames of prismatic joints, tip vectors, s, J, Hq, Jg, Meff and the
    stiffening factors contracted with q (U q, B.q)."""
    nl = ilink.shape[0]
    stiff = glob[STIFFENING] > 0.5
    prev = work[BASE_STATE + BASE_ANGLE]  # phi_{i-1} + alpha_{i-1}; the base frame's angle first
    for i in range(nl):
        n = ilink[i, N_MODES]
        qo = ilink[i, Q0]
        wo = ilink[i, OFF_WORK]
        l = flink[i, LENGTH]
        oP = ilink[i, OFF_P]
        oH = ilink[i, OFF_H]
        oPt = ilink[i, OFF_PHI_TIP]
        oDt = ilink[i, OFF_DPHI_TIP]
        oM = ilink[i, OFF_MEE]
        oSt = ilink[i, OFF_S_TIP]
        oG1 = ilink[i, OFF_G1]
        oG2 = ilink[i, OFF_G2]
        rank = ilink[i, N_RANK]
        oU = ilink[i, OFF_SU]
        oB = ilink[i, OFF_SB]
        oSq = ilink[i, OFF_SQ]
        oG1q = ilink[i, OFF_G1Q]
        oHq = ilink[i, OFF_HQ]
        oJg = ilink[i, OFF_JG]
        oMe = ilink[i, OFF_MEFF]
        oUq = ilink[i, OFF_UQ]
        oBq = ilink[i, OFF_BQ]

        # joint: phi_i = phi_{i-1} + alpha_{i-1} + joint_angle_i (+ theta_i if revolute); a
        # prismatic joint moves the origin by d_i along the mounting frame's x axis
        kind = ilink[i, JOINT_KIND]
        phi = prev + flink[i, JOINT_ANGLE]
        if kind == JOINT_REVOLUTE:
            phi += q[ilink[i, JOINT_Q]]
        elif kind == JOINT_PRISMATIC:
            work[wo + W_MC] = np.cos(prev)
            work[wo + W_MS] = np.sin(prev)
            work[wo + W_JD] = q[ilink[i, JOINT_Q]]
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
        sx = flink[i, FIRST_MOMENT]
        J = flink[i, SECOND_MOMENT] + qMq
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
            # the factorised contractions (docs/dynamics.md section 3), O(R n^2):
            # a_r = U_r q, b_r = B_r.q; Hq += sum_r (b_r a_r - 1/2 (a_r.q) B_r);
            # W = sum_r a_r a_r^T (Meff = Mee + W); Jg += 1/2 W q; J += 1/4 q.W.q
            qWq = 0.0
            for r in range(rank):
                ar = oUq + r * n
                br = 0.0
                aq = 0.0
                for j in range(n):
                    t = 0.0
                    for k in range(n):
                        t += modal[oU + (r * n + j) * n + k] * q[qo + k]
                    work[ar + j] = t
                    aq += t * q[qo + j]
                    br += modal[oB + r * n + j] * q[qo + j]
                work[oBq + r] = br
                qWq += aq * aq
                for j in range(n):
                    aj = work[ar + j]
                    work[oHq + j] += br * aj - 0.5 * aq * modal[oB + r * n + j]
                    work[oJg + j] += 0.5 * aq * aj
                    for m in range(j, n):
                        work[oMe + j * n + m] += aj * work[ar + m]
            for j in range(n):
                for m in range(j + 1, n):
                    work[oMe + m * n + j] = work[oMe + j * n + m]
            J += 0.25 * qWq
        else:
            for j in range(n):
                work[oSq + j] = 0.0
                work[oG1q + j] = 0.0
        work[wo + W_DX] = dx
        work[wo + W_DY] = dy
        work[wo + W_SX] = sx
        work[wo + W_SY] = sy
        work[wo + W_J] = J
        work[wo + W_ALPHA] = alpha
        prev = phi + alpha
