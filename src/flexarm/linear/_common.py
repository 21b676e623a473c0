"""Helpers shared by the :mod:`flexarm.linear` modules: argument checks and the generalised
symmetric eigenproblem."""

from __future__ import annotations

import numpy as np

from flexarm.errors import ModelError, OptionError
from flexarm.engine.model import Model, make_data


def _choice(option: str, value, choices) -> str:
    if not isinstance(value, str) or value not in choices:
        raise OptionError(option, repr(value), "expected one of: " + ", ".join(repr(c) for c in choices))
    return value


def _data(model: Model, data):
    return make_data(model) if data is None else data


def _finite_mu(mu) -> float:
    """mu as a float (OptionError when it is not a finite number)."""
    try:
        value = float(mu)
    except (TypeError, ValueError):
        raise OptionError("mu", repr(mu), "expected a finite number") from None
    if not np.isfinite(value):
        raise OptionError("mu", repr(mu), "expected a finite number")
    return value


def _has_gravity(model: Model) -> bool:
    return bool(np.any(np.asarray(model.gravity) != 0.0))


def _gravity_stiffness(gravity_forces, q: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``dg/dq`` (nq, nq) of the generalised gravity force ``g(q)`` by the fourth-order central
    difference ``(-g(q + 2h) + 8 g(q + h) - 8 g(q - h) + g(q - 2h)) / (12 h)`` per coordinate
    (steps ``h`` (nq,)), symmetrised (it is the Hessian of the gravitational potential)."""
    nq = q.size
    Kg = np.zeros((nq, nq))
    for j in range(nq):
        e = np.zeros(nq)
        e[j] = h[j]
        f = [gravity_forces(q + k * e) for k in (2, 1, -1, -2)]
        Kg[:, j] = (-f[0] + 8.0 * f[1] - 8.0 * f[2] + f[3]) / (12.0 * h[j])
    return 0.5 * (Kg + Kg.T)

STILL = 1e-9
"""A mode whose rigid task motion ``|J_theta theta_a|`` is below this fraction of the largest
mode's leaves the joints still (its joint part is round-off of decoupled sums): J_alpha = inf."""

_SINGULAR_M = ("the mass matrix is not positive definite at this configuration: with mode_kind 'linear' "
               "(phi = x) and no rotor inertia a joint angle and its root spring move the same body "
               "(Damaren's Lemma 2 is the limit J_r -> 0+: give the motors a small rotor_inertia); "
               "otherwise look for a massless link or free end")


def _eig(K: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Generalised symmetric eigenproblem, eigenvalues ascending, M-orthonormal vectors.

    The Cholesky reduction LAPACK's sygv makes, with NumPy (SciPy's linalg costs 0.2-0.4 s to
    import, and the default gains of every run need this): M = L L^T, (L^-1 K L^-T) y = w y,
    v = L^-T y.
    """
    if K.shape[0] == 0:
        return np.zeros(0), np.zeros((0, 0))
    try:
        L = np.linalg.cholesky(0.5 * (M + M.T))
    except np.linalg.LinAlgError:
        raise ModelError(_SINGULAR_M) from None
    half = np.linalg.solve(L, 0.5 * (K + K.T))            # L^-1 K
    w, Y = np.linalg.eigh(np.linalg.solve(L, half.T))     # L^-1 (L^-1 K)^T = L^-1 K L^-T
    return w, np.linalg.solve(L.T, Y)
