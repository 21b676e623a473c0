"""Independent Lagrangian reference of the spatial flexible arm (issue 12).

It holds the compiled spatial engine (``flexarm.engine.spatial_*``) to account and shares nothing
with it but the physics definition of docs/spatial.md section 2 and the bending mode shapes of
:func:`flexarm.link.beam.make_basis` (``ModalBasis.shapes`` only). Torsion shapes, quadrature,
foreshortening integrals, stiffness and every kinematic quantity are computed here, globally
(no recursion), over the forward-mode :class:`reference.lagrange.Jet` numbers.

Method
------
Each link becomes Gauss-Legendre mass points (on the centre line, with their bending
deflections and foreshortening) and, at the same stations, thin rigid sections turning with the
link frame and the section's twist (inertia ``rho I_p dx`` about the link axis only). Tip
bodies, root bodies and rotors are rigid bodies. From the world position ``p(q)`` of every
mass point and the world rotation ``R(q)`` of every rigid body, with ``q(s, t) = q + sum s_k
e_k + t v``, the jets give exactly ``J = dp/dq``, ``p_dot``, ``p_ddot`` (at ``a = 0``),
``R``, ``dR/dq_k``, ``R_dot``, ``R_ddot``. d'Alembert's principle then assembles

- ``M = sum m J^T J + sum J_w^T I_b J_w`` with ``J_w[:, k] = vee(R^T dR/dq_k)`` (body frame),
- ``h = sum m J^T p_ddot + sum J_w^T (I_b w_dot + w x I_b w) - sum m J^T g + K q + D v``,
  ``w = vee(R^T R_dot)``, ``w_dot = vee(R_dot^T R_dot + R^T R_ddot)`` (at ``a = 0``),

and ``ID(q, v, a) = M a + h``. The approximate motor model adds ``N^2 J_r`` to the joint's
diagonal entry only. Speed is not a goal.
"""

from __future__ import annotations

import numpy as np

from flexarm.arm.spec import ArmSpec, SpatialLink
from flexarm.link.beam import make_basis
from reference.lagrange import Jet, LagrangeEnergy, seed_jet

__all__ = ["SpatialLagrangianArm"]


# --------------------------------------------------------------------------------------------
# Jet helpers: constants, stacking, matrix products
# --------------------------------------------------------------------------------------------
def _const(value, like: Jet) -> Jet:
    value = np.asarray(value, dtype=float)
    return Jet(value, np.zeros((like.K,) + value.shape), np.zeros((like.m,) + value.shape))


def _stack(items, like: Jet) -> Jet:
    """Stack jets (or constants) of one shape along a new last axis."""
    jets = [x if isinstance(x, Jet) else _const(x, like) for x in items]
    shape = np.broadcast_shapes(*(j.shape for j in jets))
    jets = [j + _const(np.zeros(shape), like) for j in jets]
    return Jet(np.stack([j.val for j in jets], -1), np.stack([j.d1 for j in jets], -1),
               np.stack([j.d2 for j in jets], -1))


def _matmul(A, B, like: Jet) -> Jet:
    """``A @ B`` over the last two axes (jets or constants, batched over leading axes)."""
    A = A if isinstance(A, Jet) else _const(A, like)
    B = B if isinstance(B, Jet) else _const(B, like)
    return (A[..., :, :, None] * B[..., None, :, :]).sum(-2)


def _matvec(A, x, like: Jet) -> Jet:
    A = A if isinstance(A, Jet) else _const(A, like)
    x = x if isinstance(x, Jet) else _const(x, like)
    return (A * x[..., None, :]).sum(-1)


def _elementary(axis: int, angle: Jet, like: Jet) -> Jet:
    """Rotation about coordinate axis 0/1/2 by a jet angle (any shape)."""
    c, s = angle.cos(), angle.sin()
    one, zero = _const(np.ones(angle.shape), like), _const(np.zeros(angle.shape), like)
    rows = {0: [[one, zero, zero], [zero, c, -s], [zero, s, c]],
            1: [[c, zero, s], [zero, one, zero], [-s, zero, c]],
            2: [[c, -s, zero], [s, c, zero], [zero, zero, one]]}[axis]
    return _rows(rows, like)


