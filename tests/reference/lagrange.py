"""Independent Lagrangian reference formulation of the planar flexible arm (tracker issue #3).

This module exists to hold the fast recursive engine (``model``/``rnea``/``dynamics``) to
account. It shares nothing with it except the physics definition of docs/conventions.md and
the mode shapes of :func:`flexarm.link.beam.make_basis` (``ModalBasis.shapes`` only: no modal
integrals, no foreshortening helper).

Method
------
Each link is replaced by Gauss-Legendre mass points (weights x rho). The world position of every
mass point, of every tip body and the absolute angle of every rotating body are evaluated
directly from the kinematic definition (chain of frames ``p_{i+1} = p_i + R(phi_i) d_i``,
``phi_{i+1} = phi_i + alpha_i + theta_{i+1}``; point ``p_i + R(phi_i) (x + u(x), w(x))``,
``u(x) = -1/2 q^T S(x) q``, ``S(x)`` by its own Gauss rule on ``[0, x]``), written once over a
small forward-mode jet number type :class:`Jet`. A jet carries, for every quantity f(q(s, t)),

- its value,
- first derivatives ``df/ds_k`` along K directions (the unit vectors e_1..e_nq of q, then v),
- mixed second derivatives ``d^2 f/(ds_k dt)`` with the v direction for the last m of them.

Seeding ``q(s, t) = q + sum_k s_k e_k + t v`` therefore gives, exactly (no differencing):

- ``J[:, k]`` = d1[k] (the Jacobian of every point),
- ``J v`` = d1[v] (point velocities),
- ``Jdot[:, k] = d/dt J[:, k]`` = d2[k] and ``Jdot v`` = d2[v].

d'Alembert / Lagrange for a system of particles and rigid rotations then gives

- ``M = sum m_k J_k^T J_k + sum I_b J_b^T J_b``,
- ``C = sum m_k J_k^T Jdot_k + sum I_b J_b^T Jdot_b`` (it is the Christoffel Coriolis matrix,
  ``Mdot = C + C^T``),
- ``h = C v - sum m_k J_k^T g + K q + D v``, ``ID(q, v, a) = M a + h``,
- ``T = 1/2 sum m |p_dot|^2 + 1/2 sum I angle_dot^2``, ``V_e = 1/2 q^T K q``,
  ``V_g = -sum m g . p``,

with ``K = blockdiag(EI int phi'' phi''^T)`` (for the 'linear' basis ``phi = x``, where this
vanishes, the lumped root spring ``3 EI / l`` of flexarm.link.beam) and the modal damping
``D = diag(2 zeta sqrt(K_jj Mee_jj))``, ``Mee_jj = int rho phi_j^2`` (own quadrature).

Bodies (docs/conventions.md): at each link tip a point mass with rotary inertia about the
absolute tip angle ``phi_i + alpha_i`` (the link's tip body, the next joint's stator (rotor mass
included) and, on the last link, the payload); the rotor of motor k turns with
``psi_k = phi_{k-1} + alpha_{k-1} + N_k theta_k`` (``psi_1 = N_1 theta_1``) in the complete
model, ``N_k theta_k`` in the approximate model (only ``1/2 N_k^2 J_r theta_k'^2``). The stator
of motor 1 sits on the fixed base and does not enter.

General chains (Bascetta et al. section 2): a joint is revolute (``phi_i = mount + beta_i +
theta_i``) or prismatic (the root moves by ``d_i`` along the mounting frame's x axis, ``phi_i =
mount + beta_i``), where ``mount = phi_{i-1} + alpha_{i-1}`` (0 for the first body) and
``beta_i`` the fixed joint angle; a prismatic joint's rotor turns with ``mount + N_i d_i``
(N in rad/m). A root body is a point mass at the root point and a rotary inertia about
``phi_i``. A flexible base is a first body with no joint (``phi_0 = beta_0``, fixed root at the
origin) whose tip carries joint 1 (and the stator of motor 1, and ``psi_1 = phi_0 + alpha_0 +
N_1 theta_1``); its elastic coordinates follow the joint coordinates in q.

A prescribed base motion (the arm on a vehicle) is entered as three more coordinates in front
of q, ``b = (X, Y, Phi)``: the chain starts at the world point (X, Y) with the mounting angle
Phi. The jets over ``(b, q)`` give the extended ``M_ext``, ``(C v)_ext`` and gravity force; the
arm's rows with ``b'' `` given are its equations of motion on the moving base, and the base's
rows are the generalised forces (Fx, Fy, moment about (X, Y)) the base exerts on the arm.
Methods take ``base = (position (3,), velocity (3,), acceleration (3,))`` or None (fixed).

Speed is not a goal (a 5-link, 10-mode arm takes about 10 ms per call on one core).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm.link.beam import make_basis
from flexarm.errors import ModelError
from flexarm.arm.spec import ArmSpec

__all__ = ["Jet", "LagrangianArm", "LagrangeEnergy", "seed_jet"]

MOTOR_MODELS = ("complete", "approximate")


# --------------------------------------------------------------------------------------------
# Forward-mode jets
# --------------------------------------------------------------------------------------------
def _lift(arr: np.ndarray, ndim: int) -> np.ndarray:
    """Insert singleton axes after the direction axis so the trailing shape has ``ndim`` dims."""
    extra = ndim - (arr.ndim - 1)
    if extra <= 0:
        return arr
    return arr.reshape(arr.shape[:1] + (1,) * extra + arr.shape[1:])


class Jet:
    """Truncated Taylor number: value, K first derivatives, m mixed second derivatives.

    ``val`` has shape S, ``d1`` shape (K,) + S, ``d2`` shape (m,) + S; the last of the K
    directions is the "time" direction v and ``d2[i]`` is the mixed derivative of direction
    ``K - m + i`` with v (so ``d2[-1]`` is the second derivative along v when m >= 1).
    Supports + - * with jets and constants (numpy broadcasting over S), cos, sin, sums over the
    trailing axes, linear maps and indexing of the trailing axes.
    """

    __slots__ = ("val", "d1", "d2")
    __array_priority__ = 1000  # numpy defers to our reflected operators

    def __init__(self, val, d1, d2):
        self.val = np.asarray(val, dtype=float)
        self.d1 = np.asarray(d1, dtype=float)
        self.d2 = np.asarray(d2, dtype=float)

    # -- structure -----------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        return self.val.shape

    @property
    def K(self) -> int:
        return self.d1.shape[0]

    @property
    def m(self) -> int:
        return self.d2.shape[0]

    def _aligned(self, ndim: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.val, _lift(self.d1, ndim), _lift(self.d2, ndim)

    def __getitem__(self, idx) -> Jet:
        if not isinstance(idx, tuple):
            idx = (idx,)
        full = (slice(None),) + idx
        return Jet(self.val[idx], self.d1[full], self.d2[full])

    def reshape(self, *shape) -> Jet:
        if len(shape) == 1 and isinstance(shape[0], tuple):
            shape = shape[0]
        return Jet(self.val.reshape(shape), self.d1.reshape((self.K,) + tuple(shape)),
                   self.d2.reshape((self.m,) + tuple(shape)))

    def sum(self, axis: int = -1) -> Jet:
        """Sum over one trailing axis (negative axis counted from the end)."""
        if axis >= 0:
            axis = axis - self.val.ndim
        return Jet(self.val.sum(axis), self.d1.sum(axis), self.d2.sum(axis))

    def lin(self, A: np.ndarray) -> Jet:
        """Linear map on the last axis: ``out[..., p] = sum_l self[..., l] A[l, p]``."""
        A = np.asarray(A, dtype=float)
        return Jet(self.val @ A, self.d1 @ A, self.d2 @ A)

    # -- arithmetic ----------------------------------------------------------------------
    def _binary_shape(self, other_shape) -> int:
        return max(self.val.ndim, len(other_shape))

    def __add__(self, other) -> Jet:
        if isinstance(other, Jet):
            nd = self._binary_shape(other.shape)
            a0, a1, a2 = self._aligned(nd)
            b0, b1, b2 = other._aligned(nd)
            return Jet(a0 + b0, a1 + b1, a2 + b2)
        c = np.asarray(other, dtype=float)
        val = self.val + c
        return Jet(val, np.broadcast_to(_lift(self.d1, val.ndim), (self.K,) + val.shape),
                   np.broadcast_to(_lift(self.d2, val.ndim), (self.m,) + val.shape))

    __radd__ = __add__

    def __neg__(self) -> Jet:
        return Jet(-self.val, -self.d1, -self.d2)

    def __sub__(self, other) -> Jet:
        return self + (-other)

    def __rsub__(self, other) -> Jet:
        return (-self) + other

    def __mul__(self, other) -> Jet:
        if isinstance(other, Jet):
            nd = self._binary_shape(other.shape)
            a0, a1, a2 = self._aligned(nd)
            b0, b1, b2 = other._aligned(nd)
            K, m = a1.shape[0], a2.shape[0]
            d2 = a2 * b0 + a0 * b2
            if m:
                d2 = d2 + a1[K - m:] * b1[K - 1] + a1[K - 1] * b1[K - m:]
            return Jet(a0 * b0, a1 * b0 + a0 * b1, d2)
        c = np.asarray(other, dtype=float)
        nd = max(self.val.ndim, c.ndim)
        return Jet(self.val * c, _lift(self.d1, nd) * c, _lift(self.d2, nd) * c)

    __rmul__ = __mul__

    def _unary(self, f0: np.ndarray, f1: np.ndarray, f2: np.ndarray) -> Jet:
        """Chain rule with f(val), f'(val), f''(val)."""
        K, m = self.K, self.m
        d2 = f1 * self.d2
        if m:
            d2 = d2 + f2 * self.d1[K - m:] * self.d1[K - 1]
        return Jet(f0, f1 * self.d1, d2)

    def cos(self) -> Jet:
        c, s = np.cos(self.val), np.sin(self.val)
        return self._unary(c, -s, -c)

    def sin(self) -> Jet:
        c, s = np.cos(self.val), np.sin(self.val)
        return self._unary(s, c, -s)


