"""The position pass: everything the recursions need that depends on q only (docs/dynamics.md
section 3): link angles, tip vectors, first and second moments, and the stiffening contractions,
stored per link in ``work`` (slots in :mod:`flexarm.engine.layout`)."""

from __future__ import annotations

import numpy as np

from flexarm.jit import njit
from flexarm.engine.layout import (BASE_ANGLE, BASE_STATE, FIRST_MOMENT, JOINT_ANGLE, JOINT_KIND, JOINT_PRISMATIC,
                                   JOINT_Q, JOINT_REVOLUTE, LENGTH, N_MODES, OFF_DPHI_TIP, OFF_E,
                                   OFF_G1, OFF_G1Q, OFF_G2, OFF_G3, OFF_G3Q, OFF_G4, OFF_H, OFF_HQ,
                                   OFF_JG, OFF_MEE, OFF_MEFF, OFF_P, OFF_PHI_TIP, OFF_SQ,
                                   OFF_S_TIP, OFF_WORK, Q0, SECOND_MOMENT, STIFFENING, W_ALPHA,
                                   W_C, W_DX, W_DY, W_J, W_JD, W_MC, W_MS, W_PHI, W_S, W_SX, W_SY)


@njit(cache=True)
def position_pass(ilink, flink, modal, glob, q, work):
    """Everything that depends on q only: body angles (from the base frame's angle at the head of
    work), mounting frames of prismatic joints, tip vectors, s, J, Hq, Jg, Meff, E, G3q."""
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
        oG3 = ilink[i, OFF_G3]
        oG4 = ilink[i, OFF_G4]
        oSq = ilink[i, OFF_SQ]
        oG1q = ilink[i, OFF_G1Q]
        oHq = ilink[i, OFF_HQ]
        oJg = ilink[i, OFF_JG]
        oMe = ilink[i, OFF_MEFF]
        oE = ilink[i, OFF_E]
        oG3q = ilink[i, OFF_G3Q]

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
