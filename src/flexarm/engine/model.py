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
from flexarm.link.beam import make_basis, modal_integrals, stiffening_factors
from flexarm.errors import ModelError
from flexarm.engine import layout as L
from flexarm.arm.spec import MAX_SEGMENTS, WELDABLE_MODE_KINDS, ArmSpec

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
        Elastic coordinates per link (its modes times its segments).
    q_names : tuple of str
        'theta1'..'thetaN', then 'q1.1', 'q1.2', ..., 'qN.m' ('q1s2.1': mode 1 of segment 2 of
        a link with ``segments > 1``).
    q_offsets : tuple of int
        Index in q of each link's first elastic coordinate (a link's coordinates, all its
        segments', are contiguous: :meth:`elastic_slice`).
    bases : tuple of ModalBasis
        Each link's assumed-mode basis (n = 0 for rigid links); of its first segment for a
        segmented link.
    integrals : tuple of ModalIntegrals
        Each link's modal integrals (the true values, also when stiffening is off); of its first
        segment for a segmented link.
    bodies : tuple of Body
        Every packed row of the chain: the flexible base first when the arm has one, then the
        links, a segmented link as one row per segment (welded: kind 'fixed').
    link_bodies : tuple of tuple of int
        The indices in ``bodies`` of each link's segments, root first.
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
    link_bodies: tuple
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
                return body.link + 1      # 0 for the flexible base
        raise IndexError(index)

    def elastic_slice(self, link: int) -> slice:
        """Slice of q holding the elastic coordinates of link ``link`` (0-based), all its
        segments'."""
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
    """One packed row of the chain: the flexible base (kind 'fixed'), a link, or one segment of
    a segmented link (its first segment carries the link's joint, the others are welded to the
    tip frame of the one before: kind 'fixed').

    name ('base', 'link 1', 'link 1 segment 2', ...), kind ('fixed', 'revolute', 'prismatic'),
    joint (index in q of the joint coordinate, -1 for a fixed body), joint_angle (rad), length
    (m), n_modes, q_offset (index in q of the first elastic coordinate), basis and integrals
    (flexarm.link.beam), link (0-based link it belongs to, -1 for the base) and segment
    (0-based, within the link).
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
    link: int = -1
    segment: int = 0


class _Row(NamedTuple):
    """One body of the chain before packing: its name, the Link it is (a piece of), its kind,
    joint coordinate (-1: none), link index (-1: the base), segment and the link's segment count."""

    name: str
    link: object
    kind: str
    joint: int
    index: int
    segment: int
    of: int


def _chain(spec: ArmSpec) -> list[_Row]:
    """The bodies of the chain: the flexible base, then every link cut into its segments (the
    first carries the joint, the rest are welded: docs/large-deflection.md)."""
    rows = [_Row("base", spec.base, "fixed", -1, -1, 0, 1)] if spec.base is not None else []
    for i, link in enumerate(spec.links):
        n = link.segments
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_SEGMENTS:
            raise ModelError(f"link {i + 1}: segments = {n!r}: expected an integer 1..{MAX_SEGMENTS}")
        if n > 1 and link.mode_kind not in WELDABLE_MODE_KINDS:
            raise ModelError(f"link {i + 1}: segments = {n}: expected 1 with mode_kind "
                             f"{link.mode_kind!r} (welded segments are clamped at their roots)")
        rows.append(_Row(f"link {i + 1}", link, link.joint, i, i, 0, n))
        rows += [_Row(f"link {i + 1} segment {k + 1}", link, "fixed", -1, i, k, n) for k in range(1, n)]
    return rows


def _coordinate_name(row: _Row, j: int) -> str:
    """'qb.1' (base), 'q2.1' (link 2), 'q2s3.1' (segment 3 of a segmented link 2)."""
    owner = "b" if row.index < 0 else str(row.index + 1)
    return f"q{owner}{f's{row.segment + 1}' if row.of > 1 else ''}.{j + 1}"


