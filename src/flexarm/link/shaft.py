"""Torsion modes of a uniform shaft clamped at its root and free at its tip (spatial links).

``GJ theta'' = rho I_p theta_tt`` with ``theta(0) = 0``, ``theta'(l) = 0`` has the modes
``sin(mu_k x)``, ``mu_k = (2k - 1) pi / (2 l)``, and the frequencies ``omega_k = mu_k sqrt(GJ /
(rho I_p))`` (docs/spatial.md). Normalised like the bending modes: ``(1/l) int psi_k^2 = 1`` and
``psi_k(l) > 0``, so ``psi_k = sqrt(2) (-1)^(k+1) sin(mu_k x)``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["shaft_wave_numbers", "shaft_shapes", "shaft_stiffness"]


def shaft_wave_numbers(n: int, length: float) -> np.ndarray:
    """``mu_k = (2k - 1) pi / (2 l)`` (1/m), k = 1..n."""
    return (2.0 * np.arange(1, n + 1) - 1.0) * np.pi / (2.0 * length)


def shaft_shapes(n: int, length: float, x, deriv: int = 0) -> np.ndarray:
    """``psi_k(x)`` (deriv 0) or ``psi_k'(x)`` (deriv 1), shape (n, len(x))."""
    x = np.atleast_1d(np.asarray(x, dtype=float))
    mu = shaft_wave_numbers(n, length)[:, None]
    amplitude = np.sqrt(2.0) * (-1.0) ** np.arange(n)[:, None]
    return amplitude * (np.sin(mu * x) if deriv == 0 else mu * np.cos(mu * x))


def shaft_stiffness(n: int, length: float, GJ: float) -> np.ndarray:
    """``GJ int psi_j' psi_k' = GJ mu_k^2 l delta_jk`` (n, n), exact."""
    return np.diag(GJ * shaft_wave_numbers(n, length) ** 2 * length)
