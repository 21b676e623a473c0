"""Free vibration of one clamped link (Morris & Madani 1995, §3 eq. 9-22) and shear deformation (§3.1
eq. 23-30), next to the exact Timoshenko cantilever.

Everything here is for one uniform link clamped at its root (joint locked), optionally carrying a
tip body. SI units; frequencies in rad/s. See docs/beam.md for the derivations and for what in the
paper's §3.1 is garbled and how it was resolved.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.interpolate import CubicSpline
from flexarm.link.roots import bracketed_root

from flexarm.link.beam import ModalBasis, gauss_points, make_basis
from flexarm.errors import ModelError
from flexarm.arm.spec import Section

__all__ = [
    "natural_frequencies",
    "link_basis",
    "FreeResponse",
    "modal_initial_conditions",
    "free_response",
    "section_area_and_moment",
    "morris_numerical_factor",
    "shear_coefficient",
    "shear_corrected_frequencies",
    "timoshenko_cantilever_frequencies",
]

Profile = Callable[[np.ndarray], np.ndarray] | np.ndarray | None


# --------------------------------------------------------------------------------------------
# Natural frequencies and the modal basis of a clamped link
# --------------------------------------------------------------------------------------------
def link_basis(n: int, length: float, mass_per_length: float, tip_mass: float = 0.0,
               tip_inertia: float = 0.0) -> ModalBasis:
    """Vibration modes of a clamped link: 'clamped-free', or 'clamped-tip' when a tip body is given.

    Parameters
    ----------
    n : int
        Number of modes.
    length, mass_per_length : float
        l (m) and rho (kg/m).
    tip_mass, tip_inertia : float
        m_t (kg) and J_t (kg m^2, about the tip point).
    """
    if tip_mass == 0 and tip_inertia == 0:
        return make_basis("clamped-free", n, length)
    return make_basis("clamped-tip", n, length, tip_mass / (mass_per_length * length),
                      tip_inertia / (mass_per_length * length**3))


def natural_frequencies(n: int, length: float, EI: float, mass_per_length: float,
                        tip_mass: float = 0.0, tip_inertia: float = 0.0) -> np.ndarray:
    """Natural frequencies of a clamped link, Morris & Madani eq. 16 (``beta^4 = rho omega^2 / EI``).

    Without a tip body the roots solve ``cos bl cosh bl = -1`` (eq. 16); a tip body adds the
    eigenvalue to the boundary conditions (the "extra eigenvalue" after eq. 22) and the roots solve
    the tip-body frequency equation of docs/beam.md.

    Returns
    -------
    ndarray, shape (n,)
        ``omega_j = (beta_j l)^2 sqrt(EI / (rho l^4))`` in rad/s, ascending.
    """
    basis = link_basis(n, length, mass_per_length, tip_mass, tip_inertia)
    return basis.beta**2 * np.sqrt(EI / mass_per_length)


# --------------------------------------------------------------------------------------------
# Free response by modal projection (eq. 17-22)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FreeResponse:
    """Free (damped) response of a clamped link.

    Attributes
    ----------
    x : ndarray, shape (m,)
        Positions along the link (m).
    t : ndarray, shape (k,)
        Times (s).
    deflection, slope, velocity : ndarray, shape (k, m)
        ``w(x, t)``, ``w'(x, t)``, ``dw/dt(x, t)`` (eq. 17-19 with damping and initial velocity).
    q, qdot : ndarray, shape (k, n)
        Modal coordinates and rates.
    q0, qdot0 : ndarray, shape (n,)
        Projected initial conditions (eq. 21 with the tip body).
    omega : ndarray, shape (n,)
        Undamped natural frequencies (rad/s).
    zeta : ndarray, shape (n,)
        Modal damping ratios.
    basis : ModalBasis
        The modes used.
    """

    x: np.ndarray
    t: np.ndarray
    deflection: np.ndarray
    slope: np.ndarray
    velocity: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    q0: np.ndarray
    qdot0: np.ndarray
    omega: np.ndarray
    zeta: np.ndarray
    basis: ModalBasis


def _profile_at(profile: Profile, x_samples, length: float, x: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Values of an initial profile at x, and its value and slope at the tip.

    A callable is evaluated directly (tip slope by a 4th-order one-sided difference); a sampled
    array is interpolated by a not-a-knot cubic spline through ``x_samples`` (default: uniform on
    ``[0, l]``).
    """
    if profile is None:
        return np.zeros_like(x), 0.0, 0.0
    if callable(profile):
        f = lambda s: np.asarray(profile(np.asarray(s, dtype=float)), dtype=float)  # noqa: E731
        h = 1e-3 * length
        ends = f(length - h * np.arange(5))
        slope = (25 * ends[0] - 48 * ends[1] + 36 * ends[2] - 16 * ends[3] + 3 * ends[4]) / (12 * h)
        return f(x) * np.ones_like(x), float(f(np.array([length]))[0]), float(slope)
    values = np.asarray(profile, dtype=float)
    xs = np.linspace(0.0, length, values.size) if x_samples is None else np.asarray(x_samples, float)
    if xs.shape != values.shape or values.size < 4:
        raise ModelError("sampled initial profile: need >= 4 samples and x_samples of the same shape")
    spline = CubicSpline(xs, values)
    return spline(x), float(spline(length)), float(spline(length, 1))


