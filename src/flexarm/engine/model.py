"""Model / Data split (Pinocchio style): an immutable packed Model built once from an ArmSpec, and
a Data workspace of preallocated arrays per thread of use.

``build_model(spec)`` evaluates each link's assumed-mode basis and modal integrals
(:mod:`flexarm.link.beam`), sums the bodies at every link tip, and packs everything into the flat
arrays the compiled kernels read (layout: :mod:`flexarm.engine.layout`, and
docs/dynamics.md). ``make_data(model)`` allocates the work arrays. Coordinates:
``q = (theta_1..theta_n, q_e of link 1, ..., q_e of link n)`` (docs/conventions.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from flexarm.choices import MOTOR_MODELS
from flexarm.link.beam import make_basis, modal_integrals
from flexarm.errors import ModelError
from flexarm.engine import layout as L
from flexarm.arm.spec import ArmSpec

__all__ = ["Model", "Data", "Body", "build_model", "make_data", "MOTOR_MODELS"]



def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Model:
    """The packed, immutable dynamics model of one arm (build with :func:`build_model`).

    Attributes
    ----------
    spec : ArmSpec
        The arm it was built from.
    geometric_stiffening : bool
        Foreshortening ``u = -1/2 q^T S q`` on (True) or off.
    motor_model : str
        'complete' (rotor kinetic energy ``1/2 J_r psi'^2``, gyroscopic coupling) or
        'approximate' (Bascetta: ``1/2 N^2 J_r theta'^2`` only).
    n_links, nq : int
        Number of links (joints); number of coordinates ``n_links + sum(n_modes)`` + the modes of
        the flexible base, whose coordinates 'qb.1'.. follow the joint coordinates.
    n_modes : tuple of int
        Modes per link.
    q_names : tuple of str
        'theta1'..'thetaN', then 'q1.1', 'q1.2', ..., 'qN.m'.
    q_offsets : tuple of int
        Index in q of each link's first elastic coordinate.
    bases : tuple of ModalBasis
        Each link's assumed-mode basis (n = 0 for rigid links).
    integrals : tuple of ModalIntegrals
        Each link's modal integrals (the true values, also when stiffening is off).
    bodies : tuple of Body
        Every packed row of the chain: the flexible base first when the arm has one, then the
        links (bases, integrals, n_modes and q_offsets above are those of the links only).
    joint_kinds : tuple of str
        'revolute' or 'prismatic' per link (the coordinate of a prismatic joint is in m).
    tip_mass, tip_inertia : ndarray (n_links,)
        Total point mass and rotary inertia at each link's tip (its tip body + the next joint's
        stator + the payload on the last link).
    rotor_inertia, gear_ratio : ndarray (n_links,)
        Rotor of the motor at each joint (0 and 1 without a motor).
    gravity : ndarray (2,)
        Gravity (m/s^2, world frame).
    K, D : ndarray (nq, nq)
        Stiffness and modal damping matrices (zero rows/columns for the joint angles).
    ilink, flink, modal, glob : ndarray
        The packed kernel arrays (columns and offsets: :mod:`flexarm.engine.layout`); ``kernel_args`` is the tuple of them.
    work_size : int
        Length of the float64 work array every kernel needs.
    """

    spec: ArmSpec
    geometric_stiffening: bool
    motor_model: str
    n_links: int
    nq: int
    n_modes: tuple
    q_names: tuple
    q_offsets: tuple
    bases: tuple
    integrals: tuple
    bodies: tuple
    joint_kinds: tuple
    tip_mass: np.ndarray
    tip_inertia: np.ndarray
    rotor_inertia: np.ndarray
    gear_ratio: np.ndarray
    gravity: np.ndarray
    K: np.ndarray
    D: np.ndarray
    ilink: np.ndarray
    flink: np.ndarray
    modal: np.ndarray
    glob: np.ndarray
    work_size: int
    kernel_args: tuple = field(repr=False)

    def link_of(self, index: int) -> int:
        """Link number (1-based) a coordinate index belongs to (0: the flexible base)."""
        if index < self.n_links:
            return index + 1
        for i in range(len(self.bodies) - 1, -1, -1):
            body = self.bodies[i]
            if index >= body.q_offset and body.n_modes:
                return body.joint + 1      # 0 for the flexible base
        raise IndexError(index)

    def elastic_slice(self, link: int) -> slice:
        """Slice of q holding the elastic coordinates of link ``link`` (0-based)."""
        o = self.q_offsets[link]
        return slice(o, o + self.n_modes[link])

    def __repr__(self) -> str:
        return (f"Model({self.spec.name or 'arm'!r}, n_links={self.n_links}, nq={self.nq}, "
                f"n_modes={self.n_modes}, geometric_stiffening={self.geometric_stiffening}, "
                f"motor_model={self.motor_model!r})")


class Data:
    """Preallocated work arrays for one model (not thread-safe: one Data per thread).

    Attributes
    ----------
    work : ndarray (model.work_size,)
        The kernels' scratch space.
    M : ndarray (nq, nq)
        Mass matrix output of :func:`flexarm.engine.dynamics.mass_matrix`.
    tau, acc, zeros : ndarray (nq,)
        Output vectors of rnea / forward dynamics, and a zero vector.
    energy : ndarray (3,)
        Kinetic, elastic, gravitational energy from the last :func:`flexarm.engine.dynamics.energy`.
    """

    def __init__(self, model: Model):
        self.work = np.zeros(model.work_size)
        self.M = np.zeros((model.nq, model.nq))
        self.tau = np.zeros(model.nq)
        self.acc = np.zeros(model.nq)
        self.zeros = np.zeros(model.nq)
        self.energy = np.zeros(3)


def make_data(model: Model) -> Data:
    """A fresh workspace for ``model``."""
    return Data(model)


class Body(NamedTuple):
    """One packed row of the chain: the flexible base (kind 'fixed') or a link.

    name ('base', 'link 1', ...), kind ('fixed', 'revolute', 'prismatic'), joint (index in q of
    the joint coordinate, -1 for the base), joint_angle (rad), length (m), n_modes, q_offset
    (index in q of the first elastic coordinate), basis and integrals (flexarm.link.beam).
    """

    name: str
    kind: str
    joint: int
    joint_angle: float
    length: float
    n_modes: int
    q_offset: int
    basis: object
    integrals: object


_PACKED_KINDS = {"fixed": L.JOINT_FIXED, "revolute": L.JOINT_REVOLUTE, "prismatic": L.JOINT_PRISMATIC}


def _tip_bodies(spec: ArmSpec, i: int) -> tuple[float, float]:
    """Total mass and inertia at the tip of link i (i = -1: the flexible base)."""
    links = spec.links
    m = J = 0.0
    link = spec.base if i < 0 else links[i]
    if link.tip is not None:
        m += link.tip.mass
        J += link.tip.inertia
    if i + 1 < len(links) and links[i + 1].motor is not None:
        m += links[i + 1].motor.stator_mass
        J += links[i + 1].motor.stator_inertia
    if i == len(links) - 1 and spec.payload is not None:
        m += spec.payload.mass
        J += spec.payload.inertia
    return float(m), float(J)


def _modal_block(mi, nm: int, damping_ratio: float, keep: bool):
    """One body's block of ``modal`` (layout order), its Kee and its modal damping diagonal;
    ``keep=False`` zeroes the stiffening integrals."""
    Kee = 0.5 * (np.asarray(mi.Kee) + np.asarray(mi.Kee).T)
    Mee = 0.5 * (np.asarray(mi.Mee) + np.asarray(mi.Mee).T)
    Dd = 2.0 * damping_ratio * np.sqrt(np.clip(np.diag(Kee) * np.diag(Mee), 0.0, None))
    z2 = np.zeros((nm, nm))
    sym = lambda A: 0.5 * (A + A.T)  # noqa: E731
    G3 = np.asarray(mi.G3).reshape(nm, nm, nm)
    G3 = 0.5 * (G3 + G3.transpose(1, 0, 2))
    G4 = np.asarray(mi.G4).reshape(nm, nm, nm, nm)
    G4 = (G4 + G4.transpose(1, 0, 2, 3) + G4.transpose(0, 1, 3, 2) + G4.transpose(1, 0, 3, 2)) / 4
    G4 = 0.5 * (G4 + G4.transpose(2, 3, 0, 1))
    block = [np.asarray(mi.P, float), np.asarray(mi.H, float), np.asarray(mi.phi_tip, float),
             np.asarray(mi.dphi_tip, float), Dd, Mee, Kee,
             sym(np.asarray(mi.S_tip, float)) if keep else z2,
             sym(np.asarray(mi.G1, float)) if keep else z2,
             sym(np.asarray(mi.G2, float)) if keep else z2,
             G3 if keep else np.zeros((nm,) * 3),
             G4 if keep else np.zeros((nm,) * 4)]
    flat = np.concatenate([np.ravel(b) for b in block]) if nm else np.zeros(0)
    assert flat.size == L.modal_block_size(nm)
    return flat, Kee, Dd


def build_model(spec: ArmSpec, geometric_stiffening: bool = True,
                motor_model: str = "complete") -> Model:
    """Build the packed dynamics model of an arm.

    Parameters
    ----------
    spec : ArmSpec
    geometric_stiffening : bool
        Keep the foreshortening terms (S_tip, G1..G4); False zeroes them in the packed arrays.
    motor_model : {'complete', 'approximate'}

    Returns
    -------
    Model

    Raises
    ------
    ModelError
        Unknown motor model, no links, a non-finite or negative parameter, or a 'clamped-tip'
        link with no mass.
    """
    if motor_model not in MOTOR_MODELS:
        raise ModelError(f"motor_model {motor_model!r}: expected one of {', '.join(MOTOR_MODELS)}")
    if not isinstance(spec, ArmSpec):
        raise ModelError(f"build_model needs an ArmSpec, got {type(spec).__name__}")
    if spec.space != "planar":
        raise ModelError(f"space = {spec.space!r}: the planar engine takes planar arms; build a spatial "
                         f"arm with flexarm.engine.spatial_model.build_spatial_model")
    nl = spec.n_links
    if nl < 1:
        raise ModelError("the arm has no links")
    gravity = np.asarray(spec.gravity, dtype=float).reshape(-1)
    if gravity.shape != (2,) or not np.all(np.isfinite(gravity)):
        raise ModelError(f"gravity {spec.gravity!r}: expected two finite numbers (m/s^2)")

    # the bodies: the flexible base (no joint) first, then the links; q = (joints, q_e of the
    # base, q_e of link 1, ...)
    chain = ([("base", spec.base, "fixed", -1, -1)] if spec.base is not None else [])
    chain += [(f"link {i + 1}", link, link.joint, i, i) for i, link in enumerate(spec.links)]
    nb = len(chain)
    body_modes = [int(link.modes) for _, link, _, _, _ in chain]
    nq = nl + sum(body_modes)
    q_names = [f"theta{i + 1}" for i in range(nl)]
    body_offsets = []
    off = nl
    for (name, _, _, _, i), nm in zip(chain, body_modes):
        body_offsets.append(off)
        q_names += [f"q{'b' if i < 0 else i + 1}.{j + 1}" for j in range(nm)]
        off += nm
    ilink, modal_size, work_size = L.link_offsets(
        body_modes, body_offsets, [_PACKED_KINDS[c[2]] for c in chain], [c[3] for c in chain], nq)
    flink = np.zeros((nb, L.FLINK_COLUMNS))
    modal_parts = []
    bodies = []
    K = np.zeros((nq, nq))
    D = np.zeros((nq, nq))
    tip_m = np.zeros(nl)
    tip_J = np.zeros(nl)
    rotor_J = np.zeros(nl)
    ratio = np.ones(nl)
    for b, (name, link, kind, joint, i) in enumerate(chain):
        l, mass, EI, nm = float(link.length), float(link.mass), float(link.EI), body_modes[b]
        for key, val in (("length", l), ("mass", mass), ("EI", EI), ("damping_ratio", link.damping_ratio),
                         ("joint_angle", link.joint_angle)):
            if not np.isfinite(val) or (key != "joint_angle" and val < 0) or (key == "length" and val == 0):
                raise ModelError(f"{name}: {key} = {val!r}: expected a finite number "
                                 f"{'> 0' if key == 'length' else '' if key == 'joint_angle' else '>= 0'}")
        mt, Jt = _tip_bodies(spec, i)
        root = link.root if i >= 0 and link.root is not None else None
        m_root, J_root = (float(root.mass), float(root.inertia)) if root is not None else (0.0, 0.0)
        for what, m_, J_ in (("tip", mt, Jt), ("root", m_root, J_root)):
            if not (np.isfinite(m_) and np.isfinite(J_) and m_ >= 0 and J_ >= 0):
                raise ModelError(f"{name}: {what} mass {m_!r} / inertia {J_!r}: expected finite numbers >= 0")
        J_r, N = 0.0, 1.0
        if i >= 0:
            tip_m[i], tip_J[i] = mt, Jt
            if link.motor is not None:
                J_r, N = float(link.motor.rotor_inertia), float(link.motor.gear_ratio)
                if not (np.isfinite(J_r) and J_r >= 0 and np.isfinite(N)):
                    raise ModelError(f"{name}: motor rotor_inertia {J_r!r} / gear_ratio "
                                     f"{N!r}: expected finite numbers, inertia >= 0")
            rotor_J[i], ratio[i] = J_r, N
        rho = mass / l
        if link.mode_kind == "clamped-tip" and nm > 0:
            if rho <= 0:
                raise ModelError(f"{name}: mode_kind 'clamped-tip' needs a link with mass > 0")
            basis = make_basis("clamped-tip", nm, l, mt / (rho * l), Jt / (rho * l**3))
        else:
            basis = make_basis(link.mode_kind, nm, l)
        mi = modal_integrals(basis, rho, EI)
        qo = body_offsets[b]
        bodies.append(Body(name, kind, joint, float(link.joint_angle), l, nm, qo, basis, mi))
        flat, Kee, Dd = _modal_block(mi, nm, float(link.damping_ratio), bool(geometric_stiffening))
        if not np.all(np.isfinite(flat)):
            raise ModelError(f"{name}: modal integrals are not finite")
        modal_parts.append(flat)
        K[qo:qo + nm, qo:qo + nm] = Kee
        D[qo:qo + nm, qo:qo + nm] = np.diag(Dd)
        flink[b, L.LENGTH], flink[b, L.MASS] = l, mass + m_root
        flink[b, L.FIRST_MOMENT], flink[b, L.SECOND_MOMENT] = mi.first_moment, mi.second_moment + J_root
        flink[b, L.TIP_MASS], flink[b, L.TIP_INERTIA] = mt, Jt
        flink[b, L.ROTOR_INERTIA], flink[b, L.GEAR_RATIO] = J_r, N
        flink[b, L.JOINT_ANGLE] = link.joint_angle
    first = nb - nl
    links = bodies[first:]
    modal = np.concatenate(modal_parts) if modal_size else np.zeros(1)
    glob = L.pack_glob(gravity, geometric_stiffening, motor_model == "complete")
    ilink, flink, modal, glob = (_readonly(a) for a in (ilink, flink, modal, glob))
    return Model(
        spec=spec, geometric_stiffening=bool(geometric_stiffening), motor_model=motor_model,
        n_links=nl, nq=nq, n_modes=tuple(b.n_modes for b in links), q_names=tuple(q_names),
        q_offsets=tuple(b.q_offset for b in links), bases=tuple(b.basis for b in links),
        integrals=tuple(b.integrals for b in links), bodies=tuple(bodies),
        joint_kinds=tuple(b.kind for b in links),
        tip_mass=_readonly(tip_m), tip_inertia=_readonly(tip_J), rotor_inertia=_readonly(rotor_J),
        gear_ratio=_readonly(ratio), gravity=_readonly(gravity.copy()), K=_readonly(K), D=_readonly(D),
        ilink=ilink, flink=flink, modal=modal, glob=glob, work_size=int(work_size),
        kernel_args=(ilink, flink, modal, glob),
    )

