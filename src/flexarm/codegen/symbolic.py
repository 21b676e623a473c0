"""Symbolic derivation of one arm's dynamics: the recursive Newton-Euler formulation run over
SymEngine symbols, in link frames, with the arm's numbers folded in.

The model is the engine's (docs/dynamics.md sections 3-8) with one change of bookkeeping: the
recursion carries accelerations and forces in the frame of each link, rotating them across each
joint by the relative angle ``beta_i = theta_i + alpha_{i-1}`` (Bascetta et al., section 2.2).
So each link costs one sine and one cosine, and without gravity the base angle theta_1 drops out
(the arm's dynamics is invariant under a rotation of the whole arm): the two-link arm needs two
trigonometric calls, as in FLEXROB. Gravity enters as the base acceleration ``-g`` rotated into
frame 1 (D98 / Luh-Walker-Paul); the potential energy and the end effector use the world
rotation of each link, built by products of the relative ones (no further trigonometry).

Numbers come from :func:`flexarm.beam.modal_integrals` through the Model's documented attributes
(``integrals``, ``K``, ``D``, ``tip_mass``, ``tip_inertia``, ``rotor_inertia``, ``gear_ratio``,
``gravity``), symmetrised like the engine and with entries below ``ZERO_RTOL`` of their array's
largest entry (quadrature round-off of integrals that are zero, e.g. ``int rho phi_1 phi_2``)
set to exactly zero, so that their terms are dropped.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import symengine as se

from flexarm.engine.model import Model
from flexarm.codegen.program import Code, Program, number
from flexarm.errors import ModelError

__all__ = ["Derivation", "derive", "FUNCTIONS", "CONTROL_FUNCTIONS", "ZERO_RTOL", "PIVOT_RTOL"]

ZERO_RTOL = 1e-14
"""Constants below this fraction of the largest entry of their array are exact zeros."""

PIVOT_RTOL = 1e-11
"""A pivot of the LDL^T factorisation <= PIVOT_RTOL x its diagonal entry: M is not positive
definite (the engine's criterion, flexarm.rnea.PIVOT_RTOL)."""

FUNCTIONS = ("inverse_dynamics", "mass_matrix", "bias_forces", "gravity_forces",
             "forward_dynamics", "energy", "end_effector")

CONTROL_FUNCTIONS = ("undeformed_gravity", "mu_tip_feedback", "rigid_inverse_dynamics")
"""The pieces of the controller law (flexarm.sim.controller.Controller) that depend on the arm:
the undeformed arm's gravity torque (joint PD), Damaren's mu-tip feedback, and the inverse
dynamics of the controller's rigid model (derived from that model, ``derive(..., rigid=)``)."""


# --------------------------------------------------------------------------------------------
# The arm's numbers
# --------------------------------------------------------------------------------------------
def _clean(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    if a.size:
        a[np.abs(a) <= ZERO_RTOL * np.max(np.abs(a))] = 0.0
    return a


def _sym2(a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return 0.5 * (a + a.T)


@dataclass(frozen=True)
class LinkNumbers:
    """One link's constants (docs/conventions.md names; G* are None without stiffening)."""

    n: int
    offset: int
    length: float
    mass: float
    first_moment: float
    second_moment: float
    tip_mass: float
    tip_inertia: float
    rotor_inertia: float
    gear_ratio: float
    P: np.ndarray
    H: np.ndarray
    phi_tip: np.ndarray
    dphi_tip: np.ndarray
    Mee: np.ndarray
    Kee: np.ndarray
    damping: np.ndarray
    S_tip: np.ndarray | None
    G1: np.ndarray | None
    G2: np.ndarray | None
    G3: np.ndarray | None
    G4: np.ndarray | None


def link_numbers(model: Model) -> list[LinkNumbers]:
    """The constants of every link of ``model`` (integrals symmetrised like the engine)."""
    out = []
    for i, mi in enumerate(model.integrals):
        n, o = model.n_modes[i], model.q_offsets[i]
        blk = slice(o, o + n)
        stiff = model.geometric_stiffening and n > 0
        G3 = G4 = None
        if stiff:
            G3 = np.asarray(mi.G3, float).reshape(n, n, n)
            G3 = 0.5 * (G3 + G3.transpose(1, 0, 2))
            G4 = np.asarray(mi.G4, float).reshape(n, n, n, n)
            G4 = 0.5 * (G4 + G4.transpose(1, 0, 2, 3))          # S_jk symmetric in (j, k)
            G4 = 0.5 * (G4 + G4.transpose(0, 1, 3, 2))          # and in (l, m)
            G4 = 0.5 * (G4 + G4.transpose(2, 3, 0, 1))          # int S_jk S_lm = int S_lm S_jk
        out.append(LinkNumbers(
            n=n, offset=o, length=float(model.spec.links[i].length), mass=float(mi.mass),
            first_moment=float(mi.first_moment), second_moment=float(mi.second_moment),
            tip_mass=float(model.tip_mass[i]), tip_inertia=float(model.tip_inertia[i]),
            rotor_inertia=float(model.rotor_inertia[i]), gear_ratio=float(model.gear_ratio[i]),
            P=_clean(mi.P), H=_clean(mi.H), phi_tip=_clean(mi.phi_tip),
            dphi_tip=_clean(mi.dphi_tip), Mee=_clean(_sym2(mi.Mee)),
            Kee=_clean(model.K[blk, blk]), damping=_clean(np.diag(model.D[blk, blk])),
            S_tip=_clean(_sym2(mi.S_tip)) if stiff else None,
            G1=_clean(_sym2(mi.G1)) if stiff else None,
            G2=_clean(_sym2(mi.G2)) if stiff else None,
            G3=_clean(G3) if stiff else None, G4=_clean(G4) if stiff else None))
    return out


# --------------------------------------------------------------------------------------------
# Small symbolic linear algebra with constant arrays (zero entries dropped)
# --------------------------------------------------------------------------------------------
def _dot(c, x):
    return se.Add(*[number(ci) * xi for ci, xi in zip(c, x) if ci != 0.0]) if len(x) else se.Integer(0)


def _matvec(C, x) -> list:
    return [_dot(row, x) for row in C]


def _quad(x, C, y):
    """x^T C y."""
    return se.Add(*[xj * _dot(C[j], y) for j, xj in enumerate(x)]) if len(x) else se.Integer(0)


def _sum(terms):
    return se.Add(*terms) if terms else se.Integer(0)


def _vdot(x, y):
    """x . y for two lists of expressions."""
    return _sum([a * b for a, b in zip(x, y)])


# --------------------------------------------------------------------------------------------
# q-only quantities of each link (docs/dynamics.md section 3)
# --------------------------------------------------------------------------------------------
@dataclass
class Geometry:
    """Symbols of one link at q: relative-rotation cos/sin, tip vector, s, J, vectors."""

    cos: object
    sin: object
    alpha: object
    dx: object
    dy: object
    sx: object
    sy: object
    J: object
    Sq: list
    G1q: list
    Hq: list
    Jg: list
    Meff: list
    E: list
    G3q: list
    Y: list


def _geometry(prog: Program, L: LinkNumbers, qe: list, beta) -> Geometry:
    """The q-only quantities of one link (docs/dynamics.md section 3) at the relative angle
    ``beta`` across its joint."""
    n = L.n
    beta = prog.name(beta)
    mq = prog.names(_matvec(L.Mee, qe))
    Jg = list(mq)
    Hq = [number(h) for h in L.H]
    Meff = [[number(x) for x in row] for row in L.Mee]
    zero_vec = [se.Integer(0)] * n
    Sq, G1q, E, G3q, Y = zero_vec, zero_vec, [zero_vec] * n, [zero_vec] * n, [[zero_vec] * n] * n
    dx = number(L.length)
    sx = number(L.first_moment)
    J = number(L.second_moment) + _vdot(qe, mq)
    if L.G3 is not None:
        Sq = prog.names(_matvec(L.S_tip, qe))
        G1q = prog.names(_matvec(L.G1, qe))
        G2q = prog.names(_matvec(L.G2, qe))
        E = [prog.names([_dot(L.G3[:, a, b], qe) for b in range(n)]) for a in range(n)]
        G3q = [prog.names([_dot(L.G3[a, b, :], qe) for b in range(n)]) for a in range(n)]
        # Y[j][l][m] = G4[j,k,l,m] q_k: W = Y.q (below) and the velocity term Y.q_dot.q_dot of the
        # elastic rows (section 5) share it, n^4 products once instead of n^4 per use
        Y = [[prog.names([_dot(L.G4[j, :, l, m], qe) for m in range(n)]) for l in range(n)]
             for j in range(n)]
        W = [[prog.name(_sum([Y[j][l][m] * qe[l] for l in range(n)])) for m in range(n)]
             for j in range(n)]
        Wq = prog.names([_vdot(W[j], qe) for j in range(n)])
        for j in range(n):
            A_j = _sum([E[k][j] * qe[k] for k in range(n)])
            B_j = _vdot(G3q[j], qe)
            Hq[j] = Hq[j] + B_j - 0.5 * A_j
            Jg[j] = mq[j] - G2q[j] + 0.5 * Wq[j]
            Meff[j] = [Meff[j][m] + W[j][m] for m in range(n)]
        dx = dx - 0.5 * _vdot(qe, Sq)
        sx = sx - 0.5 * _vdot(qe, G1q)
        J = J - _vdot(qe, G2q) + 0.25 * _vdot(qe, Wq)
    return Geometry(
        cos=prog.name(se.cos(beta)), sin=prog.name(se.sin(beta)),
        alpha=prog.name(_dot(L.dphi_tip, qe)), dx=prog.name(dx), dy=prog.name(_dot(L.phi_tip, qe)),
        sx=prog.name(sx), sy=prog.name(_dot(L.P, qe)), J=prog.name(J), Sq=Sq, G1q=G1q,
        Hq=prog.names(Hq), Jg=prog.names(Jg), Meff=[prog.names(r) for r in Meff], E=E, G3q=G3q,
        Y=Y)


def _geometries(prog: Program, links: list, q: list) -> list:
    geo, alpha_prev = [], se.Integer(0)
    for i, L in enumerate(links):
        g = _geometry(prog, L, q[L.offset:L.offset + L.n], q[i] + alpha_prev)
        geo.append(g)
        alpha_prev = g.alpha
    return geo


# --------------------------------------------------------------------------------------------
# Recursive Newton-Euler in link frames (docs/dynamics.md sections 4-6)
# --------------------------------------------------------------------------------------------
def _rotate_in(g: Geometry, x, y):
    """Components in the previous frame -> this link's frame (R(beta)^T)."""
    return g.cos * x + g.sin * y, -g.sin * x + g.cos * y


def _rotate_out(g: Geometry, x, y):
    """Components in this link's frame -> the previous frame (R(beta))."""
    return g.cos * x - g.sin * y, g.sin * x + g.cos * y


@dataclass
class _LinkState:
    wdd: object
    aldd: object
    psidd: object
    tip_acc: tuple
    F: tuple
    N: object


def _link_forward(prog, L, g, q, v, a, i, prev, complete, with_kd, out) -> _LinkState:
    """One link of the forward recursion: its own inertial loads and its tip acceleration;
    writes the link's own part of its elastic rows into ``out``."""
    acc_prev, wd_prev, wdd_prev = prev
    n, o = L.n, L.offset
    qe, qd, qdd = q[o:o + n], v[o:o + n], a[o:o + n]
    ax, ay = prog.names(_rotate_in(g, *acc_prev))
    wd = prog.name(wd_prev + v[i])
    wdd = prog.name(wdd_prev + a[i])
    N_r = number(L.gear_ratio)
    psidd = prog.name(wdd_prev + N_r * a[i] if complete else N_r * a[i])
    sdy, sddy = prog.name(_dot(L.P, qd)), prog.name(_dot(L.P, qdd))
    ddy, dddy = prog.name(_dot(L.phi_tip, qd)), prog.name(_dot(L.phi_tip, qdd))
    ald, aldd = prog.name(_dot(L.dphi_tip, qd)), prog.name(_dot(L.dphi_tip, qdd))
    Jd = 2 * _vdot(g.Jg, qd)
    rxr = _vdot(g.Hq, qdd)
    sdx = sddx = ddx = dddx = se.Integer(0)
    if L.G3 is not None:
        sdx = prog.name(-_vdot(g.G1q, qd))
        ddx = prog.name(-_vdot(g.Sq, qd))
        sddx = prog.name(-_vdot(g.G1q, qdd) - _quad(qd, L.G1, qd))
        dddx = prog.name(-_vdot(g.Sq, qdd) - _quad(qd, L.S_tip, qd))
        rxr = rxr + _sum([qd[j] * _vdot(g.G3q[j], qd) for j in range(n)])
    wd2 = prog.name(wd * wd)
    m = number(L.mass)
    Fx = prog.name(m * ax - wdd * g.sy - wd2 * g.sx - 2 * wd * sdy + sddx)
    Fy = prog.name(m * ay + wdd * g.sx - wd2 * g.sy + 2 * wd * sdx + sddy)
    Nz = prog.name(g.sx * ay - g.sy * ax + wdd * g.J + wd * Jd + rxr)
    for j in range(n):
        Q = number(L.P[j]) * ay + wdd * g.Hq[j] - wd2 * g.Jg[j] + _vdot(g.Meff[j], qdd)
        if L.G3 is not None:
            gyro = _sum([(g.E[j][k] - g.E[k][j]) * qd[k] for k in range(n)])
            g4 = _sum([qd[l] * _vdot(g.Y[j][l], qd) for l in range(n)])
            Q = Q - ax * g.G1q[j] + 2 * wd * gyro + g4
        if with_kd:
            Q = Q + _dot(L.Kee[j], qe) + number(L.damping[j]) * qd[j]
        out[o + j] = Q
    tx = -wdd * g.dy - wd2 * g.dx - 2 * wd * ddy + dddx
    ty = wdd * g.dx - wd2 * g.dy + 2 * wd * ddx + dddy
    tip = (prog.name(ax + tx), prog.name(ay + ty))
    st = _LinkState(wdd=wdd, aldd=aldd, psidd=psidd, tip_acc=tip, F=(Fx, Fy), N=Nz)
    return st, (tip, prog.name(wd + ald), prog.name(wdd + aldd))


def rnea(prog: Program, links: list, geo: list, q, v, a, base_acc, complete: bool,
         with_kd: bool) -> list:
    """Generalised forces ``M a + c + [K q + D v] - Q_g`` as expressions (nq,).

    ``base_acc`` is the world acceleration imposed at the base, ``-g`` (or zeros)."""
    nq = len(q)
    out = [se.Integer(0)] * nq
    prev = (base_acc, se.Integer(0), se.Integer(0))
    states = []
    for i, L in enumerate(links):
        st, prev = _link_forward(prog, L, geo[i], q, v, a, i, prev, complete, with_kd, out)
        states.append(st)
    fx = fy = nz = se.Integer(0)
    for i in range(len(links) - 1, -1, -1):
        L, g, st = links[i], geo[i], states[i]
        if i + 1 < len(links):
            fx, fy = _rotate_out(geo[i + 1], fx, fy)
        fx = prog.name(fx + number(L.tip_mass) * st.tip_acc[0])
        fy = prog.name(fy + number(L.tip_mass) * st.tip_acc[1])
        nz = nz + number(L.tip_inertia) * (st.wdd + st.aldd)
        if complete and i + 1 < len(links):
            nz = nz + number(links[i + 1].rotor_inertia) * states[i + 1].psidd
        nz = prog.name(nz)
        for j in range(L.n):
            out[L.offset + j] = out[L.offset + j] - g.Sq[j] * fx + number(L.phi_tip[j]) * fy \
                + number(L.dphi_tip[j]) * nz
        nz = prog.name(nz + g.dx * fy - g.dy * fx + st.N)
        fx, fy = prog.name(fx + st.F[0]), prog.name(fy + st.F[1])
        out[i] = nz + number(L.gear_ratio * L.rotor_inertia) * st.psidd
    return out


# --------------------------------------------------------------------------------------------
# Energy and world positions (docs/dynamics.md section 8, written in link frames)
# --------------------------------------------------------------------------------------------
def _world_frames(prog: Program, links: list, geo: list) -> list:
    """(cos phi_i, sin phi_i, origin x, origin y, tip x, tip y) of every link, world frame."""
    C, S, px, py = se.Integer(1), se.Integer(0), se.Integer(0), se.Integer(0)
    frames = []
    for g in geo:
        C, S = prog.names((C * g.cos - S * g.sin, S * g.cos + C * g.sin))
        tx = prog.name(px + C * g.dx - S * g.dy)
        ty = prog.name(py + S * g.dx + C * g.dy)
        frames.append((C, S, px, py, tx, ty))
        px, py = tx, ty
    return frames


def _link_energy(L: LinkNumbers, g: Geometry, qd, v0, wd):
    """Kinetic energy of the link's own mass (its origin moving at v0, frame components):
    ``int rho r x r_dot = Hq.q_dot``, ``int rho |r_dot|^2 = q_dot.Meff.q_dot`` (section 3)."""
    sdy = _dot(L.P, qd)
    sdx = -_vdot(g.G1q, qd)
    hq = _vdot(g.Hq, qd)
    rdrd = _sum([qd[j] * _vdot(g.Meff[j], qd) for j in range(L.n)])
    vx, vy = v0
    return 0.5 * (number(L.mass) * (vx * vx + vy * vy)
                  + 2 * (vx * (-wd * g.sy + sdx) + vy * (wd * g.sx + sdy))
                  + wd * wd * g.J + 2 * wd * hq + rdrd)


def _velocities(prog: Program, links: list, geo: list, v) -> list:
    """Per link, in its own frame: (origin velocity v0, link rate, tip velocity, tip rate)
    (docs/dynamics.md section 8)."""
    out = []
    vel = (se.Integer(0), se.Integer(0))
    w_prev = se.Integer(0)
    for i, (L, g) in enumerate(zip(links, geo)):
        qd = v[L.offset:L.offset + L.n]
        v0 = prog.names(_rotate_in(g, *vel))
        wd = prog.name(w_prev + v[i])
        ddx = -_vdot(g.Sq, qd)
        vel = prog.names((v0[0] - wd * g.dy + ddx, v0[1] + wd * g.dx + _dot(L.phi_tip, qd)))
        w_prev = prog.name(wd + _dot(L.dphi_tip, qd))
        out.append((v0, wd, vel, w_prev))
    return out


def energy(prog: Program, links: list, geo: list, q, v, gravity, complete: bool) -> list:
    """[kinetic, elastic, gravitational] energy as expressions."""
    T = Ve = se.Integer(0)
    w_prev = se.Integer(0)
    for i, (L, g, (v0, wd, vel, w_tip)) in enumerate(zip(links, geo, _velocities(prog, links, geo, v))):
        o, n = L.offset, L.n
        qe, qd = q[o:o + n], v[o:o + n]
        T = T + _link_energy(L, g, qd, v0, wd)
        psid = w_prev + number(L.gear_ratio) * v[i] if complete else number(L.gear_ratio) * v[i]
        T = T + 0.5 * number(L.rotor_inertia) * psid * psid
        w_prev = w_tip
        T = T + 0.5 * number(L.tip_mass) * (vel[0] * vel[0] + vel[1] * vel[1]) \
            + 0.5 * number(L.tip_inertia) * w_tip * w_tip
        Ve = Ve + 0.5 * _quad(qe, L.Kee, qe)
    gx, gy = (number(x) for x in gravity)
    Vg = se.Integer(0)
    if gx != 0 or gy != 0:
        for L, g, (C, S, px, py, tx, ty) in zip(links, geo, _world_frames(prog, links, geo)):
            m, mt = number(L.mass), number(L.tip_mass)
            Vg = Vg - gx * (m * px + C * g.sx - S * g.sy) - gy * (m * py + S * g.sx + C * g.sy) \
                - mt * (gx * tx + gy * ty)
    return [T, Ve, Vg]


# --------------------------------------------------------------------------------------------
# Forward dynamics: unrolled LDL^T
# --------------------------------------------------------------------------------------------
def ldl_solve(prog: Program, M: list, b: list):
    """x = M^{-1} b by an unrolled LDL^T factorisation (no square roots, one division per
    pivot); returns (x, pivots D_j)."""
    n = len(b)
    L = [[se.Integer(0)] * n for _ in range(n)]
    W = [[se.Integer(0)] * n for _ in range(n)]
    D, inv = [], []
    for j in range(n):
        for k in range(j):
            W[j][k] = prog.name(M[j][k] - _sum([W[j][m] * L[k][m] for m in range(k)]))
            L[j][k] = prog.name(W[j][k] * inv[k])
        D.append(prog.name(M[j][j] - _sum([W[j][k] * L[j][k] for k in range(j)])))
        inv.append(prog.name(1 / D[j]) if D[j] != 0 else se.Integer(0))
    y = []
    for i in range(n):
        y.append(prog.name(b[i] - _sum([L[i][k] * y[k] for k in range(i)])))
    x = [se.Integer(0)] * n
    for i in range(n - 1, -1, -1):
        x[i] = prog.name(y[i] * inv[i] - _sum([L[k][i] * x[k] for k in range(i + 1, n)]))
    return x, D


# --------------------------------------------------------------------------------------------
# All functions of one arm
# --------------------------------------------------------------------------------------------
def symbols(prefix: str, n: int) -> list:
    """[prefix[0], ..., prefix[n-1]] as symbols whose names print as C/Python array reads."""
    return [se.Symbol(f"{prefix}[{k}]") for k in range(n)]


@dataclass
class Derivation:
    """The generated straight-line code of every function of one arm.

    Attributes
    ----------
    model : Model
    codes : dict of str -> Code
        ``FUNCTIONS``; inputs ``q, v, a, tau`` are arrays, outputs in order: inverse_dynamics,
        bias_forces, gravity_forces (nq,); mass_matrix (nq*nq, row-major); forward_dynamics
        (nq accelerations, then nq LDL^T pivots, then nq diagonal entries of M); energy
        (kinetic, elastic, gravitational); end_effector (x, y).
    seconds : dict of str -> float
        Derivation time of each function.
    """

    model: Model
    codes: dict
    seconds: dict


class _Builder:
    def __init__(self, model: Model, inline: bool = False):
        self.model = model
        self.links = link_numbers(model)
        self.complete = model.motor_model == "complete"
        self.nq, self.nl = model.nq, model.n_links
        self.q, self.v = symbols("q", self.nq), symbols("v", self.nq)
        self.a, self.tau = symbols("a", self.nq), symbols("tau", self.nl)
        self.zeros = [se.Integer(0)] * self.nq
        self.inline = inline

    def start(self):
        prog = Program("t", inline=self.inline)
        return prog, _geometries(prog, self.links, self.q)

    def base_acc(self, gravity: bool):
        g = self.model.gravity if gravity else (0.0, 0.0)
        return (-number(g[0]), -number(g[1]))

    def rnea(self, prog, geo, v, a, gravity, with_kd):
        return rnea(prog, self.links, geo, self.q, v, a, self.base_acc(gravity), self.complete,
                    with_kd)

    def mass_columns(self, prog, geo) -> list:
        """M as a nested list (exactly symmetric): column k from the unit acceleration e_k."""
        M = [[None] * self.nq for _ in range(self.nq)]
        for k in range(self.nq):
            unit = [se.Integer(1 if j == k else 0) for j in range(self.nq)]
            col = self.rnea(prog, geo, self.zeros, unit, False, False)
            for i in range(k, self.nq):
                M[i][k] = M[k][i] = prog.name(col[i])
        return M

    def inverse_dynamics(self) -> Code:
        prog, geo = self.start()
        return prog.finish(self.rnea(prog, geo, self.v, self.a, True, True), [self.q, self.v, self.a])

    def bias_forces(self) -> Code:
        prog, geo = self.start()
        return prog.finish(self.rnea(prog, geo, self.v, self.zeros, True, True), [self.q, self.v])

    def gravity_forces(self) -> Code:
        prog, geo = self.start()
        return prog.finish(self.rnea(prog, geo, self.zeros, self.zeros, True, False), [self.q])

    def mass_matrix(self) -> Code:
        prog, geo = self.start()
        M = self.mass_columns(prog, geo)
        return prog.finish([x for row in M for x in row], [self.q])

    def forward_dynamics(self) -> Code:
        prog, geo = self.start()
        h = self.rnea(prog, geo, self.v, self.zeros, True, True)
        rhs = [(self.tau[i] if i < self.nl else 0) - h[i] for i in range(self.nq)]
        M = self.mass_columns(prog, geo)
        acc, D = ldl_solve(prog, M, rhs)
        return prog.finish(acc + D + [M[j][j] for j in range(self.nq)], [self.q, self.v, self.tau])

    def energy(self) -> Code:
        prog, geo = self.start()
        E = energy(prog, self.links, geo, self.q, self.v, self.model.gravity, self.complete)
        return prog.finish(E, [self.q, self.v])

    def end_effector(self) -> Code:
        prog, geo = self.start()
        tip = _world_frames(prog, self.links, geo)[-1][4:]
        return prog.finish(list(tip), [self.q])

    def undeformed(self, prog, theta) -> tuple:
        """Coordinates (theta, 0) and the geometry of the undeformed arm at joint angles theta."""
        q = list(theta) + [se.Integer(0)] * (self.nq - self.nl)
        return q, _geometries(prog, self.links, q)

    def rigid_tip(self, prog, theta, rate) -> tuple:
        """The undeformed arm's end effector (x, y, x', y') at (theta, rate) and its Jacobian
        J (2 x n): a column is k x (end - origin of link j)."""
        _, geo = self.undeformed(prog, theta)
        frames = _world_frames(prog, self.links, geo)
        ex, ey = frames[-1][4:]
        J = [prog.names([-(ey - f[3]) for f in frames]), prog.names([ex - f[2] for f in frames])]
        return (ex, ey, *prog.names([_vdot(row, rate) for row in J])), J

    def undeformed_gravity(self) -> Code:
        """The joint rows of the gravity term at (theta, q_e = 0) (n,)."""
        prog = Program("t", inline=self.inline)
        q, geo = self.undeformed(prog, self.q[:self.nl])
        g = rnea(prog, self.links, geo, q, self.zeros, self.zeros, self.base_acc(True),
                 self.complete, False)
        return prog.finish(g[:self.nl], [self.q])

    def mu_tip_feedback(self) -> Code:
        """Damaren 1998 eq. 39, ``-J(theta, 0)^T [Kd (rho_mu' - rho_d') + Kp (rho_mu - rho_d)]``
        with ``rho_mu = mu rho + (1 - mu) F(theta, 0)`` (n,); inputs q, v, the reference r, rd
        (n each), Kp, Kd (2 x 2, row-major) and mu."""
        n = self.nl
        prog, geo = self.start()
        ref, ref_rate = symbols("r", n), symbols("rd", n)
        Kp, Kd, mu = symbols("Kp", 4), symbols("Kd", 4), se.Symbol("mu")
        C, S, _, _, tx, ty = _world_frames(prog, self.links, geo)[-1]
        vx, vy = _velocities(prog, self.links, geo, self.v)[-1][2]
        tip = (tx, ty, *prog.names((C * vx - S * vy, S * vx + C * vy)))
        rigid, J = self.rigid_tip(prog, self.q[:n], self.v[:n])
        reference, _ = self.rigid_tip(prog, ref, ref_rate)
        e = prog.names([mu * tip[k] + (1 - mu) * rigid[k] - reference[k] for k in range(4)])
        force = prog.names([_sum([Kp[2 * r + c] * e[c] + Kd[2 * r + c] * e[2 + c]
                                  for c in range(2)]) for r in range(2)])
        tau = [-(J[0][j] * force[0] + J[1][j] * force[1]) for j in range(n)]
        return prog.finish(tau, [self.q, self.v, ref, ref_rate, Kp, Kd, [mu]])


def check_supported(model: Model) -> None:
    """The generator covers revolute chains on a fixed base (the seeds' arms); refuse the rest."""
    spec = model.spec
    unsupported = [f"joint {i + 1} is {kind}" for i, kind in enumerate(model.joint_kinds)
                   if kind != "revolute"]
    unsupported += [f"link {i + 1} has a root body" for i, link in enumerate(spec.links)
                    if link.root is not None]
    unsupported += [f"link {i + 1} has joint_angle {link.joint_angle:g}"
                    for i, link in enumerate(spec.links) if link.joint_angle]
    unsupported += [f"link {i + 1} has {link.segments} segments"
                    for i, link in enumerate(spec.links) if link.segments > 1]
    if spec.base is not None:
        unsupported.append("the arm has a flexible base")
    if unsupported:
        raise ModelError(f"codegen: {'; '.join(unsupported)}: generated models cover revolute "
                         "chains on a fixed base (use the engine for this arm)")


def derive(model: Model, functions=FUNCTIONS, rigid: Model | None = None) -> Derivation:
    """Generate the straight-line code of ``functions`` (names from ``FUNCTIONS`` and
    ``CONTROL_FUNCTIONS``) for ``model``; 'rigid_inverse_dynamics' is that of ``rigid`` (a model
    with rigid links, nq = n_links: the controller's, flexarm.control.rigid_model)."""
    check_supported(model)
    builders = {"model": _Builder(model)}
    if "rigid_inverse_dynamics" in functions:
        if rigid is None or rigid.nq != rigid.n_links or rigid.n_links != model.n_links:
            raise ModelError(f"codegen: rigid_inverse_dynamics needs a rigid model of "
                             f"{model.n_links} joints (flexarm.control.rigid_model)")
        check_supported(rigid)
        builders["rigid"] = _Builder(rigid)
    codes, seconds = {}, {}
    for name in functions:
        t0 = time.perf_counter()
        if name == "rigid_inverse_dynamics":
            codes[name] = builders["rigid"].inverse_dynamics()
        else:
            codes[name] = getattr(builders["model"], name)()
        seconds[name] = time.perf_counter() - t0
    return Derivation(model=model, codes=codes, seconds=seconds)