def _rows(rows, like: Jet) -> Jet:
    """A (..., 3, 3) jet from 3 rows of 3 jets of one shape."""
    r = [_stack(row, like) for row in rows]          # each (..., 3)
    out = _stack(r, like)                             # (..., 3, 3) with rows on the last axis
    # _stack puts the row index last: swap the two trailing axes
    return Jet(np.swapaxes(out.val, -1, -2), np.swapaxes(out.d1, -1, -2), np.swapaxes(out.d2, -1, -2))


def _axis_rotation(axis: np.ndarray, angle: Jet, like: Jet) -> Jet:
    """Rodrigues: ``I + sin(a) [n]x + (1 - cos(a)) [n]x^2`` for a unit axis n."""
    n = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]])
    return angle.sin() * K + (1.0 - angle.cos()) * (K @ K) + np.eye(3)


def _rpy(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _vee(W: np.ndarray) -> np.ndarray:
    """Axial vector of the skew part of (..., 3, 3)."""
    return 0.5 * np.stack([W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0],
                           W[..., 1, 0] - W[..., 0, 1]], -1)


def _gauss(a: float, b: float, m: int):
    t, w = np.polynomial.legendre.leggauss(m)
    return a + 0.5 * (b - a) * (t + 1.0), 0.5 * (b - a) * w


def _torsion_shapes(n: int, length: float, x: np.ndarray, deriv: int) -> np.ndarray:
    """Clamped-free shaft modes ``sqrt 2 (-1)^(k+1) sin((2k - 1) pi x / (2 l))``, (n, m)."""
    k = np.arange(1, n + 1)[:, None]
    mu = (2 * k - 1) * np.pi / (2.0 * length)
    sign = np.where(k % 2 == 1, 1.0, -1.0) * np.sqrt(2.0)
    return sign * (mu * np.cos(mu * x) if deriv else np.sin(mu * x))


def _inertia(body) -> np.ndarray:
    if body is None:
        return np.zeros((3, 3))
    matrix = getattr(body, "inertia_matrix", None)
    return np.reshape(matrix, (3, 3)) if matrix is not None else body.inertia * np.eye(3)