def modal_initial_conditions(basis: ModalBasis, mass_per_length: float, w0: Profile, v0: Profile = None,
                             tip_mass: float = 0.0, tip_inertia: float = 0.0,
                             x_samples=None) -> tuple[np.ndarray, np.ndarray]:
    """Project initial deflection and velocity on the modes (Morris & Madani eq. 21).

    ``q(0) = M^-1 b`` with ``b_j = int rho w0 phi_j + m_t w0(l) phi_j(l) + J_t w0'(l) phi_j'(l)`` and
    ``M`` the mass operator including the tip body (diagonal for the exact modes); this is the
    mass-weighted least-squares fit of ``w0`` by the modes.

    Parameters
    ----------
    basis : ModalBasis
    mass_per_length : float
    w0, v0 : callable or ndarray, shape (s,), or None
        Initial deflection (m) and velocity (m/s) along the link (None: zero).
    tip_mass, tip_inertia : float
        The tip body the modes were built for.
    x_samples : ndarray, shape (s,), optional
        Where sampled profiles were taken (default uniform on ``[0, l]``).

    Returns
    -------
    q0, qdot0 : ndarray, shape (n,)
    """
    l, rho = basis.length, mass_per_length
    x, w = gauss_points(l, 40 + 2 * basis.n + int(2 * np.nanmax(basis.beta_l, initial=0.0)))
    phi = basis.shapes(x)
    tip, dtip = basis.shapes([l])[:, 0], basis.shapes([l], 1)[:, 0]
    mass = rho * (phi * w) @ phi.T + tip_mass * np.outer(tip, tip) + tip_inertia * np.outer(dtip, dtip)
    out = []
    for profile in (w0, v0):
        values, at_tip, slope_tip = _profile_at(profile, x_samples, l, x)
        b = rho * phi @ (w * values) + tip_mass * at_tip * tip + tip_inertia * slope_tip * dtip
        out.append(np.linalg.solve(mass, b) if basis.n else np.zeros(0))
    return out[0], out[1]


def _modal_motion(q0, qdot0, omega, zeta, t) -> tuple[np.ndarray, np.ndarray]:
    """Underdamped modal motion ``q'' + 2 zeta omega q' + omega^2 q = 0``; shapes (k, n)."""
    wd = omega * np.sqrt(1.0 - zeta**2)
    tt = t[:, None]
    decay, c, s = np.exp(-zeta * omega * tt), np.cos(wd * tt), np.sin(wd * tt)
    q = decay * (q0 * c + (qdot0 + zeta * omega * q0) / wd * s)
    qdot = decay * (qdot0 * c - (omega**2 * q0 + zeta * omega * qdot0) / wd * s)
    return q, qdot


