"""Assumed-mode bases of one uniform Euler-Bernoulli link and their modal integrals.

Every basis is defined on ``0 <= x <= l`` in the link frame (see docs/conventions.md):

- ``'clamped-free'``: cantilever modes, roots of ``cos b cosh b = -1``;
- ``'clamped-tip'``: cantilever carrying a rigid tip body of mass ``m_t`` and rotary inertia ``J_t``;
- ``'pinned-free'``: beam pinned at the root (no root moment), free tip; the rigid rotation
  ``phi = x`` is *excluded* (the joint angle already carries it), so ``H = 0``;
- ``'linear'``: Damaren's (1998, Lemma 2) single linear shape function ``phi(x) = x``.

The vibration modes are written in the bounded functions ``e^{-bx}``, ``e^{-b(l-x)}``, ``cos bx``,
``sin bx`` so nothing large is subtracted: they stay accurate to machine precision for any mode
number. Normalisation: ``(1/l) int_0^l phi_j^2 dx = 1`` and ``phi_j(l) > 0`` (``phi = x`` for
``'linear'``). Derivations are in docs/beam.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from flexarm.link.roots import bracketed_root

from flexarm.choices import MODE_KINDS
from flexarm.errors import ModelError

__all__ = [
    "ModalBasis",
    "ModalIntegrals",
    "clamped_free_roots",
    "pinned_free_roots",
    "tip_body_roots",
    "tip_body_frequency_function",
    "make_basis",
    "modal_integrals",
    "stiffening_factors",
    "gauss_points",
    "foreshortening_matrix",
    "linear_root_stiffness",
]

_ROOT_XTOL = 1e-14


# --------------------------------------------------------------------------------------------
# The four bounded elementary functions and their derivatives
# --------------------------------------------------------------------------------------------
def _elementary(xi: np.ndarray, b: float, deriv: int) -> np.ndarray:
    """``d^k/dxi^k`` of ``(e^{-xi}, e^{xi-b}, cos xi, sin xi)``, shape ``(4,) + xi.shape``."""
    cos_k = np.cos(xi + deriv * np.pi / 2)
    sin_k = np.sin(xi + deriv * np.pi / 2)
    return np.stack([(-1.0) ** deriv * np.exp(-xi), np.exp(xi - b), cos_k, sin_k])


def _clamped_root_coefficients(b: float) -> np.ndarray:
    """Coefficients (2, 4) of ``u1, u2``: the functions satisfying ``phi(0) = phi'(0) = 0``.

    ``u1 = e^{-xi} - cos xi + sin xi`` and ``u2 = e^{xi-b} - e^{-b} (cos xi + sin xi)``.
    """
    e = np.exp(-b)
    return np.array([[1.0, 0.0, -1.0, 1.0], [0.0, 1.0, -e, -e]])


def _pinned_root_coefficients(b: float) -> np.ndarray:
    """Coefficients (2, 4) of ``u1 = sin xi``, ``u2 = e^{xi-b} - e^{-b} e^{-xi}`` (``phi = phi'' = 0``
    at the root)."""
    return np.array([[0.0, 0.0, 0.0, 1.0], [-np.exp(-b), 1.0, 0.0, 0.0]])


def _tip_rows(b: float, root_coef: np.ndarray, mass_ratio: float, inertia_ratio: float) -> np.ndarray:
    """The 2x2 tip boundary matrix acting on the amplitudes of ``u1, u2`` (xi = b l / l = b).

    Rows (derivatives in xi = beta x): ``phi''' + mu b phi = 0`` (shear force = tip-body
    inertia force) and ``phi'' - iota b^3 phi' = 0`` (moment = tip-body rotary inertia), with
    ``mu = m_t/(rho l)``, ``iota = J_t/(rho l^3)``. ``mu = iota = 0``: free tip.
    """
    xi = np.array(b)
    d = [root_coef @ _elementary(xi, b, k) for k in range(4)]  # each (2,)
    shear = d[3] + mass_ratio * b * d[0]
    moment = d[2] - inertia_ratio * b**3 * d[1]
    return np.array([shear, moment])


def tip_body_frequency_function(b, mass_ratio: float = 0.0, inertia_ratio: float = 0.0):
    """Bounded (scaled) frequency function of a clamped beam with a tip body, zero at its roots.

    Parameters
    ----------
    b : float or array_like
        ``beta l``.
    mass_ratio, inertia_ratio : float
        ``m_t / (rho l)`` and ``J_t / (rho l^3)``.

    Returns
    -------
    float or ndarray
        ``-e^{-b}`` times the classical determinant
        ``1 + cos b cosh b + mu b (cos b sinh b - sin b cosh b)
        - iota b^3 (cos b sinh b + sin b cosh b) + mu iota b^4 (1 - cos b cosh b)``
        (docs/beam.md), evaluated without overflow.
    """
    b_arr = np.asarray(b, dtype=float)
    e = np.exp(-b_arr)

    def u1(k):  # k-th xi-derivative of e^{-xi} - cos xi + sin xi at xi = b
        return (-1.0) ** k * e - np.cos(b_arr + k * np.pi / 2) + np.sin(b_arr + k * np.pi / 2)

    def u2(k):  # k-th xi-derivative of e^{xi-b} - e^{-b} (cos xi + sin xi) at xi = b
        return 1.0 - e * (np.cos(b_arr + k * np.pi / 2) + np.sin(b_arr + k * np.pi / 2))

    shear = [u(3) + mass_ratio * b_arr * u(0) for u in (u1, u2)]
    moment = [u(2) - inertia_ratio * b_arr**3 * u(1) for u in (u1, u2)]
    out = (shear[0] * moment[1] - shear[1] * moment[0]) / 4.0
    return out if np.ndim(b) else float(out)


# --------------------------------------------------------------------------------------------
# Roots of the frequency equations
# --------------------------------------------------------------------------------------------
def _clamped_free_scaled(b: float) -> float:
    """``e^{-b} (1 + cos b cosh b)``: zero at the cantilever roots, bounded."""
    e = np.exp(-b)
    return e + 0.5 * np.cos(b) * (1.0 + e * e)


def clamped_free_roots(n: int) -> np.ndarray:
    """Roots ``beta_j l`` of ``cos b cosh b = -1`` (cantilever), j = 1..n.

    Parameters
    ----------
    n : int
        Number of roots (0 allowed).

    Returns
    -------
    ndarray, shape (n,)
        Root j lies in ``((j-1) pi, j pi)``; found by :func:`~flexarm.link.roots.bracketed_root`
        to about 1e-14.
    """
    return np.array([bracketed_root(_clamped_free_scaled, (j - 1) * np.pi + 1e-12, j * np.pi,
                                    xtol=_ROOT_XTOL) for j in range(1, n + 1)], dtype=float)


def _pinned_free_scaled(b: float) -> float:
    """``-sin b (1 + e^{-2b}) + cos b (1 - e^{-2b})``: zero where ``tan b = tanh b``."""
    e2 = np.exp(-2.0 * b)
    return -np.sin(b) * (1.0 + e2) + np.cos(b) * (1.0 - e2)


def pinned_free_roots(n: int) -> np.ndarray:
    """Non-zero roots ``beta_j l`` of ``tan b = tanh b`` (pinned-free beam), j = 1..n.

    Returns
    -------
    ndarray, shape (n,)
        Root j lies in ``(j pi, j pi + pi/2)`` (about ``(j + 1/4) pi``); the rigid root b = 0
        is excluded.
    """
    return np.array([bracketed_root(_pinned_free_scaled, j * np.pi, j * np.pi + 0.5 * np.pi,
                                    xtol=_ROOT_XTOL) for j in range(1, n + 1)], dtype=float)


def tip_body_roots(n: int, mass_ratio: float, inertia_ratio: float) -> np.ndarray:
    """Roots ``beta_j l`` of a clamped beam carrying a tip body (mass and rotary inertia).

    Parameters
    ----------
    n : int
        Number of roots.
    mass_ratio : float
        ``m_t / (rho l)`` (>= 0).
    inertia_ratio : float
        ``J_t / (rho l^3)`` (>= 0), inertia about the tip point.

    Returns
    -------
    ndarray, shape (n,)
        The lowest n positive roots of :func:`tip_body_frequency_function`, located by a
        sign-change scan (log grid below 0.5, step 0.01 above) and refined by
        :func:`~flexarm.link.roots.bracketed_root`.
    """
    if mass_ratio < 0 or inertia_ratio < 0:
        raise ModelError("tip body mass and inertia ratios must be >= 0")
    if mass_ratio == 0 and inertia_ratio == 0:
        return clamped_free_roots(n)
    roots: list[float] = []
    f = lambda b: tip_body_frequency_function(b, mass_ratio, inertia_ratio)  # noqa: E731
    grid = np.concatenate([np.geomspace(1e-3, 0.5, 200, endpoint=False), np.arange(0.5, 4.0, 0.01)])
    while len(roots) < n:
        values = f(grid)
        for k in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0):
            roots.append(bracketed_root(f, grid[k], grid[k + 1], xtol=_ROOT_XTOL))
        start = grid[-1]
        grid = np.arange(start, start + max(np.pi * (n - len(roots) + 1), np.pi), 0.01)
    return np.array(roots[:n], dtype=float)


# --------------------------------------------------------------------------------------------
# The basis
# --------------------------------------------------------------------------------------------
@lru_cache(maxsize=64)
def _leggauss(m: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(m)


def gauss_points(length: float, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on ``[0, length]``, each shape (m,)."""
    t, w = _leggauss(m)
    return 0.5 * length * (t + 1.0), 0.5 * length * w


def _points_for(beta_l: np.ndarray, factor: float = 1.0) -> int:
    """Gauss-rule size for integrands of total wave number ``factor * max(beta l)`` (spectral).

    ``24 + 0.75 factor max(beta l)``: converged to round-off (doubling changes < 5e-14).
    """
    b_max = float(np.nanmax(beta_l)) if beta_l.size and np.isfinite(beta_l).any() else 0.0
    return int(24 + factor * 0.75 * b_max)


@dataclass(frozen=True, eq=False)
class ModalBasis:
    """Assumed-mode basis of one uniform link.

    Attributes
    ----------
    kind : str
        'clamped-free' | 'clamped-tip' | 'pinned-free' | 'linear'.
    length : float
        Link length l (m).
    n : int
        Number of shape functions.
    beta_l : ndarray, shape (n,)
        Dimensionless roots ``beta_j l`` (nan for 'linear').
    coef : ndarray, shape (n, 4)
        Amplitudes of ``(e^{-beta x}, e^{-beta (l - x)}, cos beta x, sin beta x)`` in mode j.
    tip_mass_ratio, tip_inertia_ratio : float
        ``m_t/(rho l)`` and ``J_t/(rho l^3)`` the 'clamped-tip' modes were built for (else 0).
    """

    kind: str
    length: float
    n: int
    beta_l: np.ndarray
    coef: np.ndarray = field(repr=False)
    tip_mass_ratio: float = 0.0
    tip_inertia_ratio: float = 0.0

    @property
    def beta(self) -> np.ndarray:
        """Wave numbers ``beta_j`` (1/m), shape (n,)."""
        return self.beta_l / self.length

    def shapes(self, x, deriv: int = 0) -> np.ndarray:
        """Shape functions or their x-derivatives.

        Parameters
        ----------
        x : array_like, shape (m,) or scalar
            Positions in ``[0, l]``.
        deriv : int
            Derivative order 0..3.

        Returns
        -------
        ndarray, shape (n, m)
            ``phi_j^(deriv)(x_i)``.
        """
        if deriv not in (0, 1, 2, 3):
            raise ValueError(f"deriv must be 0..3, got {deriv}")
        x = np.atleast_1d(np.asarray(x, dtype=float))
        if self.kind == "linear":
            return _linear_shapes(x, deriv, self.n)
        out = np.empty((self.n, x.size))
        for j in range(self.n):
            b, beta = self.beta_l[j], self.beta_l[j] / self.length
            out[j] = beta**deriv * (self.coef[j] @ _elementary(beta * x, b, deriv))
        return out


def _linear_shapes(x: np.ndarray, deriv: int, n: int) -> np.ndarray:
    """Damaren's linear shape function ``phi = x`` (n = 0 or 1), shape (n, m)."""
    value = {0: x, 1: np.ones_like(x)}.get(deriv, np.zeros_like(x))
    return np.tile(value, (n, 1))


def _mode_coefficients(b: float, root_coef: np.ndarray, tip: np.ndarray) -> np.ndarray:
    """Null vector of the 2x2 tip matrix, mapped to the 4 elementary amplitudes (unnormalised)."""
    row = tip[np.argmax(np.abs(tip).sum(axis=1))]
    amplitudes = np.array([row[1], -row[0]])
    amplitudes /= np.abs(amplitudes).max()
    return amplitudes @ root_coef


def _normalise(coef: np.ndarray, beta_l: np.ndarray, length: float) -> np.ndarray:
    """Scale each row so that ``(1/l) int phi^2 = 1`` and ``phi(l) > 0`` (else ``phi'(l) > 0``)."""
    basis = ModalBasis("clamped-free", length, len(beta_l), beta_l, coef)
    x, w = gauss_points(length, _points_for(beta_l, 2.0))
    phi = basis.shapes(x)
    norm = np.sqrt(phi**2 @ w / length)
    tip = basis.shapes([length])[:, 0]
    slope = basis.shapes([length], 1)[:, 0]
    sign = np.where(np.abs(tip) > 1e-8 * norm, np.sign(tip), np.sign(slope))
    return coef * (sign / norm)[:, None]


def make_basis(kind: str, n: int, length: float, tip_mass_ratio: float = 0.0,
               tip_inertia_ratio: float = 0.0) -> ModalBasis:
    """Build the assumed-mode basis of one uniform link.

    Parameters
    ----------
    kind : str
        'clamped-free' | 'clamped-tip' | 'pinned-free' | 'linear'.
    n : int
        Number of shape functions (>= 0; 'linear' allows 0 or 1).
    length : float
        Link length l (m), > 0.
    tip_mass_ratio, tip_inertia_ratio : float
        ``m_t/(rho l)`` and ``J_t/(rho l^3)`` ('clamped-tip' only; inertia about the tip point).

    Returns
    -------
    ModalBasis
    """
    if kind not in MODE_KINDS:
        raise ModelError(f"mode kind {kind!r}: expected one of {', '.join(MODE_KINDS)}")
    if n < 0 or int(n) != n:
        raise ModelError(f"number of modes {n!r}: expected an integer >= 0")
    if not length > 0:
        raise ModelError(f"link length {length!r}: expected > 0")
    n = int(n)
    if kind == "linear":
        if n > 1:
            raise ModelError(f"mode kind 'linear' has one shape function (phi = x), got modes = {n}")
        return ModalBasis(kind, float(length), n, np.full(n, np.nan), np.zeros((n, 4)))
    mu, iota = (tip_mass_ratio, tip_inertia_ratio) if kind == "clamped-tip" else (0.0, 0.0)
    if kind == "pinned-free":
        beta_l = pinned_free_roots(n)
        root = _pinned_root_coefficients
    else:
        beta_l = tip_body_roots(n, mu, iota)
        root = _clamped_root_coefficients
    coef = np.array([_mode_coefficients(b, root(b), _tip_rows(b, root(b), mu, iota))
                     for b in beta_l]).reshape(n, 4)
    coef = _normalise(coef, beta_l, float(length))
    return ModalBasis(kind, float(length), n, beta_l, coef, float(mu), float(iota))


# --------------------------------------------------------------------------------------------
# Modal integrals (docs/conventions.md table)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ModalIntegrals:
    """Integrals of one link over ``0 <= x <= l`` (rho = mass per length); see docs/conventions.md.

    Attributes
    ----------
    mass, first_moment, second_moment : float
        ``rho l``, ``rho l^2/2``, ``rho l^3/3``.
    P, H : ndarray, shape (n,)
        ``int rho phi_j``, ``int rho x phi_j`` (Damaren 1998 eq. 15).
    Mee, Kee : ndarray, shape (n, n)
        ``int rho phi_j phi_k``, ``EI int phi_j'' phi_k''`` (for 'linear', where this vanishes, the
        lumped root spring ``3 EI / l``: see :func:`linear_root_stiffness`).
    phi_tip, dphi_tip : ndarray, shape (n,)
        ``phi_j(l)``, ``phi_j'(l)``.
    S_tip : ndarray, shape (n, n)
        ``S_jk(l)``, ``S_jk(x) = int_0^x phi_j' phi_k'``.
    G1, G2 : ndarray, shape (n, n)
        ``int rho S_jk``, ``int rho x S_jk``.
    G3 : ndarray, shape (n, n, n)
        ``int rho S_jk phi_m`` at ``[j, k, m]``.
    G4 : ndarray, shape (n, n, n, n)
        ``int rho S_jk S_lm`` at ``[j, k, l, m]``.
    """

    mass: float
    first_moment: float
    second_moment: float
    P: np.ndarray
    H: np.ndarray
    Mee: np.ndarray
    Kee: np.ndarray
    phi_tip: np.ndarray
    dphi_tip: np.ndarray
    S_tip: np.ndarray
    G1: np.ndarray
    G2: np.ndarray
    G3: np.ndarray
    G4: np.ndarray


FACTOR_RTOL = 1e-15
"""Singular values of the weighted foreshortening samples below FACTOR_RTOL x the largest are
dropped from the stiffening factors (G3, G4 then change by at most ~FACTOR_RTOL relative)."""


def stiffening_factors(basis: ModalBasis, mass_per_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Low-rank factors of the stiffening integrals: ``G4[j,k,l,m] = sum_r U[r,j,k] U[r,l,m]``,
    ``G3[j,k,m] = sum_r U[r,j,k] B[r,m]`` (docs/dynamics.md section 3).

    On the Gauss rule of :func:`modal_integrals`, ``G4 = A^T A`` and ``G3 = A^T F`` with
    ``A[g, jk] = sqrt(rho w_g) S_jk(x_g)`` and ``F[g, m] = sqrt(rho w_g) phi_m(x_g)``; the thin
    SVD ``A = P diag(sigma) V^T`` truncated at FACTOR_RTOL gives ``U_r = sigma_r V_r`` and
    ``B_r = P_r^T F``. The rank R is the number of independent functions among the S_jk on the
    rule (about 2.7 n for the cantilever modes, at most n (n + 1) / 2).

    Returns
    -------
    U : ndarray, shape (R, n, n), symmetric in its last two indices
    B : ndarray, shape (R, n)
    """
    rho, l, n = float(mass_per_length), basis.length, basis.n
    x, w = gauss_points(l, _points_for(basis.beta_l, 2.0))
    root = np.sqrt(rho * w)
    A = root[:, None] * foreshortening_matrix(basis, x).reshape(x.size, n * n)
    F = root[:, None] * basis.shapes(x).T
    P, sigma, Vt = np.linalg.svd(A, full_matrices=False)
    rank = int(np.sum(sigma > FACTOR_RTOL * sigma[0])) if sigma.size and sigma[0] > 0 else 0
    U = (sigma[:rank, None] * Vt[:rank]).reshape(rank, n, n)
    return 0.5 * (U + U.transpose(0, 2, 1)), P[:, :rank].T @ F


def foreshortening_matrix(basis: ModalBasis, x, points: int | None = None) -> np.ndarray:
    """``S_jk(x) = int_0^x phi_j' phi_k' ds`` at each x, by a Gauss rule on ``[0, x_i]``.

    Returns
    -------
    ndarray, shape (m, n, n)
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))
    m = points or _points_for(basis.beta_l, 2.0)
    t, w = _leggauss(m)
    s = 0.5 * x[:, None] * (t[None, :] + 1.0)           # (len(x), m)
    weights = 0.5 * x[:, None] * w[None, :]             # (len(x), m)
    dphi = basis.shapes(s.ravel(), 1).reshape(basis.n, x.size, m)
    return np.einsum("ip,jip,kip->ijk", weights, dphi, dphi, optimize=True)


def linear_root_stiffness(EI: float, length: float) -> float:
    """Root spring ``3 EI / l`` (N m/rad) of the 'linear' basis ``phi = x``.

    ``EI int phi''^2`` vanishes for ``phi = x``, so Damaren's Lemma 2 model is a rigid link on a lumped
    torsional spring at its root; ``3 EI / l`` gives the cantilever's static tip-force stiffness
    (tip deflection ``F l^3 / (3 EI)``).
    """
    return 3.0 * EI / length


def _stiffness(basis: ModalBasis, EI: float, ddphi: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``Kee = EI int phi_j'' phi_k''`` (n, n); the lumped root spring for 'linear'."""
    if basis.kind == "linear":
        return np.full((basis.n, basis.n), linear_root_stiffness(EI, basis.length))
    return EI * (ddphi * w) @ ddphi.T


def modal_integrals(basis: ModalBasis, mass_per_length: float, EI: float) -> ModalIntegrals:
    """All modal integrals of one uniform link (docs/conventions.md table).

    Parameters
    ----------
    basis : ModalBasis
    mass_per_length : float
        rho (kg/m).
    EI : float
        Bending stiffness (N m^2).

    Returns
    -------
    ModalIntegrals
        Evaluated by Gauss-Legendre quadrature with ``24 + 1.5 max(beta l)`` points (nested rule of
        the same order for ``S``); about 1e-14 relative for smooth modes.
    """
    rho, l, n = float(mass_per_length), basis.length, basis.n
    x, w = gauss_points(l, _points_for(basis.beta_l, 2.0))
    rw = rho * w
    phi, ddphi = basis.shapes(x), basis.shapes(x, 2)
    S = foreshortening_matrix(basis, x)                  # (m, n, n)
    S_flat = S.reshape(x.size, n * n)
    tip = basis.shapes([l])[:, 0]
    dtip = basis.shapes([l], 1)[:, 0]
    return ModalIntegrals(
        mass=rho * l,
        first_moment=rho * l**2 / 2,
        second_moment=rho * l**3 / 3,
        P=phi @ rw,
        H=phi @ (rw * x),
        Mee=(phi * rw) @ phi.T,
        Kee=_stiffness(basis, EI, ddphi, w),
        phi_tip=tip,
        dphi_tip=dtip,
        S_tip=foreshortening_matrix(basis, [l])[0],
        G1=np.einsum("i,ijk->jk", rw, S),
        G2=np.einsum("i,ijk->jk", rw * x, S),
        G3=((S_flat * rw[:, None]).T @ phi.T).reshape(n, n, n),
        G4=((S_flat * rw[:, None]).T @ S_flat).reshape(n, n, n, n),
    )