# --------------------------------------------------------------------------------------------
# One link's data
# --------------------------------------------------------------------------------------------
class _Link:
    """Quadrature, shapes and stiffness of one link, or of the flexible base (``i = -1``: no
    joint, joint 1's stator among its tip bodies); own rules, not the engine's."""

    def __init__(self, spec: ArmSpec, i: int, offset: int, stiffening: bool, n_quad: int):
        links = spec.links
        link = spec.base if i < 0 else links[i]
        sp = link.spatial or SpatialLink()
        self.kind = "fixed" if i < 0 else link.joint
        self.l, self.rho = float(link.length), float(link.mass_per_length)
        self.polar = float(sp.polar_mass)
        c, s = np.cos(link.joint_angle), np.sin(link.joint_angle)
        self.mount = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ _rpy(sp.mount_rpy)
        # the slide of a prismatic joint: its axis (link frame), for a planar link the mounting
        # frame's x axis seen from the link turned by joint_angle; its rotor spins about the link
        # frame's z axis (the planar engine's: it turns with the mounting frame, plus N d)
        if link.spatial is None and self.kind == "prismatic":
            self.axis = np.array([c, -s, 0.0])
        else:
            self.axis = np.asarray(sp.axis, float) / np.linalg.norm(sp.axis)
        self.rotor_axis = self.axis if self.kind == "revolute" else np.array([0.0, 0.0, 1.0])
        self.tip_m, self.tip_I = 0.0, np.zeros((3, 3))
        stator = links[0].motor if i < 0 else (links[i + 1].motor if i + 1 < len(links) else None)
        for body in (link.tip, stator, spec.payload if i == len(links) - 1 else None):
            if body is None:
                continue
            if hasattr(body, "stator_mass"):
                self.tip_m += body.stator_mass
                self.tip_I += body.stator_inertia * np.eye(3)
            else:
                self.tip_m += body.mass
                self.tip_I += _inertia(body)
        self.root_m = link.root.mass if link.root is not None else 0.0
        self.root_I = _inertia(link.root)
        self.rotor = link.motor.rotor_inertia if link.motor is not None else 0.0
        self.ratio = link.motor.gear_ratio if link.motor is not None else 1.0
        self.joint = i
        self.ny, self.nz, self.nt = int(link.modes), int(sp.modes_out_of_plane), int(sp.torsion_modes)
        self.offset = offset
        self.x, w = _gauss(0.0, self.l, n_quad)
        self.w = w
        self.bases = [self._basis(link, n, which) for n, which in ((self.ny, 2), (self.nz, 1))]
        self.phi = [b.shapes(self.x) if b.n else np.zeros((0, n_quad)) for b in self.bases]
        self.phi_tip = [b.shapes([self.l])[:, 0] if b.n else np.zeros(0) for b in self.bases]
        self.dphi_tip = [b.shapes([self.l], 1)[:, 0] if b.n else np.zeros(0) for b in self.bases]
        self.S = [self._foreshortening(b, self.x, n_quad, stiffening) for b in self.bases]
        self.S_tip = [self._foreshortening(b, np.array([self.l]), n_quad, stiffening)[0] for b in self.bases]
        self.psi = _torsion_shapes(self.nt, self.l, self.x, 0)
        self.psi_tip = _torsion_shapes(self.nt, self.l, np.array([self.l]), 0)[:, 0]
        stiffness = (link.EI, sp.EI_y)
        blocks, masses = [], []
        for b, EI in zip(self.bases, stiffness):
            if b.kind == "linear":
                blocks.append(np.full((b.n, b.n), 3.0 * EI / self.l))
            else:
                dd = b.shapes(self.x, 2) if b.n else np.zeros((0, n_quad))
                blocks.append(EI * (dd * w) @ dd.T)
            phi = b.shapes(self.x) if b.n else np.zeros((0, n_quad))
            masses.append(self.rho * (phi**2 @ w))
        dpsi = _torsion_shapes(self.nt, self.l, self.x, 1)
        blocks.append(sp.GJ * (dpsi * w) @ dpsi.T)
        masses.append(self.polar * (self.psi**2 @ w))
        ne = self.ny + self.nz + self.nt
        self.K = np.zeros((ne, ne))
        at = 0
        for blk in blocks:
            self.K[at:at + len(blk), at:at + len(blk)] = 0.5 * (blk + blk.T)
            at += len(blk)
        mass_diag = np.concatenate(masses)
        self.D = np.diag(2.0 * link.damping_ratio * np.sqrt(np.clip(np.diag(self.K) * mass_diag, 0, None)))

    def _basis(self, link, n: int, axis: int):
        """In-plane (axis 2: bending about z) or out-of-plane (axis 1) basis of the link."""
        if link.mode_kind == "clamped-tip" and n:
            return make_basis("clamped-tip", n, self.l, self.tip_m / (self.rho * self.l),
                              self.tip_I[axis, axis] / (self.rho * self.l**3))
        return make_basis(link.mode_kind, n, self.l)

    @staticmethod
    def _foreshortening(basis, x, m: int, on: bool) -> np.ndarray:
        if not basis.n or not on:
            return np.zeros((x.size, basis.n, basis.n))
        t, w = np.polynomial.legendre.leggauss(m)
        s = 0.5 * x[:, None] * (t[None, :] + 1.0)
        ws = 0.5 * x[:, None] * w[None, :]
        d = basis.shapes(s.ravel(), 1).reshape(basis.n, x.size, m)
        return np.einsum("ip,jip,kip->ijk", ws, d, d)