def free_response(w0: Profile, v0: Profile, x, t, *, length: float, EI: float, mass_per_length: float,
                  n_modes: int = 10, zeta=0.0, tip_mass: float = 0.0, tip_inertia: float = 0.0,
                  x_samples=None) -> FreeResponse:
    """Free response of a clamped link from an initial deflection and velocity (eq. 17-22).

    Generalises eq. 17-19 (which assume zero initial velocity and no damping) to
    ``q_j(t) = e^{-zeta w t} [q_j(0) cos w_d t + (qdot_j(0) + zeta w q_j(0)) / w_d sin w_d t]``,
    ``w_d = w sqrt(1 - zeta^2)``.

    Parameters
    ----------
    w0, v0 : callable or ndarray, shape (s,), or None
        Initial deflection and velocity along the link.
    x : array_like, shape (m,)
        Output positions in ``[0, l]``.
    t : array_like, shape (k,)
        Output times (s).
    length, EI, mass_per_length : float
    n_modes : int
        Number of modes kept.
    zeta : float or array_like, shape (n_modes,)
        Modal damping ratio(s), ``0 <= zeta < 1``.
    tip_mass, tip_inertia : float
        Tip body (kg, kg m^2); then the 'clamped-tip' modes are used.
    x_samples : array_like, shape (s,), optional
        Sample positions of array profiles.

    Returns
    -------
    FreeResponse
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))
    t = np.atleast_1d(np.asarray(t, dtype=float))
    zeta = np.broadcast_to(np.asarray(zeta, dtype=float), (n_modes,)).copy()
    if np.any(zeta < 0) or np.any(zeta >= 1):
        raise ModelError(f"damping ratio {zeta}: expected 0 <= zeta < 1")
    basis = link_basis(n_modes, length, mass_per_length, tip_mass, tip_inertia)
    omega = basis.beta**2 * np.sqrt(EI / mass_per_length)
    q0, qdot0 = modal_initial_conditions(basis, mass_per_length, w0, v0, tip_mass, tip_inertia, x_samples)
    q, qdot = _modal_motion(q0, qdot0, omega, zeta, t)
    phi, dphi = basis.shapes(x), basis.shapes(x, 1)
    return FreeResponse(x=x, t=t, deflection=q @ phi, slope=q @ dphi, velocity=qdot @ phi, q=q,
                        qdot=qdot, q0=q0, qdot0=qdot0, omega=omega, zeta=zeta, basis=basis)


# --------------------------------------------------------------------------------------------
# Sections and shear factors (eq. 23-24)
# --------------------------------------------------------------------------------------------
def section_area_and_moment(section: Section) -> tuple[float, float]:
    """Area A (m^2) and second moment I (m^4) about the neutral axis (bending in the arm's plane)."""
    if section.shape == "rectangle":
        b, h = section.width, section.height
        return b * h, b * h**3 / 12.0
    if section.shape == "circle":
        d = section.diameter
        return np.pi * d**2 / 4.0, np.pi * d**4 / 64.0
    if section.shape == "tube":
        d, di = section.diameter, section.inner_diameter
        return np.pi * (d**2 - di**2) / 4.0, np.pi * (d**4 - di**4) / 64.0
    raise ModelError(f"section shape {section.shape!r}: expected rectangle, circle or tube")


def morris_numerical_factor(section: Section) -> float:
    """Morris & Madani's numerical factor ``K = A Q / (I d)`` at the neutral axis (eq. 23).

    ``Q`` is the first moment of the area beyond the neutral axis and ``d`` the width there, so K is
    the ratio of the peak (neutral-axis) shear stress to the mean ``V / A``: 3/2 for a rectangle
    (the paper's eq. 24 prints "3d/2"; K is dimensionless), 4/3 for a circle,
    ``(4/3)(R^2 + R r + r^2)/(R^2 + r^2)`` for a tube (-> 2 for a thin wall).

    Returns
    -------
    float
        K (dimensionless). Timoshenko's shear coefficient of the neutral-axis theory is ``1 / K``.
    """
    if section.shape == "rectangle":
        return 1.5
    if section.shape == "circle":
        return 4.0 / 3.0
    if section.shape == "tube":
        R, r = section.diameter / 2.0, section.inner_diameter / 2.0
        return 4.0 / 3.0 * (R * R + R * r + r * r) / (R * R + r * r)
    raise ModelError(f"section shape {section.shape!r}: expected rectangle, circle or tube")


def shear_coefficient(section: Section, poisson: float = 0.3, method: str = "cowper") -> float:
    """Timoshenko shear coefficient kappa (shear stiffness ``kappa A G``).

    Parameters
    ----------
    section : Section
    poisson : float
        Poisson's ratio nu (used by 'cowper').
    method : {'cowper', 'morris'}
        'cowper': Cowper (1966): rectangle ``10(1+nu)/(12+11nu)``, circle ``6(1+nu)/(7+6nu)``, tube
        ``6(1+nu)(1+m^2)^2 / ((7+6nu)(1+m^2)^2 + (20+12nu)m^2)``, ``m = d_i/d``.
        'morris': ``1 / K`` with K of :func:`morris_numerical_factor` (2/3, 3/4, ...), the
        neutral-axis value of Timoshenko's first theory that eq. 23-25 rest on.

    Returns
    -------
    float
    """
    if method == "morris":
        return 1.0 / morris_numerical_factor(section)
    if method != "cowper":
        raise ModelError(f"shear coefficient method {method!r}: expected 'cowper' or 'morris'")
    nu = poisson
    if section.shape == "rectangle":
        return 10 * (1 + nu) / (12 + 11 * nu)
    if section.shape == "circle":
        return 6 * (1 + nu) / (7 + 6 * nu)
    if section.shape == "tube":
        m2 = (section.inner_diameter / section.diameter) ** 2
        return 6 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)
    raise ModelError(f"section shape {section.shape!r}: expected rectangle, circle or tube")


