"""The packed layout of a Model: the one module that knows where every number sits.

:func:`flexarm.engine.model.build_model` packs an arm into four flat arrays that every compiled
kernel reads (MuJoCo style: each address is computed once, here, when the model is built; kernels
read named columns and never do offset arithmetic):

The rows are the chain's *bodies*: the flexible base first when the arm has one (a fixed
joint), then the links.

``ilink`` int64 (n_bodies, ILINK_COLUMNS)
    per body: ``N_MODES``, ``Q0`` (index in q of its first elastic coordinate), the offsets in
    ``modal`` of its blocks (``OFF_P`` ... ``OFF_G4``) and the offsets in ``work`` of its scratch
    (``OFF_WORK`` for the scalar slots ``W_*``, then ``OFF_SQ`` ... ``OFF_BQ`` and the
    articulated-body scratch ``OFF_ART_*``), ``JOINT_KIND`` and ``JOINT_Q`` (index in q of the
    joint coordinate, -1 for the base), ``N_RANK`` (rank R of the stiffening factors).
``flink`` float64 (n_bodies, FLINK_COLUMNS)
    per body: ``LENGTH``, ``MASS``, ``FIRST_MOMENT``, ``SECOND_MOMENT`` (``MASS`` and
    ``SECOND_MOMENT`` include the root body, a rigid body at the origin: ``m + m_root``,
    ``rho l^3/3 + J_root``), ``TIP_MASS``, ``TIP_INERTIA`` (the totals at the tip: tip body + next
    stator + payload on the last link), ``ROTOR_INERTIA``, ``GEAR_RATIO`` (of the motor at the
    body's own joint; 0 and 1 without), ``JOINT_ANGLE``.
``modal`` float64
    per link, at its offsets: ``P, H, phi_tip, dphi_tip, D (diagonal damping), Mee, Kee, S_tip,
    G1, G2, G3, G4, U, B`` in C order (sizes n, n, n, n, n, n^2 x 5, n^3, n^4, R n^2, R n;
    ``G3[j,k,m] = sum_r U[r,j,k] B[r,m]``, ``G4[j,k,l,m] = sum_r U[r,j,k] U[r,l,m]``); with geometric
    stiffening off, S_tip and G1..G4 are zeros and R = 0.
``glob`` float64 (GLOB_SIZE,)
    ``GRAVITY_X``, ``GRAVITY_Y``, and the switches ``STIFFENING`` and ``COMPLETE_MOTOR`` (1.0 on, 0.0 off;
    kernels test ``glob[STIFFENING] > 0.5``).
``work`` float64 (work_size,)
    ``BASE_STATE``: the base frame's pose, velocity and acceleration (world) at the time of the
    evaluation (slots ``BASE_*``; zeros: a fixed base), written by the caller, and the wrench
    the base exerts on the arm (``ROOT_*``), written by inverse dynamics; then
    ``MASS_MATRIX_HEAD``: nq^2 entries for the mass matrix that forward dynamics factors; then
    one scratch block per link (its scalars ``W_*`` and its modal vectors).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ILINK_COLUMNS", "FLINK_COLUMNS", "GLOB_SIZE", "WORK_SCALARS", "MASS_MATRIX_HEAD",
           "BASE_STATE", "BASE_STATE_SIZE",
           "modal_block_size", "work_block_size", "link_offsets", "pack_glob"]

# ---- ilink columns --------------------------------------------------------------------------
N_MODES, Q0 = 0, 1
# offsets of the link's blocks in modal
OFF_P, OFF_H, OFF_PHI_TIP, OFF_DPHI_TIP, OFF_DAMPING, OFF_MEE, OFF_KEE = 2, 3, 4, 5, 6, 7, 8
OFF_S_TIP, OFF_G1, OFF_G2, OFF_G3, OFF_G4 = 9, 10, 11, 12, 13
# offsets of the link's scratch in work: scalars, S q, G1 q, Hq, Jg, Meff, the stiffening
# factors contracted with q (U q, B.q), the gyroscopic / G4 rows of the elastic forces
OFF_WORK, OFF_SQ, OFF_G1Q, OFF_HQ, OFF_JG, OFF_MEFF, OFF_UQ, OFF_BQ = 14, 15, 16, 17, 18, 19, 20, 21
# the body's joint: its kind (JOINT_FIXED / JOINT_REVOLUTE / JOINT_PRISMATIC) and the index in q
# of its coordinate (-1 for a fixed body: the flexible base)
JOINT_KIND, JOINT_Q = 22, 23
# the rank R of the stiffening factorisation (G3 = U.B, G4 = U.U; docs/dynamics.md section 3)
# and the factors' offsets in modal: U (R, n, n), B (R, n)
N_RANK, OFF_SU, OFF_SB = 24, 25, 26
# the articulated-body scratch in work (docs/dynamics.md section 7b): the elastic block of the
# articulated inertia (n, n, factored in place), the rows of its inverse times the coupling
# (angular, x, y) and times the bias force
OFF_ART_M, OFF_ART_YW, OFF_ART_YX, OFF_ART_YY, OFF_ART_Z = 27, 28, 29, 30, 31
OFF_QG = 32                # work: the gyroscopic + G4 part of the link's elastic forces (n,)
ILINK_COLUMNS = 33

JOINT_FIXED, JOINT_REVOLUTE, JOINT_PRISMATIC = 0, 1, 2
"""Packed joint kinds (flexarm.choices.JOINT_KINDS are the revolute and prismatic ones)."""

# ---- flink columns --------------------------------------------------------------------------
LENGTH, MASS, FIRST_MOMENT, SECOND_MOMENT = 0, 1, 2, 3
TIP_MASS, TIP_INERTIA, ROTOR_INERTIA, GEAR_RATIO = 4, 5, 6, 7
JOINT_ANGLE = 8            # fixed angle of the body's axis from the x axis of its mounting frame
FLINK_COLUMNS = 9

# ---- glob -----------------------------------------------------------------------------------
GRAVITY_X, GRAVITY_Y, STIFFENING, COMPLETE_MOTOR = 0, 1, 2, 3
GLOB_SIZE = 4

# ---- per-link scalar slots in work (at ilink[i, OFF_WORK]) --------------------------------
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
W_MC, W_MS = 21, 22        # cos, sin of the mounting frame's angle (prismatic joints only)
W_JD = 23                  # the prismatic joint's displacement (m)
W_UW, W_UX, W_UY = 24, 25, 26   # articulated body: U = X^T I^A S (+ rotor) of the joint
W_DJ, W_UJ = 27, 28        # its pivot D = S^T I^A S (+ rotor) and u = tau - S^T p^A (- rotor)
WORK_SCALARS = 29

# ---- the base state at the head of work (docs/dynamics.md, "Base motion") -----------------
BASE_STATE = 0             # offset of the block; its slots:
BASE_X, BASE_Y, BASE_ANGLE = 0, 1, 2     # the base frame's origin (world) and angle
BASE_VX, BASE_VY, BASE_W = 3, 4, 5       # their rates
BASE_AX, BASE_AY, BASE_WD = 6, 7, 8      # their accelerations
BASE_STATE_SIZE = 9        # what the caller writes (flexarm.engine.base_motion)
ROOT_FX, ROOT_FY, ROOT_NZ = 9, 10, 11    # the wrench the base exerts on the arm (world, about
                                         # the base origin), from the last inverse dynamics
BASE_SLOTS = 12

MASS_MATRIX_HEAD = BASE_STATE + BASE_SLOTS
"""Offset in ``work`` of the nq x nq mass matrix forward dynamics factors in place."""

# order of the blocks in modal and work and their sizes n^a R^b for n modes and rank R
_MODAL_BLOCKS = ((OFF_P, 1, 0), (OFF_H, 1, 0), (OFF_PHI_TIP, 1, 0), (OFF_DPHI_TIP, 1, 0),
                 (OFF_DAMPING, 1, 0), (OFF_MEE, 2, 0), (OFF_KEE, 2, 0), (OFF_S_TIP, 2, 0),
                 (OFF_G1, 2, 0), (OFF_G2, 2, 0), (OFF_G3, 3, 0), (OFF_G4, 4, 0),
                 (OFF_SU, 2, 1), (OFF_SB, 1, 1))
_WORK_BLOCKS = ((OFF_SQ, 1, 0), (OFF_G1Q, 1, 0), (OFF_HQ, 1, 0), (OFF_JG, 1, 0), (OFF_MEFF, 2, 0),
                (OFF_UQ, 1, 1), (OFF_BQ, 0, 1), (OFF_ART_M, 2, 0), (OFF_ART_YW, 1, 0),
                (OFF_ART_YX, 1, 0), (OFF_ART_YY, 1, 0), (OFF_ART_Z, 1, 0), (OFF_QG, 1, 0))


def modal_block_size(n: int, rank: int = 0) -> int:
    """Length of one link's block in ``modal`` for n modes and a stiffening factor of rank R."""
    return sum(n**a * rank**b for _, a, b in _MODAL_BLOCKS)