# --------------------------------------------------------------------------------------------
# The arm
# --------------------------------------------------------------------------------------------
class SpatialLagrangianArm:
    """Reference dynamics of a spatial ArmSpec (a planar spec is read as a spatial arm in the
    x-y plane), revolute and prismatic joints, optionally on a flexible base. Coordinates ``q =
    (theta_1..theta_n, [q_y, q_z, q_t] of the base, of link 1, ...)`` (a prismatic joint's
    theta is its travel along its axis, in m).

    Parameters
    ----------
    spec : ArmSpec
    geometric_stiffening : bool
    motor_model : {'complete', 'approximate'}
    n_quad : int
        Gauss points per link (and per nested foreshortening rule).
    """

    def __init__(self, spec: ArmSpec, geometric_stiffening: bool = True,
                 motor_model: str = "complete", n_quad: int = 48):
        self.complete = motor_model == "complete"
        self.n_links = spec.n_links
        g = np.zeros(3)
        g[:len(spec.gravity)] = spec.gravity
        self.gravity = g
        offset = self.n_links
        self.links = []                                 # the chain: the flexible base first
        for i in ([-1] if spec.base is not None else []) + list(range(self.n_links)):
            link = _Link(spec, i, offset, geometric_stiffening, n_quad)
            self.links.append(link)
            offset += link.ny + link.nz + link.nt
        self.nq = offset
        self.K = np.zeros((self.nq, self.nq))
        self.D = np.zeros((self.nq, self.nq))
        for link in self.links:
            sl = slice(link.offset, link.offset + len(link.K))
            self.K[sl, sl], self.D[sl, sl] = link.K, link.D

    # -- kinematics over jets -------------------------------------------------------------
    def _bodies(self, qj: Jet):
        """Particles [(positions (p, 3), masses (p,))] and rigid bodies [(R (..., 3, 3), I_b)]."""
        particles, rigid = [], []
        R = _const(np.eye(3), qj)
        origin = _const(np.zeros(3), qj)
        for L in self.links:
            theta = qj[L.joint] if L.kind != "fixed" else _const(0.0, qj)
            mount = _matmul(R, L.mount, qj)                            # the joint's stator frame
            if L.rotor and self.complete:
                rotor = _matmul(mount, _axis_rotation(L.rotor_axis, theta * L.ratio, qj), qj)
                n = L.rotor_axis
                rigid.append((rotor, L.rotor * np.outer(n, n)))
            if L.kind == "revolute":
                R = _matmul(mount, _axis_rotation(L.axis, theta, qj), qj)
            else:                                  # the link slides by theta along its axis
                R = mount
                origin = origin + _matvec(R, theta * L.axis, qj)
            qy = qj[L.offset:L.offset + L.ny]
            qz = qj[L.offset + L.ny:L.offset + L.ny + L.nz]
            qt = qj[L.offset + L.ny + L.nz:L.offset + L.ny + L.nz + L.nt]
            r = self._centre_line(L, qy, qz, qj)                         # (p, 3) link frame
            particles.append((origin + _matvec(R[None], r, qj), L.rho * L.w))
            twist = qt.lin(L.psi) if L.nt else _const(np.zeros(L.x.size), qj)
            sections = _matmul(R[None], _elementary(0, twist, qj), qj)
            Ib = np.zeros((L.x.size, 3, 3))
            Ib[:, 0, 0] = L.polar * L.w
            rigid.append((sections, Ib))
            if L.root_m:
                particles.append((origin.reshape(1, 3), np.array([L.root_m])))
            rigid.append((R, L.root_I))
            tip = self._tip_point(L, qy, qz, qj)
            origin = origin + _matvec(R, tip, qj)
            R = _matmul(R, self._tip_rotation(L, qy, qz, qt, qj), qj)
            particles.append((origin.reshape(1, 3), np.array([L.tip_m])))
            rigid.append((R, L.tip_I))
        return particles, rigid, origin, R

    @staticmethod
    def _quadratic(q: Jet, S: np.ndarray) -> Jet:
        """``q . S_p q`` at every station p (S (p, n, n))."""
        n = S.shape[1]
        flat = np.transpose(S, (2, 0, 1)).reshape(n, -1)                # [l, p*n + j]
        Sq = q.lin(flat).reshape(S.shape[0], n)
        return (Sq * q).sum(-1)

    def _centre_line(self, L: _Link, qy: Jet, qz: Jet, like: Jet) -> Jet:
        u = _const(L.x, like)
        parts = [_const(np.zeros(L.x.size), like), _const(np.zeros(L.x.size), like)]
        for k, (q, S, phi) in enumerate(((qy, L.S[0], L.phi[0]), (qz, L.S[1], L.phi[1]))):
            if phi.shape[0]:
                u = u - 0.5 * self._quadratic(q, S)
                parts[k] = q.lin(phi)
        return _stack([u, parts[0], parts[1]], like)

    def _tip_point(self, L: _Link, qy: Jet, qz: Jet, like: Jet) -> Jet:
        u = _const(np.array(L.l), like)
        parts = [_const(0.0, like), _const(0.0, like)]
        for k, (q, S, phi) in enumerate(((qy, L.S_tip[0], L.phi_tip[0]), (qz, L.S_tip[1], L.phi_tip[1]))):
            if phi.size:
                u = u - 0.5 * self._quadratic(q, S[None])[0]
                parts[k] = (q * phi).sum(-1)
        return _stack([u, parts[0], parts[1]], like)

    def _tip_rotation(self, L: _Link, qy: Jet, qz: Jet, qt: Jet, like: Jet) -> Jet:
        """``Rz(phi_y'(l).q_y) Ry(-phi_z'(l).q_z) Rx(psi(l).q_t)``."""
        zero = _const(0.0, like)
        az = (qy * L.dphi_tip[0]).sum(-1) if L.ny else zero
        ay = -(qz * L.dphi_tip[1]).sum(-1) if L.nz else zero
        ax = (qt * L.psi_tip).sum(-1) if L.nt else zero
        return _matmul(_matmul(_elementary(2, az, like), _elementary(1, ay, like), like),
                       _elementary(0, ax, like), like)

    # -- assembly ---------------------------------------------------------------------------
    def _assemble(self, q, v):
        q = np.asarray(q, float)
        qj = seed_jet(q, v, self.nq, 1)
        particles, rigid, _, _ = self._bodies(qj)
        nq = self.nq
        M, h, G = np.zeros((nq, nq)), np.zeros(nq), np.zeros(nq)
        T = Vg = 0.0
        for pos, m in particles:
            J = pos.d1[:nq]                                   # (nq, p, 3)
            M += np.einsum("ipx,p,jpx->ij", J, m, J)
            h += np.einsum("ipx,p,px->i", J, m, pos.d2[-1])
            G += np.einsum("ipx,p,x->i", J, m, self.gravity)
            T += 0.5 * np.einsum("p,px,px->", m, pos.d1[-1], pos.d1[-1])
            Vg -= float(np.einsum("p,px,x->", m, pos.val, self.gravity))
        for R, Ib in rigid:
            Rt = np.swapaxes(R.val, -1, -2)
            Jw = _vee(Rt[None] @ R.d1[:nq])                   # (nq, ..., 3)
            Rdot = R.d1[-1]
            w = _vee(Rt @ Rdot)
            wdot = _vee(np.swapaxes(Rdot, -1, -2) @ Rdot + Rt @ R.d2[-1])
            Iw = np.einsum("...ab,...b->...a", Ib, w)
            load = np.einsum("...ab,...b->...a", Ib, wdot) + np.cross(w, Iw)
            lead = Jw.reshape(nq, -1, 3)
            M += np.einsum("ipa,pab,jpb->ij", lead, np.broadcast_to(Ib, R.val.shape).reshape(-1, 3, 3), lead)
            h += np.einsum("ipa,pa->i", lead, load.reshape(-1, 3))
            T += 0.5 * float(np.sum(w * Iw))
        for L in self.links:
            i = L.joint
            if L.rotor and not self.complete:
                M[i, i] += L.ratio**2 * L.rotor
                T += 0.5 * L.ratio**2 * L.rotor * float(np.asarray(v)[i]) ** 2 if v is not None else 0.0
        return M, h, G, T, Vg

    def mass_matrix(self, q) -> np.ndarray:
        return self._assemble(q, None)[0]

    def bias_forces(self, q, v) -> np.ndarray:
        """``h(q, v)``: velocity terms, gravity, stiffness, damping (``ID = M a + h``)."""
        _, h, G, _, _ = self._assemble(q, v)
        return h - G + self.K @ q + self.D @ v

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        M, h, G, _, _ = self._assemble(q, v)
        return M @ a + h - G + self.K @ q + self.D @ v

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        M, h, G, _, _ = self._assemble(q, v)
        rhs = -(h - G + self.K @ q + self.D @ v)
        rhs[:self.n_links] += tau
        return np.linalg.solve(M, rhs)

    def energy(self, q, v) -> LagrangeEnergy:
        _, _, _, T, Vg = self._assemble(q, v)
        q = np.asarray(q, float)
        return LagrangeEnergy(T, 0.5 * float(q @ self.K @ q), Vg)

    def end_effector(self, q) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation (3, 3) of the last link's tip frame."""
        qj = seed_jet(np.asarray(q, float), None, 0, 0)
        _, _, origin, R = self._bodies(qj)
        return origin.val, R.val

    def end_effector_jacobian(self, q) -> np.ndarray:
        """(6, nq): rows 0-2 the angular velocity (world), rows 3-5 the tip point velocity."""
        q = np.asarray(q, float)
        qj = seed_jet(q, None, self.nq, 0)
        _, _, origin, R = self._bodies(qj)
        Jw = np.stack([_vee(R.d1[k] @ R.val.T) for k in range(self.nq)], 1)
        return np.vstack([Jw, origin.d1[:self.nq].T])
