"""Vibration modes of a spatial arm linearised about a configuration (docs/spatial.md section 9).

``(K_t - omega^2 M(q0)) x = 0`` at ``q0 = (theta, q_e = 0)`` with ``K_t = d(K q + g(q))/dq`` (the
elastic and the gravity stiffness: central differences of the spatial engine's inverse dynamics
at rest, step 1e-6). Free joints: all coordinates, the n lowest (rigid) modes left out; locked
joints: the elastic block. Bascetta's eigenproblem (section 3.1) is the same without gravity.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from flexarm.engine.spatial_dynamics import make_spatial_data, spatial_mass_matrix, spatial_rnea
from flexarm.engine.spatial_model import SpatialModel
from flexarm.errors import OptionError

__all__ = ["spatial_modes", "spatial_stiffness"]

_STEP = 1e-6


def spatial_stiffness(model: SpatialModel, q0: np.ndarray, data=None) -> np.ndarray:
    """``K_t = d(K q + g(q))/dq`` (nq, nq) at q0, symmetrised."""
    data = data or make_spatial_data(model)
    zero = np.zeros(model.nq)
    K = np.empty((model.nq, model.nq))
    for j in range(model.nq):
        step = np.zeros(model.nq)
        step[j] = _STEP
        K[:, j] = (spatial_rnea(model, data, q0 + step, zero, zero)
                   - spatial_rnea(model, data, q0 - step, zero, zero)) / (2 * _STEP)
    return 0.5 * (K + K.T)


def spatial_modes(model: SpatialModel, theta=None, joints: str = "free") -> np.ndarray:
    """Vibration frequencies (Hz, ascending) at ``theta`` (n_links,) (default: initial_theta).

    Parameters
    ----------
    joints : {'free', 'locked'}
    """
    if joints not in ("free", "locked"):
        raise OptionError("joints", repr(joints), "expected 'free' or 'locked'")
    q0 = np.zeros(model.nq)
    initial = model.spec.initial_theta
    q0[:model.n_links] = theta if theta is not None else (initial if initial is not None else 0.0)
    data = make_spatial_data(model)
    M, K = spatial_mass_matrix(model, data, q0), spatial_stiffness(model, q0, data)
    n = model.n_links
    if joints == "locked":
        M, K = M[n:, n:], K[n:, n:]
    eig = scipy.linalg.eigh(K, M, eigvals_only=True)
    omega = np.sqrt(np.clip(np.sort(eig), 0.0, None))
    return omega[n:] / (2 * np.pi) if joints == "free" else omega / (2 * np.pi)
