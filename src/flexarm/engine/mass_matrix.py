"""The mass matrix by unit-acceleration columns on the position-pass quantities (docs/dynamics.md
section 7), sharing the backward step of :mod:`flexarm.engine.rnea`.

    mass_matrix_kernel(ilink, flink, modal, glob, work, q, M)   -> None
"""

from __future__ import annotations


from flexarm.jit import njit
from flexarm.engine.positions import position_pass
from flexarm.engine.rnea import backward_step
from flexarm.engine.layout import (COMPLETE_MOTOR, GEAR_RATIO, JOINT_KIND, JOINT_PRISMATIC,
                                   JOINT_Q, JOINT_REVOLUTE, MASS, N_MODES, OFF_DPHI_TIP, W_JD,
                                   W_MC, W_MS,
                                   OFF_G1Q, OFF_HQ, OFF_MEFF, OFF_P, OFF_PHI_TIP, OFF_SQ,
                                   OFF_WORK, Q0, W_ALDD, W_C, W_DX, W_DY, W_FX, W_FY, W_J, W_N,
                                   W_PSIDD, W_S, W_SX, W_SY, W_TAX, W_TAY, W_WDD)


@njit(cache=True, native=True)
def mass_pass(ilink, flink, modal, glob, work, M, mo_off, nq):
    """Fill M (flat, row-major at M[mo_off + r*nq + c]) from the q-pass stored in work."""
    nl = ilink.shape[0]
    complete = glob[COMPLETE_MOTOR] > 0.5
    for k in range(nl):
        nk = ilink[k, N_MODES]
        kind_k = ilink[k, JOINT_KIND]
        for seed in range(-1 if ilink[k, JOINT_Q] >= 0 else 0, nk):
            # seed -1: the joint coordinate of body k; seed j >= 0: its elastic coordinate j
            col = ilink[k, JOINT_Q] if seed < 0 else ilink[k, Q0] + seed
            ax = 0.0
            ay = 0.0
            if seed < 0 and kind_k == JOINT_PRISMATIC:
                # unit d_k'': the origin of body k accelerates along the slide
                ax = work[ilink[k, OFF_WORK] + W_MC]
                ay = work[ilink[k, OFF_WORK] + W_MS]
            wdd_prev = 0.0
            for i in range(k, nl):
                n = ilink[i, N_MODES]
                qo = ilink[i, Q0]
                wo = ilink[i, OFF_WORK]
                oP = ilink[i, OFF_P]
                oPt = ilink[i, OFF_PHI_TIP]
                oDt = ilink[i, OFF_DPHI_TIP]
                oSq = ilink[i, OFF_SQ]
                oG1q = ilink[i, OFF_G1Q]
                oHq = ilink[i, OFF_HQ]
                oMe = ilink[i, OFF_MEFF]
                m = flink[i, MASS]
                c = work[wo + W_C]
                s = work[wo + W_S]
                here = i == k
                if here:
                    # unit joint acceleration: psi_k'' = N_k (both motor models), phi_k'' = 1 for
                    # a revolute joint
                    unit = 1.0 if seed < 0 else 0.0
                    wdd = unit if kind_k == JOINT_REVOLUTE else 0.0
                    work[wo + W_PSIDD] = flink[i, GEAR_RATIO] * unit
                else:
                    # outboard of k: psi_i'' = phi_{i-1}'' + alpha_{i-1}'' = phi_i'' (complete)
                    wdd = wdd_prev
                    work[wo + W_PSIDD] = wdd if complete else 0.0
                    if ilink[i, JOINT_KIND] == JOINT_PRISMATIC:
                        # the slide turns with its mounting frame: a_i += d_i phi'' k x e
                        across = work[wo + W_JD] * wdd
                        ax -= across * work[wo + W_MS]
                        ay += across * work[wo + W_MC]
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
                qo = ilink[i, Q0]
                fx, fy, nz, torque = backward_step(ilink, flink, modal, work, i, complete, fx, fy,
                                                   nz, M, mo_off + qo * nq + col, nq)
                for j in range(ilink[i, N_MODES]):
                    M[mo_off + col * nq + qo + j] = M[mo_off + (qo + j) * nq + col]
                row = ilink[i, JOINT_Q]
                if row >= 0:
                    M[mo_off + row * nq + col] = torque
                    M[mo_off + col * nq + row] = torque


@njit(cache=True, native=True)
def mass_matrix_kernel(ilink, flink, modal, glob, work, q, M):
    """M (nq, nq), C-contiguous: the symmetric mass matrix at q."""
    nq = q.size
    position_pass(ilink, flink, modal, glob, q, work)
    mass_pass(ilink, flink, modal, glob, work, M.reshape(nq * nq), 0, nq)