def _outboard_load(row: _Row, tip_mass: float, tip_inertia: float) -> tuple[float, float]:
    """Mass and rotary inertia (about the segment's tip) that a segment's clamped-tip modes carry:
    the link's tip bodies plus, inboard of the last segment, the rest of the link as a rigid
    body (docs/large-deflection.md, section 3)."""
    rest = float(row.link.length) * (row.of - 1 - row.segment) / row.of
    rho = float(row.link.mass) / float(row.link.length)
    return (tip_mass + rho * rest,
            tip_inertia + tip_mass * rest**2 + rho * rest**3 / 3.0)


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


def _modal_block(mi, nm: int, damping_ratio: float, keep: bool, factors):
    """One body's block of ``modal`` (layout order), its Kee and its modal damping diagonal;
    ``keep=False`` zeroes the stiffening integrals. ``factors``: (U (R, n, n), B (R, n)) of
    :func:`flexarm.link.beam.stiffening_factors` (R = 0 when ``keep`` is False)."""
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
             G4 if keep else np.zeros((nm,) * 4), factors[0], factors[1]]
    flat = np.concatenate([np.ravel(b) for b in block]) if nm else np.zeros(0)
    assert flat.size == L.modal_block_size(nm, factors[1].shape[0])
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

    # the bodies: the flexible base (no joint) first, then the links, each cut into its welded
    # segments; q = (joints, q_e of the base, q_e of link 1's segments, ...)
    chain = _chain(spec)
    nb = len(chain)
    body_modes = [int(row.link.modes) for row in chain]
    nq = nl + sum(body_modes)
    q_names = [f"theta{i + 1}" for i in range(nl)]
    body_offsets = []
    off = nl
    for row, nm in zip(chain, body_modes):
        body_offsets.append(off)
        q_names += [_coordinate_name(row, j) for j in range(nm)]
        off += nm
    flink = np.zeros((nb, L.FLINK_COLUMNS))
    modal_parts = []
    ranks = []
    bodies = []
    K = np.zeros((nq, nq))
    D = np.zeros((nq, nq))
    tip_m = np.zeros(nl)
    tip_J = np.zeros(nl)
    rotor_J = np.zeros(nl)
    ratio = np.ones(nl)
    for b, row in enumerate(chain):
        name, i, nm = row.name, row.index, body_modes[b]
        link = row.link
        l, mass, EI = float(link.length) / row.of, float(link.mass) / row.of, float(link.EI)
        for key, val in (("length", l), ("mass", mass), ("EI", EI), ("damping_ratio", link.damping_ratio),
                         ("joint_angle", link.joint_angle)):
            if not np.isfinite(val) or (key != "joint_angle" and val < 0) or (key == "length" and val == 0):
                raise ModelError(f"{name}: {key} = {val!r}: expected a finite number "
                                 f"{'> 0' if key == 'length' else '' if key == 'joint_angle' else '>= 0'}")
        mt, Jt = _tip_bodies(spec, i)
        root = link.root if i >= 0 and link.root is not None and row.segment == 0 else None
        m_root, J_root = (float(root.mass), float(root.inertia)) if root is not None else (0.0, 0.0)
        for what, m_, J_ in (("tip", mt, Jt), ("root", m_root, J_root)):
            if not (np.isfinite(m_) and np.isfinite(J_) and m_ >= 0 and J_ >= 0):
                raise ModelError(f"{name}: {what} mass {m_!r} / inertia {J_!r}: expected finite numbers >= 0")
        J_r, N = 0.0, 1.0
        if i >= 0 and row.segment == 0:
            tip_m[i], tip_J[i] = mt, Jt
            if link.motor is not None:
                J_r, N = float(link.motor.rotor_inertia), float(link.motor.gear_ratio)
                if not (np.isfinite(J_r) and J_r >= 0 and np.isfinite(N)):
                    raise ModelError(f"{name}: motor rotor_inertia {J_r!r} / gear_ratio "
                                     f"{N!r}: expected finite numbers, inertia >= 0")
            rotor_J[i], ratio[i] = J_r, N
        rho = mass / l
        # the segments of a cut link carry clamped-tip modes for the load outboard of them (the
        # link's mode_kind sets the basis of an uncut link: docs/large-deflection.md, section 3)
        kind = link.mode_kind if row.of == 1 else "clamped-tip"
        if kind == "clamped-tip" and nm > 0:
            if rho <= 0:
                raise ModelError(f"{name}: mode_kind 'clamped-tip' (and segments > 1) needs a "
                                 f"link with mass > 0")
            m_out, J_out = _outboard_load(row, mt, Jt)
            basis = make_basis("clamped-tip", nm, l, m_out / (rho * l), J_out / (rho * l**3))
        else:
            basis = make_basis(kind, nm, l)
        if row.segment < row.of - 1:   # the next segment is welded here: no tip bodies
            mt, Jt = 0.0, 0.0
        mi = modal_integrals(basis, rho, EI)
        qo = body_offsets[b]
        bodies.append(Body(name, row.kind, row.joint, float(link.joint_angle) if row.segment == 0 else 0.0,
                           l, nm, qo, basis, mi, i, row.segment))
        keep = bool(geometric_stiffening) and nm > 0
        factors = stiffening_factors(basis, rho) if keep else (np.zeros((0, nm, nm)), np.zeros((0, nm)))
        ranks.append(factors[1].shape[0])
        flat, Kee, Dd = _modal_block(mi, nm, float(link.damping_ratio), keep, factors)
        if not np.all(np.isfinite(flat)):
            raise ModelError(f"{name}: modal integrals are not finite")
        modal_parts.append(flat)
        K[qo:qo + nm, qo:qo + nm] = Kee
        D[qo:qo + nm, qo:qo + nm] = np.diag(Dd)
        flink[b, L.LENGTH], flink[b, L.MASS] = l, mass + m_root
        flink[b, L.FIRST_MOMENT], flink[b, L.SECOND_MOMENT] = mi.first_moment, mi.second_moment + J_root
        flink[b, L.TIP_MASS], flink[b, L.TIP_INERTIA] = mt, Jt
        flink[b, L.ROTOR_INERTIA], flink[b, L.GEAR_RATIO] = J_r, N
        flink[b, L.JOINT_ANGLE] = bodies[-1].joint_angle
    ilink, modal_size, work_size = L.link_offsets(
        body_modes, body_offsets, [_PACKED_KINDS[row.kind] for row in chain],
        [row.joint for row in chain], nq, ranks)
    link_bodies = tuple(tuple(b for b, row in enumerate(chain) if row.index == i) for i in range(nl))
    links = [bodies[group[0]] for group in link_bodies]
    modal = np.concatenate(modal_parts) if modal_size else np.zeros(1)
    glob = L.pack_glob(gravity, geometric_stiffening, motor_model == "complete")
    ilink, flink, modal, glob = (_readonly(a) for a in (ilink, flink, modal, glob))
    return Model(
        spec=spec, geometric_stiffening=bool(geometric_stiffening), motor_model=motor_model,
        n_links=nl, nq=nq, n_modes=tuple(sum(body_modes[b] for b in group) for group in link_bodies),
        q_names=tuple(q_names), link_bodies=link_bodies,
        q_offsets=tuple(b.q_offset for b in links), bases=tuple(b.basis for b in links),
        integrals=tuple(b.integrals for b in links), bodies=tuple(bodies),
        joint_kinds=tuple(b.kind for b in links),
        tip_mass=_readonly(tip_m), tip_inertia=_readonly(tip_J), rotor_inertia=_readonly(rotor_J),
        gear_ratio=_readonly(ratio), gravity=_readonly(gravity.copy()), K=_readonly(K), D=_readonly(D),
        ilink=ilink, flink=flink, modal=modal, glob=glob, work_size=int(work_size),
        kernel_args=(ilink, flink, modal, glob),
    )