def shear_corrected_frequencies(omega, beta, EI: float, shear_stiffness: float) -> np.ndarray:
    """Morris & Madani eq. 29: ``omega_c = omega (1 - (1/2) EI beta^2 / (kappa A G))``.

    First-order shear correction of a beam whose modes are sinusoidal (exact to first order for
    a simply supported beam); it leaves out rotary inertia. See docs/beam.md for its error on
    a cantilever.

    Parameters
    ----------
    omega, beta : array_like, shape (n,)
        Euler-Bernoulli frequencies (rad/s) and wave numbers (1/m).
    EI : float
    shear_stiffness : float
        ``kappa A G`` (N).

    Returns
    -------
    ndarray, shape (n,)
    """
    omega, beta = np.asarray(omega, dtype=float), np.asarray(beta, dtype=float)
    return omega * (1.0 - 0.5 * EI * beta**2 / shear_stiffness)


# --------------------------------------------------------------------------------------------
# Exact Timoshenko cantilever
# --------------------------------------------------------------------------------------------
def _timoshenko_matrix(b: float, r2: float, s2: float) -> np.ndarray:
    """Clamped-free boundary matrix (4, 4) of the Timoshenko beam at ``b^2 = rho omega^2 l^4 / EI``.

    Solutions ``e^{lam xi}`` (xi = x/l) of ``lam^4 + b^2 (r2 + s2) lam^2 - b^2 (1 - b^2 r2 s2) = 0``;
    the rotation (times l) of each is ``psi = (lam^2 + b^2 s2) / lam * w``. Below the cut-off
    ``b^2 r2 s2 < 1`` the pair ``lam = +-alpha`` is written as ``e^{-alpha xi}, e^{alpha (xi - 1)}``
    (bounded); above it, as ``cos, sin``. Rows: ``w(0), psi(0), psi'(1), (w'(1) - psi(1)) / s2``;
    the shear row is divided by s2 analytically (``w' - psi = b^2 s2 w / lam``), so it has no
    cancellation and the Euler-Bernoulli limit s2 = 0 is exact.
    """
    root = np.sqrt(b**4 * (r2 - s2) ** 2 + 4 * b**2)
    gamma = np.sqrt(0.5 * (b**2 * (r2 + s2) + root))
    alpha2 = 0.5 * (root - b**2 * (r2 + s2))
    pairs = [_exp_pair(np.sqrt(alpha2), b, s2) if alpha2 > 0 else _trig_pair(np.sqrt(-alpha2), b, s2),
             _trig_pair(gamma, b, s2)]
    return np.hstack(pairs)