def seed_jet(q: np.ndarray, v: np.ndarray | None, n_directions: int, n_mixed: int) -> Jet:
    """The jet of the coordinates themselves: ``q + sum_k s_k e_k + t v``.

    ``n_directions`` unit directions e_0.. e_{n_directions-1} (0 or len(q)) followed by the v
    direction; the mixed derivatives are kept for the last ``n_mixed`` of these directions.
    Second derivatives of q are zero (q is linear in s, t).
    """
    q = np.asarray(q, dtype=float)
    nq = q.size
    vv = np.zeros(nq) if v is None else np.asarray(v, dtype=float)
    d1 = np.concatenate([np.eye(nq)[:n_directions], vv[None, :]], axis=0)
    return Jet(q, d1, np.zeros((n_mixed, nq)))


# --------------------------------------------------------------------------------------------
# The arm
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LagrangeEnergy:
    """Kinetic, elastic and gravitational energy (J); ``total`` is their sum."""

    kinetic: float
    elastic: float
    gravitational: float

    @property
    def total(self) -> float:
        return self.kinetic + self.elastic + self.gravitational

    @property
    def potential(self) -> float:
        return self.elastic + self.gravitational


@dataclass(frozen=True)
class _LinkData:
    length: float
    rho: float
    n: int
    offset: int                 # index of the first elastic coordinate of this link in q
    x: np.ndarray               # (p,) quadrature nodes on [0, l]
    mass: np.ndarray            # (p,) rho * weights
    phi: np.ndarray             # (n, p) shapes at the nodes
    S_flat: np.ndarray          # (n, p*n): S_flat[l, k*n + j] = S_jl(x_k)
    phi_tip: np.ndarray         # (n,)
    dphi_tip: np.ndarray        # (n,)
    S_tip: np.ndarray           # (n, n)
    tip_mass: float             # total mass at the tip (tip body + next stator + payload)
    tip_inertia: float          # total rotary inertia at the tip
    basis: object
    kind: str                   # 'fixed' (the flexible base), 'revolute' or 'prismatic'
    joint: int                  # index in q of the joint coordinate (-1: the base)
    joint_angle: float          # fixed angle of the body axis from its mounting frame's x axis
    root_mass: float            # rigid body at the root (hub, carriage), moving with the body
    root_inertia: float
    rotor: float                # rotor inertia and ratio of the motor at this body's joint
    ratio: float