def work_block_size(n: int, rank: int = 0) -> int:
    """Length of one link's block in ``work`` for n modes and a stiffening factor of rank R."""
    return WORK_SCALARS + sum(n**a * rank**b for _, a, b in _WORK_BLOCKS)


def link_offsets(n_modes, q_offsets, joint_kinds, joint_q, nq: int,
                 ranks=None) -> tuple[np.ndarray, int, int]:
    """The ``ilink`` table of a chain, and the total sizes of ``modal`` and ``work``.

    Parameters
    ----------
    n_modes, q_offsets : sequences (n_bodies,) of modes per body and the index in q of each
        body's first elastic coordinate.
    joint_kinds, joint_q : sequences (n_bodies,) of packed joint kinds (JOINT_*) and the index
        in q of each body's joint coordinate (-1 for a fixed body).
    nq : number of coordinates (the mass matrix at the head of work is nq x nq).
    ranks : sequence (n_bodies,) of the ranks of the stiffening factors (None: all 0).
    """
    ilink = np.zeros((len(n_modes), ILINK_COLUMNS), dtype=np.int64)
    modal_at, work_at = 0, MASS_MATRIX_HEAD + nq * nq
    for i, n in enumerate(n_modes):
        rank = 0 if ranks is None else ranks[i]
        ilink[i, N_MODES], ilink[i, Q0], ilink[i, N_RANK] = n, q_offsets[i], rank
        ilink[i, JOINT_KIND], ilink[i, JOINT_Q] = joint_kinds[i], joint_q[i]
        for column, a, b in _MODAL_BLOCKS:
            ilink[i, column] = modal_at
            modal_at += n**a * rank**b
        ilink[i, OFF_WORK] = work_at
        work_at += WORK_SCALARS
        for column, a, b in _WORK_BLOCKS:
            ilink[i, column] = work_at
            work_at += n**a * rank**b
    return ilink, modal_at, work_at


def pack_glob(gravity, geometric_stiffening: bool, complete_motor: bool) -> np.ndarray:
    """The ``glob`` array: gravity (2,) and the two switches."""
    glob = np.zeros(GLOB_SIZE)
    glob[GRAVITY_X], glob[GRAVITY_Y] = gravity
    glob[STIFFENING] = 1.0 if geometric_stiffening else 0.0
    glob[COMPLETE_MOTOR] = 1.0 if complete_motor else 0.0
    return glob

