"""Morris & Madani (1995) two-link method: rigid closed forms and per-link flexible state space.

* :class:`MorrisArm`: the paper's parameters (l, EI, m1, m2, m_m, m_t, d_m, d_t) read from a
  two-link :class:`~flexarm.spec.ArmSpec`.
* :func:`printed_rigid_terms`: eq. 34-38 exactly as printed (D, h, c).
* :func:`rigid_terms`: the corrected closed form, equal to the engine's rigid limit
  (``flexarm.dynamics`` on the arm with ``modes = 0``) to round-off; :func:`rigid_spec` builds
  that arm (spheres' inertias 2/5 m d^2 filled in).
* :class:`LinkStateSpace` / :func:`link_state_space`: eq. 43-55 for one link (normalised masses
  and stiffnesses, b_ij, c_j, static offset u_0j), with impulse and forced responses.
* :func:`correct_curve`: Morris's correction factor (eq. 5-8) applied to any deflection curve,
  vectorised over time (the dynamic responses of Figs. 4, 6 and the superposition of Fig. 8).
* :func:`double_impulse_sets`: the torque sets 1-11 of Figs. 5 and 7 and the cancelling delay.

Derivations and the differences from the print: docs/morris.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
import scipy.optimize
import scipy.signal

from flexarm.link.beam import ModalBasis, make_basis, modal_integrals
from flexarm.errors import ModelError, OptionError
from flexarm.arm.spec import ArmSpec, Payload, TipBody
from flexarm.link.statics import linear_deflection

__all__ = [
    "MorrisArm", "RigidTerms", "printed_rigid_terms", "rigid_terms", "rigid_spec", "sphere_inertia",
    "LinkStateSpace", "link_state_space", "CorrectedCurve", "correct_curve",
    "DoubleImpulseSets", "double_impulse_sets", "corrected_tip_history",
]


# ============================================================================================
# The paper's parameters
# ============================================================================================
def sphere_inertia(mass: float, radius: float) -> float:
    """Rotary inertia of a solid sphere about its centre, ``2/5 m d^2`` (kg m^2)."""
    return 0.4 * mass * radius * radius


@dataclass(frozen=True)
class MorrisArm:
    """Two-link arm in the paper's symbols (SI units).

    l1, l2, EI1, EI2 : lengths (m) and flexural stiffnesses (N m^2); m1, m2 : link masses (kg);
    mm : actuator of joint 2 at link 1's tip (link 1's tip body + joint 2's stator); mt : payload;
    dm, dt : their radii (link 1's ``[link.tip].radius``, ``[payload].radius``);
    Jm, Jt : their rotary inertias (given inertias, else the sphere's ``2/5 m d^2``);
    gravity : (2,) m/s^2, world frame.
    """

    l1: float
    l2: float
    EI1: float
    EI2: float
    m1: float
    m2: float
    mm: float
    mt: float
    dm: float
    dt: float
    Jm: float
    Jt: float
    gravity: tuple[float, float]

    @property
    def g(self) -> float:
        """|g| (m/s^2)."""
        return float(math.hypot(*self.gravity))

    @classmethod
    def from_spec(cls, spec: ArmSpec) -> "MorrisArm":
        """Read the paper's parameters from a two-link arm (rotors are left out of the closed form)."""
        if spec.n_links != 2:
            raise ModelError(f"the Morris & Madani method needs a two-link arm, got {spec.n_links} links")
        link1, link2 = spec.links
        tip = link1.tip or TipBody()
        stator_mass = link2.motor.stator_mass if link2.motor else 0.0
        stator_inertia = link2.motor.stator_inertia if link2.motor else 0.0
        mm = tip.mass + stator_mass
        given_m = tip.inertia + stator_inertia
        payload = spec.payload or Payload()
        return cls(l1=link1.length, l2=link2.length, EI1=link1.EI, EI2=link2.EI, m1=link1.mass,
                   m2=link2.mass, mm=mm, mt=payload.mass, dm=tip.radius, dt=payload.radius,
                   Jm=given_m if given_m > 0 else sphere_inertia(mm, tip.radius),
                   Jt=payload.inertia if payload.inertia > 0 else sphere_inertia(payload.mass, payload.radius),
                   gravity=tuple(float(g) for g in spec.gravity))


def rigid_spec(spec: ArmSpec) -> ArmSpec:
    """The arm with rigid links (``modes = 0``) and each sphere's inertia ``2/5 m d^2`` filled in
    where a radius is given without an inertia: the engine's counterpart of the closed form."""
    links = [replace(link, modes=0) for link in spec.links]
    tip = links[0].tip
    if tip is not None and tip.inertia == 0.0 and tip.radius > 0.0:
        links[0] = replace(links[0], tip=replace(tip, inertia=sphere_inertia(tip.mass, tip.radius)))
    payload = spec.payload
    if payload is not None and payload.inertia == 0.0 and payload.radius > 0.0:
        payload = replace(payload, inertia=sphere_inertia(payload.mass, payload.radius))
    return replace(spec, links=tuple(links), payload=payload)


# ============================================================================================
# Rigid two-link dynamics, eq. 31-38
# ============================================================================================
@dataclass(frozen=True)
class RigidTerms:
    """``tau = D(theta) theta'' + h(theta, theta') + c(theta)`` (eq. 33): D (2, 2), h (2,), c (2,)."""

    D: np.ndarray
    h: np.ndarray
    c: np.ndarray

    def torque(self, acceleration) -> np.ndarray:
        """Joint torques (2,) for the accelerations (2,), eq. 33."""
        return self.D @ np.asarray(acceleration, float) + self.h + self.c


def _angles(theta, rate):
    th = np.asarray(theta, float).reshape(2)
    w = np.zeros(2) if rate is None else np.asarray(rate, float).reshape(2)
    return th, w


def printed_rigid_terms(arm: MorrisArm, theta, rate=None) -> RigidTerms:
    """Eq. 34-38 exactly as printed (one length ``l = l1``; ``m_4`` of eq. 38 read as ``m_t``;
    gravity magnitude ``g = |gravity|``, acting along -y as in the paper).

    Parameters
    ----------
    theta : (2,) joint angles (rad); rate : (2,) joint rates (rad/s), default 0.
    """
    th, w = _angles(theta, rate)
    l, g = arm.l1, arm.g
    m1, m2, mm, mt, dm, dt = arm.m1, arm.m2, arm.mm, arm.mt, arm.dm, arm.dt
    c2 = math.cos(th[1])
    den1, den2 = 2 * m1 + mm, 2 * m2 + mt
    l2_ = l * l
    D11 = ((2 / 3 * m1**2 * l2_ + 2 / 5 * mm**2 * dm**2 + m1 * mm * (4 / 3 * l2_ + 4 / 5 * dm**2)) / den1
           + (m2**2 * (8 / 3 * l2_ + 2 * l2_ * c2) + mt**2 * (l2_ + 2 / 5 * dt**2)) / den2
           + m2 * mt * (13 / 3 * l2_ + l2_ * c2 + 4 / 5 * dt**2) / den2)                     # eq. 34
    D12 = (m2**2 * l2_ * (2 / 3 + c2) + 2 / 5 * mt**2 * dt**2
           + m2 * mt * (4 / 3 * l2_ + l2_ * c2 + 4 / 5 * dt**2)) / den2                        # eq. 35
    D22 = (2 / 3 * m2**2 * l2_ + 2 / 5 * mt**2 * dt**2 + m2 * mt * (4 / 3 * l2_ + 4 / 5 * dt**2)) / den2  # eq. 36
    b = m2 * (m2 + mt) * l2_ * math.sin(th[1]) / den2
    h = np.array([-b * (w[1] ** 2 + 2 * w[0] * w[1]), b * w[0] ** 2])                          # eq. 37
    a1 = m1 * (m1 + mm) / den1
    a2 = m2 * (m2 + mt) / den2
    c1 = g * l * (a1 * math.cos(th[0]) + a2 * math.cos(th[0] + th[1]) + (m2 + mt) * math.cos(th[0]))
    c = np.array([c1, -g * l * a2 * math.cos(th[0] + th[1])])                                # eq. 38
    return RigidTerms(np.array([[D11, D12], [D12, D22]]), h, c)


def rigid_terms(arm: MorrisArm, theta, rate=None) -> RigidTerms:
    """The corrected closed form of eq. 34-38 (uniform rods, point bodies with rotary inertias
    Jm at link 1's tip and Jt at link 2's tip, any gravity vector in the plane).

    With ``b = (m2/2 + mt) l1 l2``, ``I1 = m1 l1^2/3 + (mm + m2 + mt) l1^2 + Jm`` and
    ``I2 = m2 l2^2/3 + mt l2^2 + Jt``::

        D11 = I1 + I2 + 2 b cos th2,   D12 = I2 + b cos th2,   D22 = I2
        h   = b sin th2 (-(th2'^2 + 2 th1' th2'), th1'^2)
        c   = -(a1 (g x e1) + a2 (g x e12), a2 (g x e12)),  a1 = (m1/2 + mm + m2 + mt) l1,
              a2 = (m2/2 + mt) l2,  e = unit vector along the link, g x e = gx e_y - gy e_x

    (vertical plane, gravity (0, -g): ``c = g (a1 cos th1 + a2 cos th12, a2 cos th12)``).
    """
    th, w = _angles(theta, rate)
    m1, m2, mm, mt, l1, l2 = arm.m1, arm.m2, arm.mm, arm.mt, arm.l1, arm.l2
    b = (m2 / 2 + mt) * l1 * l2
    I1 = m1 * l1**2 / 3 + (mm + m2 + mt) * l1**2 + arm.Jm
    I2 = m2 * l2**2 / 3 + mt * l2**2 + arm.Jt
    c2, s2 = math.cos(th[1]), math.sin(th[1])
    D = np.array([[I1 + I2 + 2 * b * c2, I2 + b * c2], [I2 + b * c2, I2]])
    h = b * s2 * np.array([-(w[1] ** 2 + 2 * w[0] * w[1]), w[0] ** 2])
    gx, gy = arm.gravity
    a1, a2 = (m1 / 2 + mm + m2 + mt) * l1, (m2 / 2 + mt) * l2
    moment1 = gy * math.cos(th[0]) - gx * math.sin(th[0])
    moment12 = gy * math.cos(th[0] + th[1]) - gx * math.sin(th[0] + th[1])
    c = -np.array([a1 * moment1 + a2 * moment12, a2 * moment12])
    return RigidTerms(D, h, c)


# ============================================================================================
# Morris's correction factor on any deflection curve (eq. 5-8), vectorised over time
# ============================================================================================
@dataclass(frozen=True)
class CorrectedCurve:
    """The correction walk of eq. 5-8 at every time.

    nodes : (n+1, nt, 2) link-frame points ``(a_i, w(a_i))``; tip : (nt, 2) corrected tip
    ``(x_e, y_e)``; tip_angle : (nt,) ``arctan w'(x_e)`` (rad).
    """

    nodes: np.ndarray
    tip: np.ndarray
    tip_angle: np.ndarray


def correct_curve(curve: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], length: float,
                  sections: int, count: int) -> CorrectedCurve:
    """Morris's correction (eq. 5-8, the eq. 5 reading ``y_e = w(x_e)``) of ``count`` curves at once.

    ``curve(x)`` takes stations x (count,) (one per curve, m) and returns ``(w, w')`` there (count,)
    each. Section i spans ``[a_{i-1}, a_{i-1} + h]``, ``h = l/n``, ``L_i = sqrt(dw^2 + h^2)``,
    ``a_i = a_{i-1} + h - (L_i - h) h / L_i``; the tip is ``(a_n, w(a_n))`` (eq. 5-7).
    """
    if isinstance(sections, bool) or not isinstance(sections, (int, np.integer)) or sections < 1:
        raise OptionError("sections", sections, "expected an integer >= 1")
    h = length / sections
    a = np.zeros(count)
    w_a, _ = curve(a)
    xs, ys = [a], [w_a]
    for _ in range(sections):
        w_next, _ = curve(a + h)
        chord = np.hypot(h, w_next - w_a)
        a = a + h - (chord - h) * h / chord
        w_a, slope = curve(a)
        xs.append(a)
        ys.append(w_a)
    nodes = np.stack([np.array(xs), np.array(ys)], axis=-1)
    return CorrectedCurve(nodes=nodes, tip=nodes[-1].copy(), tip_angle=np.arctan(slope))


# ============================================================================================
# Per-link flexible state space, eq. 43-55
# ============================================================================================
@dataclass(frozen=True, eq=False)
class LinkStateSpace:
    """One link's flexible sub-system (eq. 44-46): ``x' = A x + B tau``, ``u(x) = C(x) x + u_0(x)``.

    State ``(q_1, q_1', ..., q_n, q_n')`` (eq. 45). Clamped-free shapes phi_i (eq. 12, normalised
    ``(1/l) int phi^2 = 1``, ``phi(l) > 0``) on a link of length l, EI, mass per length rho,
    carrying a tip mass m_l (link 1: mm + m2 + mt, eq. 47; link 2: mt).

    Attributes
    ----------
    link : int (1 or 2); length, EI, mass_per_length, tip_mass, g : floats (SI)
    basis : ModalBasis
    mass : (n,) ``m_i = int (rho + m_l delta(x - l)) phi_i^2`` (eq. 47, kg)
    stiffness : (n,) ``k_i = EI int phi_i''^2`` (eq. 48, N/m)
    omega : (n,) ``sqrt(k_i / m_i)`` (rad/s)
    damping : c_j (N s/m); damping ratio of mode i ``c / (2 m_i omega_i)``
    inertia : ``J = int (rho + m_l delta(x - l)) x^2`` (kg m^2), the link's rigid inertia
    forcing : (n,) b_i (1/(kg m)) = ``-int (rho + m_l delta(x - l)) x phi_i / (m_i J)``: the torque
        tau accelerates the link as a rigid body (theta'' = tau / J), whose inertial load
        ``-(rho + m_l delta) x theta''`` drives the clamped modes (replaces the printed
        ``b = -phi(l)/k``, eq. 49, dimensionally wrong; docs/morris.md)
    """

    link: int
    length: float
    EI: float
    mass_per_length: float
    tip_mass: float
    g: float
    basis: ModalBasis
    mass: np.ndarray
    stiffness: np.ndarray
    omega: np.ndarray
    damping: float
    inertia: float
    forcing: np.ndarray

    @property
    def n_modes(self) -> int:
        return self.basis.n

    @property
    def damping_ratios(self) -> np.ndarray:
        """(n,) ``c / (2 m_i omega_i)``."""
        return self.damping / (2.0 * self.mass * self.omega)

    @property
    def A(self) -> np.ndarray:
        """(2n, 2n) block-diagonal ``[[0, 1], [-omega_i^2, -c/m_i]]`` (eq. 45)."""
        n = self.n_modes
        A = np.zeros((2 * n, 2 * n))
        for i in range(n):
            A[2 * i, 2 * i + 1] = 1.0
            A[2 * i + 1, 2 * i] = -self.omega[i] ** 2
            A[2 * i + 1, 2 * i + 1] = -self.damping / self.mass[i]
        return A

    @property
    def B(self) -> np.ndarray:
        """(2n, 1) ``(0, b_1, 0, b_2, ...)`` (eq. 45)."""
        B = np.zeros((2 * self.n_modes, 1))
        B[1::2, 0] = self.forcing
        return B

    def C(self, x) -> np.ndarray:
        """(m, 2n) rows ``(phi_1(x), 0, phi_2(x), 0, ...)`` at stations x (m,) (eq. 45, 50, 53)."""
        phi = self.basis.shapes(np.atleast_1d(np.asarray(x, float)))
        C = np.zeros((phi.shape[1], 2 * self.n_modes))
        C[:, 0::2] = phi.T
        return C

    def static_offset(self, x) -> tuple[np.ndarray, np.ndarray]:
        """``u_0(x)`` and ``u_0'(x)`` (eq. 51, 54: self-weight and tip mass, link horizontal)."""
        xs = np.clip(np.atleast_1d(np.asarray(x, float)), 0.0, self.length)
        sol = linear_deflection(self.length, self.EI, q=self.mass_per_length * self.g,
                                P=self.tip_mass * self.g, x=xs)
        return sol.w, sol.slope

    def curve(self, states: np.ndarray, offset_scale=1.0):
        """The deflection curve ``x -> (u, u')`` at every time: ``states`` (nt, 2n); ``offset_scale``
        (nt,) or scalar multiplies u_0 (1: the paper's fixed offset)."""
        q = states[:, 0::2]

        def at(x):
            phi = self.basis.shapes(x)                  # (n, nt)
            dphi = self.basis.shapes(x, 1)
            w0, dw0 = self.static_offset(x)
            return (np.einsum("it,ti->t", phi, q) + offset_scale * w0,
                    np.einsum("it,ti->t", dphi, q) + offset_scale * dw0)

        return at

    def impulse_response(self, t, impulse: float = 1.0) -> np.ndarray:
        """States (nt, 2n) after a torque impulse (N m s) at t = 0 from rest: ``q_i' (0+) = b_i P``."""
        t = np.asarray(t, float)
        q = np.zeros((t.size, 2 * self.n_modes))
        for i in range(self.n_modes):
            z = self.damping_ratios[i]
            w = self.omega[i]
            wd = w * math.sqrt(max(1.0 - z * z, 0.0))
            v0 = self.forcing[i] * impulse
            decay = np.exp(-z * w * t)
            q[:, 2 * i] = v0 * decay * np.sin(wd * t) / wd
            q[:, 2 * i + 1] = v0 * decay * (np.cos(wd * t) - z * w / wd * np.sin(wd * t))
        return q

    def forced_response(self, t, torque) -> np.ndarray:
        """States (nt, 2n) from rest under the torque history (nt,) N m on the uniform grid t
        (eq. 52, 55; first-order hold between samples)."""
        t = np.asarray(t, float)
        system = scipy.signal.StateSpace(self.A, self.B, np.eye(2 * self.n_modes),
                                         np.zeros((2 * self.n_modes, 1)))
        _, _, x = scipy.signal.lsim(system, np.asarray(torque, float), t)
        return np.atleast_2d(x).reshape(t.size, -1)

    def tip_deflection(self, states: np.ndarray) -> np.ndarray:
        """Uncorrected tip deflection ``u(l, t) = C(l) x + u_0(l)`` (nt,) (eq. 52 at x = l)."""
        return states @ self.C([self.length])[0] + self.static_offset([self.length])[0][0]


def link_state_space(spec: ArmSpec, link: int, modes: int | None = None,
                     damping_ratio: float | None = None) -> LinkStateSpace:
    """The flexible sub-system of link 1 or 2 of a two-link arm (eq. 47-49, 51, 53-54).

    Parameters
    ----------
    link : 1 or 2
    modes : number of clamped-free modes (default: the link's ``modes``, at least 1; paper: 3)
    damping_ratio : damping ratio of mode 1 that fixes c_j = 2 zeta sqrt(k_1 m_1) (default: the
        link's ``damping_ratio``); the higher modes get ``c_j / (2 m_i omega_i)`` (eq. 44).
    """
    arm = MorrisArm.from_spec(spec)
    if link not in (1, 2):
        raise OptionError("link", link, "expected 1 or 2")
    spec_link = spec.links[link - 1]
    n = max(1, spec_link.modes) if modes is None else int(modes)
    if n < 1:
        raise OptionError("modes", modes, "expected an integer >= 1")
    zeta = spec_link.damping_ratio if damping_ratio is None else float(damping_ratio)
    if not (math.isfinite(zeta) and 0.0 <= zeta < 1.0):
        raise OptionError("damping_ratio", damping_ratio, "expected a number in [0, 1)")
    l, EI = spec_link.length, spec_link.EI
    rho = spec_link.mass / l
    m_l = arm.mm + arm.m2 + arm.mt if link == 1 else arm.mt
    basis = make_basis("clamped-free", n, l)
    mi = modal_integrals(basis, rho, EI)
    tip = np.asarray(mi.phi_tip)
    mass = np.diag(mi.Mee) + m_l * tip**2                                   # eq. 47
    stiffness = np.diag(mi.Kee).copy()                                       # eq. 48
    omega = np.sqrt(stiffness / mass)
    inertia = mi.second_moment + m_l * l * l
    forcing = -(np.asarray(mi.H) + m_l * l * tip) / (mass * inertia)        # replaces eq. 49
    damping = 2.0 * zeta * math.sqrt(stiffness[0] * mass[0])
    return LinkStateSpace(link=link, length=l, EI=EI, mass_per_length=rho, tip_mass=m_l, g=arm.g,
                          basis=basis, mass=mass, stiffness=stiffness, omega=omega, damping=damping,
                          inertia=inertia, forcing=forcing)


def corrected_tip_history(system: LinkStateSpace, states: np.ndarray, sections: int,
                          offset_scale=1.0) -> CorrectedCurve:
    """Morris's correction of the link's deflection curve at every time (Figs. 4, 6)."""
    return correct_curve(system.curve(states, offset_scale), system.length, sections, states.shape[0])


# ============================================================================================
# Double impulses (Figs. 5, 7)
# ============================================================================================
@dataclass(frozen=True)
class DoubleImpulseSets:
    """Torque sets 1..k: two equal impulses P a delay d_k apart on one link's state space.

    delays : (k,) s; residual : (k,) mode-1 amplitude after the second impulse over that of one
    impulse 2P; rms : (k,) RMS uncorrected tip vibration (about u_0) over ``window`` s after the
    second impulse, over that of one impulse 2P; t, tip : (nt,), (k, nt) tip vibration from the
    first impulse; period : damped first-mode period Td of this link (s); best : the 1-based set
    with the smallest residual; cancelling_delay : the delay in (0.3, 0.7) Td minimising the
    residual (s).
    """

    delays: np.ndarray
    residual: np.ndarray
    rms: np.ndarray
    t: np.ndarray
    tip: np.ndarray
    period: float
    best: int
    cancelling_delay: float


def _damped_period(system: LinkStateSpace) -> float:
    z = system.damping_ratios[0]
    return 2.0 * math.pi / (system.omega[0] * math.sqrt(1.0 - z * z))


def _two_impulses(system: LinkStateSpace, t: np.ndarray, delay: float, impulse: float) -> np.ndarray:
    """States (nt, 2n) for impulses P at 0 and at ``delay`` (superposed impulse responses)."""
    later = np.clip(t - delay, 0.0, None)
    return system.impulse_response(t, impulse) + (t >= delay)[:, None] * system.impulse_response(later, impulse)


def _mode1_residual(system: LinkStateSpace, delay: float) -> float:
    """|1 + e^{(zeta w - i w_d) d}| / 2: mode-1 amplitude after impulses at 0 and d over one of 2P."""
    z, w = system.damping_ratios[0], system.omega[0]
    wd = w * math.sqrt(1.0 - z * z)
    return abs(1.0 + np.exp((z * w - 1j * wd) * delay)) * math.exp(-z * w * delay) / 2.0


def double_impulse_sets(system: LinkStateSpace, impulse: float = 1.0, count: int = 11,
                        spacing: float | None = None, window_periods: float = 3.0,
                        samples_per_period: int = 200) -> DoubleImpulseSets:
    """Figs. 5, 7: torque sets k = 1..count with delays ``k x spacing`` (default: a tenth of this
    link's damped first-mode period Td, so that set 5 is the half period; pass link 1's Td/10
    to apply link 1's sets to link 2, as the paper's numbering implies)."""
    period = _damped_period(system)
    step = period / 10.0 if spacing is None else float(spacing)
    delays = step * np.arange(1, count + 1)
    dt = period / samples_per_period
    t = np.arange(0.0, delays[-1] + window_periods * period + dt / 2, dt)
    offset = system.tip_deflection(np.zeros((1, 2 * system.n_modes)))[0]
    single = system.tip_deflection(system.impulse_response(t, 2 * impulse)) - offset
    window = t <= window_periods * period
    base_rms = float(np.sqrt(np.mean(single[window] ** 2)))
    tips, rms = [], []
    for d in delays:
        tip = system.tip_deflection(_two_impulses(system, t, d, impulse)) - offset
        after = (t >= d) & (t <= d + window_periods * period)
        tips.append(tip)
        rms.append(float(np.sqrt(np.mean(tip[after] ** 2))) / base_rms)
    residual = np.array([_mode1_residual(system, d) for d in delays])
    opt = scipy.optimize.minimize_scalar(lambda d: _mode1_residual(system, d),
                                         bounds=(0.3 * period, 0.7 * period), method="bounded",
                                         options={"xatol": 1e-10 * period})
    return DoubleImpulseSets(delays=delays, residual=residual, rms=np.array(rms), t=t,
                             tip=np.array(tips), period=period, best=int(np.argmin(residual)) + 1,
                             cancelling_delay=float(opt.x))
