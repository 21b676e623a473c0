"""Many unconstrained modal analyses of one model in one compiled call: the sweep's fast path.

    modal_batch(model, thetas, mu) -> ModalBatch (frequencies_hz, j_alpha, passivity_margin)

For an arm without gravity, at ``(theta, q_e = 0)`` the tangent stiffness is the elastic ``K``
(Damaren eq. 5), so each point needs only the mass matrix at its configuration and one small
generalised eigenproblem. :func:`_modal_kernel` does, per point: ``M(q)`` (the engine's
compiled kernel), ``M = L L^T`` (Cholesky), ``eigh(L^-1 K L^-T)``, the M-orthonormal mode
vectors ``V = L^-T Y``, then J_alpha (eq. 33) and the coefficient margin of eq. 11 for each mode.
The task Jacobians at ``q_e = 0`` come from the vectorised rigid kinematics.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flexarm.engine.mass_matrix import mass_matrix_kernel
from flexarm.engine.model import Model
from flexarm.errors import ModelError
from flexarm.jit import njit
from flexarm.linear import _rigid_jacobians

__all__ = ["ModalBatch", "modal_batch", "batch_applies"]


class ModalBatch(NamedTuple):
    """Per point b and vibration mode a: ``frequencies_hz (B, m)``, ``j_alpha (B, m)``;
    ``passivity_margin (B,)`` the smallest over the modes of
    ``lambda_min(sym((b_a + mu e_a) b_a^T)) / |b_a|^2`` (eq. 11: >= 0 where G(s) is positive real
    mode by mode); ``ok (B,)`` False where M was not positive definite."""
    frequencies_hz: np.ndarray
    j_alpha: np.ndarray
    passivity_margin: np.ndarray
    ok: np.ndarray


def batch_applies(model: Model) -> bool:
    """The fast path holds: a planar arm (the planar mass-matrix kernel), no gravity (K_t = K at
    every configuration) and revolute joints only (the rigid Jacobians of
    :func:`flexarm.linear._rigid_jacobians`)."""
    return (isinstance(model, Model) and not np.any(np.asarray(model.gravity) != 0.0)
            and all(kind == "revolute" for kind in model.joint_kinds) and model.nq > model.n_links)


def modal_batch(model: Model, thetas, mu: float = 1.0, angle: bool | None = None) -> ModalBatch:
    """Unconstrained vibration modes at ``(theta_b, q_e = 0)`` for every row of ``thetas (B, n)``.

    Returns the same frequencies and J_alpha as :func:`flexarm.linear.modes` at each point (to
    round-off); see :class:`ModalBatch`.
    """
    if not batch_applies(model):
        raise ModelError("modal_batch: needs an arm without gravity, with revolute joints and "
                         "elastic coordinates")
    thetas = np.ascontiguousarray(np.atleast_2d(np.asarray(thetas, dtype=float)))
    n = model.n_links
    use_angle = (n >= 3) if angle is None else bool(angle)
    Jt, Je = _rigid_jacobians(model, thetas, use_angle)
    B, m = thetas.shape[0], model.nq - n
    freqs = np.empty((B, m))
    ja = np.empty((B, m))
    margin = np.empty(B)
    ok = np.empty(B, dtype=np.bool_)
    _modal_kernel(*model.kernel_args, np.zeros(model.work_size), np.ascontiguousarray(model.K, dtype=float),
                  thetas, np.ascontiguousarray(Jt), np.ascontiguousarray(Je), float(mu),
                  freqs, ja, margin, ok)
    return ModalBatch(freqs, ja, margin, ok)


@njit(cache=True)
def _modal_kernel(ilink, flink, modal, glob, work, K, thetas, Jt, Je, mu, freqs, ja, margin, ok):
    """Fill freqs, ja (B, m), margin, ok (B,) point by point (see the module docstring)."""
    B, n = thetas.shape
    nq = K.shape[0]
    q = np.zeros(nq)
    M = np.empty((nq, nq))
    for b in range(B):
        q[:n] = thetas[b]
        mass_matrix_kernel(ilink, flink, modal, glob, work, q, M)
        w, V, good = _generalised_eigh(K, 0.5 * (M + M.T))
        ok[b] = good
        if not good:
            freqs[b] = np.nan
            ja[b] = np.nan
            margin[b] = np.nan
            continue
        for a in range(nq - n):
            freqs[b, a] = np.sqrt(max(w[n + a], 0.0)) / (2.0 * np.pi)
        _endpoint_measures(Jt[b], Je[b], V, n, mu, ja[b], margin, b)


@njit(cache=True)
def _generalised_eigh(K, M):
    """``K v = w M v``: ascending w and M-orthonormal V through M = L L^T; good False when M is
    not positive definite."""
    nq = K.shape[0]
    for i in range(nq):
        if not M[i, i] > 0.0:
            return np.zeros(nq), np.zeros((nq, nq)), False
    L = np.linalg.cholesky(M)
    Li = np.linalg.inv(L)
    S = Li @ K @ Li.T
    w, Y = np.linalg.eigh(0.5 * (S + S.T))
    return w, Li.T @ Y, True


@njit(cache=True)
def _endpoint_measures(Jt, Je, V, n, mu, ja_row, margin, b):
    """J_alpha (eq. 33) of each vibration mode (columns n.. of V) into ja_row, and the smallest
    eq. 11 coefficient margin ``lambda_min(sym(c_a b_a^T)) / |b_a|^2`` (c_a = b_a + mu e_a) into
    margin[b]."""
    worst = np.inf
    for a in range(V.shape[1] - n):
        mode = V[:, n + a].copy()
        bv = Jt @ mode[:n]
        ev = Je @ mode[n:]
        bb = np.sum(bv * bv)
        ja_row[a] = np.sqrt(np.sum((bv + ev) ** 2) / bb) if bb > 0.0 else np.inf
        if bb > 0.0:
            c = bv + mu * ev
            R = np.outer(c, bv)
            lam = np.linalg.eigvalsh(0.5 * (R + R.T))[0] / bb
            worst = min(worst, lam)
    margin[b] = worst if worst < np.inf else 0.0