def _exp_pair(alpha: float, b: float, s2: float) -> np.ndarray:
    """Boundary rows (4, 2) of ``e^{-alpha xi}`` and ``e^{alpha (xi - 1)}``."""
    e, k, v = np.exp(-alpha), (alpha**2 + b * b * s2) / alpha, b * b / alpha
    return np.array([[1.0, e],                                  # w(0)
                     [-k, k * e],                                # psi(0)
                     [alpha * k * e, alpha * k],                 # psi'(1)
                     [v * e, -v]])                               # (w'(1) - psi(1)) / s2


def _trig_pair(g: float, b: float, s2: float) -> np.ndarray:
    """Boundary rows (4, 2) of ``cos g xi`` and ``sin g xi`` (rotations ``k sin``, ``-k cos``)."""
    k, v, c, s = (b * b * s2 - g * g) / g, b * b / g, np.cos(g), np.sin(g)
    return np.array([[1.0, 0.0],
                     [0.0, -k],
                     [g * k * c, g * k * s],
                     [-v * s, v * c]])


def _timoshenko_det(b: float, r2: float, s2: float) -> float:
    return float(np.linalg.det(_timoshenko_matrix(b, r2, s2)))


def timoshenko_cantilever_frequencies(n: int, length: float, EI: float, mass_per_length: float,
                                      shear_stiffness: float, rotary_inertia: float) -> np.ndarray:
    """Exact natural frequencies of a uniform Timoshenko cantilever (clamped-free).

    Solves ``kappa A G (w'' - psi') + rho omega^2 w = 0``, ``EI psi'' + kappa A G (w' - psi) +
    rho r^2 omega^2 psi = 0`` with ``w = psi = 0`` at the root and ``EI psi' = kappa A G (w' - psi) = 0``
    at the tip, by a sign-change scan of the 4x4 boundary determinant in bounded functions.

    Parameters
    ----------
    n : int
        Number of frequencies.
    length, EI, mass_per_length : float
        l, EI, rho = density * A.
    shear_stiffness : float
        ``kappa A G`` (N); ``inf`` for no shear deformation.
    rotary_inertia : float
        Rotary inertia per length ``density * I = rho I / A`` (kg m); 0 to leave it out.

    Returns
    -------
    ndarray, shape (n,)
        omega (rad/s), ascending (both spectra, if any frequencies lie above the cut-off
        ``omega^2 = kappa A G / (density I)``).
    """
    r2 = rotary_inertia / (mass_per_length * length**2)
    s2 = EI / (shear_stiffness * length**2)
    big_b_cut = (r2 * s2) ** -0.25 if r2 * s2 > 0 else np.inf     # cut-off in B = sqrt(b)
    f = lambda B: _timoshenko_det(B * B, r2, s2)  # noqa: E731
    roots: list[float] = []
    start = 0.2
    while len(roots) < n:
        grid = np.arange(start, start + 4 * np.pi, 0.01)
        grid = grid[np.abs(grid / big_b_cut - 1.0) > 1e-9]
        values = np.array([f(B) for B in grid])
        for k in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0):
            if (grid[k] - big_b_cut) * (grid[k + 1] - big_b_cut) > 0:   # not across the cut-off
                roots.append(bracketed_root(f, grid[k], grid[k + 1], xtol=1e-14))
        start = grid[-1]
    big_b = np.sort(np.array(roots))[:n]
    return big_b**2 * np.sqrt(EI / (mass_per_length * length**4))