def _gauss(a: float, b: float, m: int) -> tuple[np.ndarray, np.ndarray]:
    t, w = np.polynomial.legendre.leggauss(m)
    return a + 0.5 * (b - a) * (t + 1.0), 0.5 * (b - a) * w


def _auto_points(beta_l: np.ndarray) -> int:
    """Gauss points for integrands that are products of up to four modes (plus x and S(x)).

    Such a product oscillates / decays with wave number at most ``4 max(beta l) / l``, i.e.
    ``2 max(beta l)`` on the standard interval [-1, 1]; a Gauss rule of m points is exact to
    degree 2m - 1 and the Chebyshev coefficients of ``e^{i w t}`` die off beyond degree ~|w|,
    so ``m = max(beta l) + margin`` is enough. Checked numerically in tests/test_lagrange.py.
    """
    finite = beta_l[np.isfinite(beta_l)] if beta_l.size else beta_l
    b_max = float(finite.max()) if finite.size else 0.0
    return int(np.ceil(28 + 1.25 * b_max))


class LagrangianArm:
    """Reference dynamics of an :class:`~flexarm.arm.spec.ArmSpec` by direct Lagrangian assembly.

    Parameters
    ----------
    spec : ArmSpec
    geometric_stiffening : bool
        Foreshortening ``u(x) = -1/2 q^T S(x) q`` on (True) or ``u = 0`` (False).
    motor_model : {'complete', 'approximate'}
        Rotor kinetic energy ``1/2 J_r psi'^2`` or ``1/2 N^2 J_r theta'^2``.
    n_quad : int, optional
        Gauss points per link (and for each nested rule on ``[0, x_k]``); default chosen from the
        highest mode wave number so that the integrals are exact to ~1e-14.

    All methods take NumPy vectors ``q``, ``v``, ``a`` of length ``nq`` (docs/conventions.md
    ordering). ``link`` indices are 0-based.
    """

    def __init__(self, spec: ArmSpec, geometric_stiffening: bool = True,
                 motor_model: str = "complete", n_quad: int | None = None):
        if motor_model not in MOTOR_MODELS:
            raise ModelError(f"motor model {motor_model!r}: expected one of {', '.join(MOTOR_MODELS)}")
        self.spec = spec
        self.geometric_stiffening = bool(geometric_stiffening)
        self.motor_model = motor_model
        self.n_links = spec.n_links
        self.nq = spec.nq
        g = np.asarray(spec.gravity, dtype=float)
        self.gravity = g if g.shape == (2,) else np.zeros(2)

        links = spec.links
        n = self.n_links
        offset = n
        data: list[_LinkData] = []
        K_blocks, D_diag = [], []
        # the bodies: the flexible base (no joint; i = -1) first, then the links
        chain = ([(-1, spec.base)] if spec.base is not None else []) + list(enumerate(links))
        for i, link in chain:
            tip_m, tip_I = 0.0, 0.0
            if link.tip is not None:
                tip_m += link.tip.mass
                tip_I += link.tip.inertia
            if i + 1 < n and links[i + 1].motor is not None:
                tip_m += links[i + 1].motor.stator_mass
                tip_I += links[i + 1].motor.stator_inertia
            if i == n - 1 and spec.payload is not None:
                tip_m += spec.payload.mass
                tip_I += spec.payload.inertia
            l, rho, nm = float(link.length), float(link.mass_per_length), int(link.modes)
            if link.mode_kind == "clamped-tip" and nm:
                if not rho > 0:
                    raise ModelError(f"link {i + 1}: mode_kind 'clamped-tip' needs a link with mass > 0")
                basis = make_basis("clamped-tip", nm, l, tip_m / (rho * l), tip_I / (rho * l**3))
            else:
                basis = make_basis(link.mode_kind, nm, l)
            m_pts = int(n_quad) if n_quad else _auto_points(np.asarray(basis.beta_l, dtype=float))
            x, w = _gauss(0.0, l, m_pts)
            phi = basis.shapes(x) if nm else np.zeros((0, m_pts))
            if nm:
                S = self._foreshortening(basis, x, m_pts)                      # (p, n, n)
                S_tip = self._foreshortening(basis, np.array([l]), m_pts)[0]
                phi_tip = basis.shapes([l])[:, 0]
                dphi_tip = basis.shapes([l], 1)[:, 0]
                if link.mode_kind == "linear":
                    # phi = x has phi'' = 0: the link is rigid on a lumped root spring chosen to
                    # give the cantilever's static tip stiffness, F = 3 EI w(l) / l^3 with
                    # w(l) = l q, i.e. K = 3 EI / l (flexarm.link.beam's definition of the basis).
                    Kl = np.full((nm, nm), 3.0 * link.EI / l)
                else:
                    ddphi = basis.shapes(x, 2)
                    Kl = link.EI * (ddphi * w) @ ddphi.T
                Mee_diag = rho * (phi**2 @ w)
                Kl = 0.5 * (Kl + Kl.T)
            else:
                S = np.zeros((m_pts, 0, 0))
                S_tip = np.zeros((0, 0))
                phi_tip = dphi_tip = np.zeros(0)
                Kl = np.zeros((0, 0))
                Mee_diag = np.zeros(0)
            # S_flat[l, k*n + j] = S[k, j, l]
            S_flat = np.transpose(S, (2, 0, 1)).reshape(nm, m_pts * nm)
            K_blocks.append(Kl)
            D_diag.append(2.0 * link.damping_ratio * np.sqrt(np.clip(np.diag(Kl) * Mee_diag, 0, None)))
            root = link.root if i >= 0 else None
            motor = link.motor if i >= 0 else None
            data.append(_LinkData(l, rho, nm, offset, x, rho * w, phi, S_flat, phi_tip, dphi_tip,
                                  S_tip, tip_m, tip_I, basis,
                                  kind="fixed" if i < 0 else link.joint, joint=i,
                                  joint_angle=float(link.joint_angle),
                                  root_mass=root.mass if root else 0.0,
                                  root_inertia=root.inertia if root else 0.0,
                                  rotor=motor.rotor_inertia if motor else 0.0,
                                  ratio=motor.gear_ratio if motor else 1.0))
            offset += nm
        self._links = data
        self.K = np.zeros((self.nq, self.nq))
        self.D = np.zeros((self.nq, self.nq))
        for ld, Kl, dd in zip(data, K_blocks, D_diag):
            sl = slice(ld.offset, ld.offset + ld.n)
            self.K[sl, sl] = Kl
            self.D[sl, sl] = np.diag(dd)

    # -- set-up helpers -------------------------------------------------------------------
    @staticmethod
    def _foreshortening(basis, x: np.ndarray, m_pts: int) -> np.ndarray:
        """``S_jk(x_i) = int_0^{x_i} phi_j' phi_k' ds`` by a Gauss rule of m_pts on each [0, x_i]."""
        t, w = np.polynomial.legendre.leggauss(m_pts)
        s = 0.5 * x[:, None] * (t[None, :] + 1.0)
        ws = 0.5 * x[:, None] * w[None, :]
        dphi = basis.shapes(s.ravel(), 1).reshape(basis.n, x.size, m_pts)
        return np.einsum("ip,jip,kip->ijk", ws, dphi, dphi)

    def _S_at(self, ld: _LinkData, x: np.ndarray) -> np.ndarray:
        m_pts = ld.x.size
        return self._foreshortening(ld.basis, x, m_pts)

    # -- kinematics -----------------------------------------------------------------------
    def _frames(self, qj: Jet, extra: dict[int, np.ndarray] | None = None, root=None):
        """Walk the chain from ``root`` = (x, y, angle) jets of the base frame (None: the
        origin, angle 0). Returns (particles, bodies, frames, extra_points).

        particles: list of (px, py, masses) with jets over the mass points;
        bodies: list of (angle jet, inertia) rigid rotations;
        frames: per link (origin x, origin y, phi, tip x, tip y, tip angle) jets (scalars), not
        for the flexible base;
        extra_points: for link -> x array, (px, py) jets at those stations.
        """
        particles, bodies, frames, extra_pts = [], [], [], {}
        zero = qj[0] * 0.0
        px0, py0, angle0 = (zero, zero, zero) if root is None else root
        phi_prev_tip = None   # absolute tip angle of the previous link
        for i, ld in enumerate(self._links):
            mount = angle0 if phi_prev_tip is None else phi_prev_tip  # the mounting frame's angle
            coord = qj[ld.joint] if ld.joint >= 0 else zero            # the joint coordinate
            if ld.kind == "prismatic":      # the root slides along the mounting frame's x axis
                px0 = px0 + coord * mount.cos()
                py0 = py0 + coord * mount.sin()
            phi = mount + ld.joint_angle + (coord if ld.kind == "revolute" else 0.0)
            # rotor of the motor at this joint (on the mounting frame; N in rad/m on a slide)
            if ld.rotor:
                psi = coord * ld.ratio if self.motor_model == "approximate" else mount + coord * ld.ratio
                bodies.append((psi, ld.rotor))
            if ld.root_mass:
                particles.append((px0.reshape(1), py0.reshape(1), np.array([ld.root_mass])))
            if ld.root_inertia:
                bodies.append((phi, ld.root_inertia))
            i = ld.joint if ld.joint >= 0 else -1
            c, s = phi.cos(), phi.sin()
            qe = qj[ld.offset:ld.offset + ld.n] if ld.n else None

            def local(xs, phis, S_flat):
                """Link-frame (x + u, w) at stations xs (jets)."""
                if qe is None:
                    return zero + xs, zero + np.zeros_like(xs)
                w = qe.lin(phis)
                if self.geometric_stiffening:
                    Sq = qe.lin(S_flat).reshape(xs.size, ld.n)
                    u = (Sq * qe).sum(-1) * (-0.5)
                    xl = u + xs
                else:
                    xl = zero + xs
                return xl, w

            xl, wl = local(ld.x, ld.phi, ld.S_flat)
            px = px0 + c * xl - s * wl
            py = py0 + s * xl + c * wl
            particles.append((px, py, ld.mass))
            if extra and i in extra:
                xs = np.asarray(extra[i], dtype=float)
                Sx = self._S_at(ld, xs) if ld.n else np.zeros((xs.size, 0, 0))
                Sx_flat = np.transpose(Sx, (2, 0, 1)).reshape(ld.n, xs.size * ld.n)
                phis = ld.basis.shapes(xs) if ld.n else np.zeros((0, xs.size))
                exl, ewl = local(xs, phis, Sx_flat)
                slope = qe.lin(ld.basis.shapes(xs, 1)) if qe is not None else zero + np.zeros_like(xs)
                extra_pts[i] = (px0 + c * exl - s * ewl, py0 + s * exl + c * ewl, phi + slope)
            # tip
            if qe is None:
                dx, dy, alpha = zero + ld.length, zero, zero
            else:
                dy = qe.lin(ld.phi_tip[:, None])[0]
                alpha = qe.lin(ld.dphi_tip[:, None])[0]
                if self.geometric_stiffening:
                    dx = (qe.lin(ld.S_tip) * qe).sum(-1) * (-0.5) + ld.length
                else:
                    dx = zero + ld.length
            tx = px0 + c * dx - s * dy
            ty = py0 + s * dx + c * dy
            tip_angle = phi + alpha
            if ld.tip_mass:
                particles.append((tx.reshape(1), ty.reshape(1), np.array([ld.tip_mass])))
            if ld.tip_inertia:
                bodies.append((tip_angle, ld.tip_inertia))
            if i >= 0:      # (the base's own frame is not listed)
                frames.append((px0, py0, phi, tx, ty, tip_angle))
            px0, py0, phi_prev_tip = tx, ty, tip_angle
        return particles, bodies, frames, extra_pts

    def _check(self, *vecs):
        out = []
        for v in vecs:
            a = np.asarray(v, dtype=float)
            if a.shape != (self.nq,):
                raise ModelError(f"state vector of shape {a.shape}: expected ({self.nq},)")
            if not np.all(np.isfinite(a)):
                raise ModelError("non-finite state")
            out.append(a)
        return out

    # -- dynamics -------------------------------------------------------------------------
    def _seed(self, q, v, mixed: int, base):
        """(coordinate jet of the arm, root jets or None, number of directions): over q alone,
        or over (b, q) on a moving base."""
        if base is None:
            return seed_jet(q, v, self.nq, mixed), None, self.nq
        position, velocity = (np.asarray(part, dtype=float).reshape(3) for part in base[:2])
        ext = seed_jet(np.concatenate([position, q]),
                       None if v is None else np.concatenate([velocity, v]), self.nq + 3, mixed)
        return ext[3:], (ext[0], ext[1], ext[2]), self.nq + 3

    def _assemble(self, q, v, mixed: int, base=None):
        """M, C v (or C), gravity force, from jets. mixed: 0 (M only), 1 (Jdot v), nq+1 (Jdot);
        on a moving base, over the extended coordinates (b, q)."""
        qj, root, nq = self._seed(q, v, mixed, base)
        particles, bodies, _, _ = self._frames(qj, root=root)
        M = np.zeros((nq, nq))
        Cv = np.zeros(nq)
        C = np.zeros((nq, nq)) if mixed > 1 else None
        G = np.zeros(nq)
        gx, gy = self.gravity
        for px, py, m in particles:
            Jx, Jy = px.d1[:nq], py.d1[:nq]
            mJx, mJy = Jx * m, Jy * m
            M += mJx @ Jx.T + mJy @ Jy.T
            G += mJx.sum(-1) * gx + mJy.sum(-1) * gy
            if mixed:
                Cv += mJx @ px.d2[-1] + mJy @ py.d2[-1]
            if C is not None:
                C += mJx @ px.d2[:nq].T + mJy @ py.d2[:nq].T
        for ang, inertia in bodies:
            Jb = ang.d1[:nq]
            M += inertia * np.outer(Jb, Jb)
            if mixed:
                Cv += inertia * Jb * ang.d2[-1]
            if C is not None:
                C += inertia * np.outer(Jb, ang.d2[:nq])
        M = 0.5 * (M + M.T)
        return M, Cv, C, G

    def mass_matrix(self, q) -> np.ndarray:
        """M(q), (nq, nq), symmetric."""
        (q,) = self._check(q)
        return self._assemble(q, None, 0)[0]

    def bias_forces(self, q, v) -> np.ndarray:
        """h(q, v) = C(q, v) v - sum m J^T g + K q + D v, so that ``M a + h`` is the generalised force."""
        q, v = self._check(q, v)
        _, Cv, _, G = self._assemble(q, v, 1)
        return Cv - G + self.K @ q + self.D @ v

    def inverse_dynamics(self, q, v, a, base=None) -> np.ndarray:
        """Generalised forces ``M(q) a + h(q, v)`` (nq,); rows 0..n-1 are the joint torques."""
        return self._extended_forces(q, v, a, base)[-self.nq:]

    def base_wrench(self, q, v, a, base) -> np.ndarray:
        """(Fx, Fy, N) (3,): the generalised forces on the base coordinates (X, Y, Phi), i.e.
        the force and the moment about (X, Y) the base exerts on the arm."""
        return self._extended_forces(q, v, a, base)[:3]

    def _extended_forces(self, q, v, a, base):
        q, v, a = self._check(q, v, a)
        M, Cv, _, G = self._assemble(q, v, 1, base)
        if base is not None:
            a = np.concatenate([np.asarray(base[2], dtype=float).reshape(3), a])
        out = M @ a + Cv - G
        out[-self.nq:] += self.K @ q + self.D @ v
        return out

    def gravity_forces(self, q) -> np.ndarray:
        """``sum m J^T g`` (the generalised gravity force; it enters h with a minus sign)."""
        (q,) = self._check(q)
        return self._assemble(q, None, 0)[3]

    def coriolis_matrix(self, q, v) -> np.ndarray:
        """Christoffel Coriolis matrix ``C = sum m J^T Jdot + sum I J_b^T Jdot_b``; ``C v`` is the
        velocity part of h and ``Mdot - 2 C`` is skew."""
        q, v = self._check(q, v)
        return self._assemble(q, v, self.nq + 1)[2]

    def mass_matrix_rate(self, q, v) -> np.ndarray:
        """``dM/dt`` along v, exactly: ``sum m (Jdot^T J + J^T Jdot)`` (+ rotations)."""
        q, v = self._check(q, v)
        nq = self.nq
        qj = seed_jet(q, v, nq, nq + 1)
        particles, bodies, _, _ = self._frames(qj)
        Md = np.zeros((nq, nq))
        for px, py, m in particles:
            for p in (px, py):
                J, Jd = p.d1[:nq], p.d2[:nq]
                Md += (Jd * m) @ J.T + (J * m) @ Jd.T
        for ang, inertia in bodies:
            J, Jd = ang.d1[:nq], ang.d2[:nq]
            Md += inertia * (np.outer(Jd, J) + np.outer(J, Jd))
        return Md

    def forward_dynamics(self, q, v, tau=None, f=None, base=None) -> np.ndarray:
        """Accelerations ``a = M^{-1} (B tau + f - h)``; tau (n,) joint torques, f (nq,) extra;
        on a moving base, h includes ``M_qb b''`` and the velocity terms of b'."""
        q, v = self._check(q, v)
        M, Cv, _, G = self._assemble(q, v, 1, base)
        h = Cv - G
        if base is not None:
            h = h[3:] + M[3:, :3] @ np.asarray(base[2], dtype=float).reshape(3)
            M = M[3:, 3:]
        rhs = -(h + self.K @ q + self.D @ v)
        if tau is not None:
            rhs[: self.n_links] += np.asarray(tau, dtype=float)
        if f is not None:
            rhs += np.asarray(f, dtype=float)
        return np.linalg.solve(M, rhs)

    def energy(self, q, v, base=None) -> LagrangeEnergy:
        """Kinetic (from the point velocities, not from M), elastic and gravitational energy
        (absolute velocities and world positions on a moving base)."""
        q, v = self._check(q, v)
        if base is None:
            qj, root = seed_jet(q, v, 0, 0), None
        else:
            position, velocity = (np.asarray(part, dtype=float).reshape(3) for part in base[:2])
            ext = seed_jet(np.concatenate([position, q]), np.concatenate([velocity, v]), 0, 0)
            qj, root = ext[3:], (ext[0], ext[1], ext[2])
        particles, bodies, _, _ = self._frames(qj, root=root)
        T, Vg = 0.0, 0.0
        gx, gy = self.gravity
        for px, py, m in particles:
            T += 0.5 * float(m @ (px.d1[-1] ** 2 + py.d1[-1] ** 2))
            Vg -= float(m @ (gx * px.val + gy * py.val))
        for ang, inertia in bodies:
            T += 0.5 * inertia * float(ang.d1[-1]) ** 2
        return LagrangeEnergy(T, 0.5 * float(q @ self.K @ q), Vg)

    # -- kinematics API -------------------------------------------------------------------
    def _value_frames(self, q, extra=None):
        (q,) = self._check(q)
        return self._frames(seed_jet(q, None, 0, 0), extra)

    def end_effector(self, q) -> np.ndarray:
        """World position (2,) of the tip of the last link."""
        frames = self._value_frames(q)[2]
        return np.array([float(frames[-1][3].val), float(frames[-1][4].val)])

    def end_effector_angle(self, q) -> float:
        """Absolute angle of the last link's tip tangent, ``phi_n + alpha_n``."""
        return float(self._value_frames(q)[2][-1][5].val)

    def point_position(self, q, link: int, x) -> np.ndarray:
        """World position of the point at station x (scalar or array, 0 <= x <= l) of ``link``
        (0-based): shape (2,) for scalar x, (len(x), 2) otherwise."""
        if not 0 <= link < self.n_links:
            raise ModelError(f"link {link}: expected 0..{self.n_links - 1}")
        xs = np.atleast_1d(np.asarray(x, dtype=float))
        _, _, _, pts = self._value_frames(q, {link: xs})
        px, py, _ = pts[link]
        out = np.stack([px.val, py.val], axis=-1)
        return out[0] if np.ndim(x) == 0 else out

    def point_angle(self, q, link: int, x):
        """Absolute tangent angle ``phi_i + w'(x)`` at station x of ``link``: float or (len(x),)."""
        if not 0 <= link < self.n_links:
            raise ModelError(f"link {link}: expected 0..{self.n_links - 1}")
        xs = np.atleast_1d(np.asarray(x, dtype=float))
        ang = self._value_frames(q, {link: xs})[3][link][2]
        return float(ang.val[0]) if np.ndim(x) == 0 else ang.val.copy()

    def joint_frames(self, q) -> list[tuple[np.ndarray, float, np.ndarray, float]]:
        """Per link: (root position (2,), root angle phi_i, tip position (2,), tip angle)."""
        out = []
        for ox, oy, phi, tx, ty, ta in self._value_frames(q)[2]:
            out.append((np.array([float(ox.val), float(oy.val)]), float(phi.val),
                        np.array([float(tx.val), float(ty.val)]), float(ta.val)))
        return out

    def jacobian(self, q, link: int | None = None, x=None, angle: bool = False) -> np.ndarray:
        """Jacobian of the end effector (default) or of station x of ``link``: (2, nq), or
        (len(x), 2, nq) for array x; ``angle=True`` adds the row of the tangent angle."""
        (q,) = self._check(q)
        nq = self.nq
        qj = seed_jet(q, None, nq, 0)
        if link is None:
            fr = self._frames(qj)[2][-1]
            rows = [fr[3].d1[:nq], fr[4].d1[:nq]] + ([fr[5].d1[:nq]] if angle else [])
            return np.stack(rows)
        xs = np.atleast_1d(np.asarray(x, dtype=float))
        jets = self._frames(qj, {link: xs})[3][link]
        J = np.stack([jt.d1[:nq].T for jt in jets[: 3 if angle else 2]], axis=1)   # (m, 2|3, nq)
        return J[0] if np.ndim(x) == 0 else J
