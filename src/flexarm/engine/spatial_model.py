"""The spatial model: an arm whose joints turn about any axis and whose links bend in two planes
and twist (docs/spatial.md), packed once into :class:`~flexarm.engine.spatial_layout.SpatialArrays`.

``build_spatial_model(spec)`` reads a spatial ArmSpec (a planar one is read as a spatial arm in
the x-y plane: the same answers), evaluates each link's bases at Gauss stations and packs them.
Coordinates: ``q = (theta_1..theta_n, (q_y, q_z, q_t) of the flexible base, of link 1, ...,
of link n)``; a prismatic joint's coordinate is its travel in m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from flexarm.arm.spec import ArmSpec, SpatialLink
from flexarm.choices import MOTOR_MODELS
from flexarm.errors import ModelError
from flexarm.link.beam import foreshortening_matrix, gauss_points, make_basis, modal_integrals

# the packed layout (spatial_layout, as L) and the torsion shapes (link.shaft) are imported by the
# functions that pack a spatial arm: a planar run, which only asks isinstance(model,
# SpatialModel), never loads them

__all__ = ["SpatialModel", "build_spatial_model", "with_spatial_modes", "mounting_rotation", "body_inertia"]


@dataclass(frozen=True, eq=False)
class SpatialModel:
    """The packed spatial model of one arm (build with :func:`build_spatial_model`).

    Attributes
    ----------
    spec : ArmSpec
    geometric_stiffening : bool
    motor_model : {'complete', 'approximate'}
    n_links, nq : int
    n_modes : tuple of (int, int, int)
        (in-plane, out-of-plane, torsion) modes per link.
    q_names : tuple of str
        'theta1'.., then 'qb.y1'.. (the flexible base), 'q1.y1', 'q1.z1', 'q1.t1', ...
    q_offsets : tuple of int
        Index in q of each link's first elastic coordinate.
    bases : tuple of (ModalBasis, ModalBasis)
        In-plane and out-of-plane bending bases per link.
    base_modes : tuple of (int, int, int)
        The flexible base's (in-plane, out-of-plane, torsion) modes; () without one.
    base_offset : int
        Index in q of the base's first elastic coordinate (n_links; meaningful with a base).
    gravity : ndarray (3,)
    K, D : ndarray (nq, nq)
    arrays : SpatialArrays
        The packed kernel input (:mod:`flexarm.engine.spatial_layout`).
    max_elastic : int
        The largest number of elastic coordinates of a link (the padding of the work arrays).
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
    gravity: np.ndarray
    K: np.ndarray
    D: np.ndarray
    arrays: L.SpatialArrays = field(repr=False)
    max_elastic: int = 0
    base_modes: tuple = ()
    base_offset: int = 0

    @property
    def joint_kinds(self) -> tuple:
        """'revolute' or 'prismatic' per link (as :attr:`flexarm.engine.model.Model.joint_kinds`)."""
        return tuple(link.joint for link in self.spec.links)

    def elastic_slice(self, link: int) -> slice:
        """Slice of q holding the elastic coordinates (q_y, q_z, q_t) of link ``link`` (0-based)."""
        o = self.q_offsets[link]
        return slice(o, o + sum(self.n_modes[link]))


def _rotation_xyz(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def mounting_rotation(link) -> np.ndarray:
    """The fixed rotation (3, 3) of a link's mounting frame: ``Rz(joint_angle) Rz Ry Rx(mount_rpy)``."""
    sp = link.spatial or SpatialLink()
    return _rotation_xyz(0.0, 0.0, link.joint_angle) @ _rotation_xyz(*sp.mount_rpy)


def body_inertia(body) -> np.ndarray:
    """A rigid body's 3x3 inertia: its ``inertia_matrix``, else ``inertia`` about every axis."""
    if body is None:
        return np.zeros((3, 3))
    matrix = getattr(body, "inertia_matrix", None)
    return np.array(matrix, dtype=float).reshape(3, 3) if matrix is not None else body.inertia * np.eye(3)


def _tip_bodies(spec: ArmSpec, i: int) -> tuple[float, np.ndarray]:
    """Total mass and 3x3 inertia (tip frame) at the tip of link i (i = -1: the flexible base):
    its tip body, the next joint's stator, the payload on the last link."""
    links = spec.links
    link = spec.base if i < 0 else links[i]
    m, J = 0.0, np.zeros((3, 3))
    if link.tip is not None:
        m, J = m + link.tip.mass, J + body_inertia(link.tip)
    if i + 1 < len(links) and links[i + 1].motor is not None:
        motor = links[i + 1].motor
        m, J = m + motor.stator_mass, J + motor.stator_inertia * np.eye(3)
    if i == len(links) - 1 and spec.payload is not None:
        m, J = m + spec.payload.mass, J + body_inertia(spec.payload)
    return m, J


def _bending_basis(link, n: int, tip_mass: float, tip_inertia: float):
    rho, l = link.mass_per_length, link.length
    if link.mode_kind == "clamped-tip" and n:
        if rho <= 0:
            raise ModelError(f"mode_kind 'clamped-tip' needs a link with mass > 0, got mass = {link.mass!r}")
        return make_basis("clamped-tip", n, l, tip_mass / (rho * l), tip_inertia / (rho * l**3))
    return make_basis(link.mode_kind, n, l)


def _station_count(bases, nt: int, length: float) -> int:
    """Gauss stations for products of up to four modes: ``24 + 1.5 max(beta l)`` (as the planar
    modal integrals), the torsion wave numbers ``mu l`` included."""
    from flexarm.link.shaft import shaft_wave_numbers

    waves = [float(np.nanmax(b.beta_l)) for b in bases if b.n and np.isfinite(b.beta_l).any()]
    waves += [float(shaft_wave_numbers(nt, length)[-1] * length)] if nt else []
    return int(24 + 1.5 * max(waves, default=0.0))


def _joint_axis(link) -> np.ndarray:
    """The joint's unit axis in the link frame. A planar link (no spatial keys) turns about z, or
    slides along its mounting frame's x axis: ``Rz(-joint_angle) e_x`` in the link frame."""
    if link.spatial is None:
        beta = link.joint_angle
        return np.array([math.cos(beta), -math.sin(beta), 0.0]) if link.joint == "prismatic" else np.array([0.0, 0.0, 1.0])
    axis = np.asarray(link.spatial.axis, dtype=float)
    return axis / np.linalg.norm(axis)


def _rotor_axis(link) -> np.ndarray:
    """The rotor's spin axis in the link frame: the joint axis of a revolute joint, the link
    frame's z axis on a prismatic one (a pinion or pulley driving the slide: the planar engine's
    rotor, which turns with the mounting frame's angle plus N d)."""
    return _joint_axis(link) if link.joint == "revolute" else np.array([0.0, 0.0, 1.0])


def _check_link(where: str, link, sp: SpatialLink) -> None:
    axis = np.asarray(sp.axis, dtype=float)
    if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-12:
        raise ModelError(f"{where}: axis = {sp.axis!r}: expected three finite numbers, not all 0")
    for key, value, needed in (("EI_y", sp.EI_y, sp.modes_out_of_plane), ("GJ", sp.GJ, sp.torsion_modes),
                               ("polar_mass", sp.polar_mass, sp.torsion_modes)):
        if not (math.isfinite(value) and value >= 0) or (needed and value <= 0):
            raise ModelError(f"{where}: {key} = {value!r}: expected a finite number "
                             f"{'> 0 (the link has modes that need it)' if needed else '>= 0'}")


def with_spatial_modes(spec: ArmSpec, counts) -> ArmSpec:
    """The arm with ``counts = (in-plane, out-of-plane, torsion)`` modes on every flexible link and
    a flexible base (an entry None keeps each link's own; a link without modes stays rigid; a
    ``mode_kind = 'linear'`` link takes at most 1 in-plane)."""
    ny, nz, nt = counts

    def one(link):
        sp = link.spatial or SpatialLink()
        if not link.modes + sp.modes_out_of_plane + sp.torsion_modes:
            return link
        sp = replace(sp, modes_out_of_plane=sp.modes_out_of_plane if nz is None else int(nz),
                     torsion_modes=sp.torsion_modes if nt is None else int(nt))
        n = link.modes if ny is None else min(int(ny), 1) if link.mode_kind == "linear" else int(ny)
        return replace(link, modes=n, spatial=sp)

    return replace(spec, links=tuple(map(one, spec.links)),
                   base=None if spec.base is None else one(spec.base))


def build_spatial_model(spec: ArmSpec, geometric_stiffening: bool = True,
                        motor_model: str = "complete", modes_per_link=None) -> SpatialModel:
    """Pack a spatial arm for the compiled spatial kernels.

    Parameters
    ----------
    spec : ArmSpec
        ``space = 'spatial'`` (a planar spec is read in the x-y plane); revolute and prismatic
        joints, optionally on a flexible base.
    geometric_stiffening : bool
        Foreshortening of both bending planes on (True) or off.
    motor_model : {'complete', 'approximate'}
    modes_per_link : (int or None, int or None, int or None), optional
        (in-plane, out-of-plane, torsion) modes of every link instead of the file's
        (:func:`with_spatial_modes`; the model's ``spec`` is the arm with them).

    Returns
    -------
    SpatialModel

    Raises
    ------
    ModelError
        Unknown motor model, a zero axis, a missing stiffness or inertia for the modes asked for.
    """
    from flexarm.engine import spatial_layout as L

    if motor_model not in MOTOR_MODELS:
        raise ModelError(f"motor_model {motor_model!r}: expected one of {', '.join(MOTOR_MODELS)}")
    if modes_per_link is not None:
        spec = with_spatial_modes(spec, modes_per_link)
    nl = spec.n_links
    gravity = np.zeros(3)
    gravity[:len(spec.gravity)] = spec.gravity
    # the packed rows: links 0..nl-1, then the flexible base; q = (joints, base q_e, links' q_e)
    bodies = list(enumerate(spec.links)) + ([(-1, spec.base)] if spec.base is not None else [])
    per_row, names, off = {}, [f"theta{i + 1}" for i in range(nl)], nl
    for i, link in sorted(bodies, key=lambda b: b[0]):
        sp = link.spatial or SpatialLink()
        _check_link("base" if i < 0 else f"link {i + 1}", link, sp)
        mt, Jt = _tip_bodies(spec, i)
        ny, nz, nt = int(link.modes), int(sp.modes_out_of_plane), int(sp.torsion_modes)
        bases = (_bending_basis(link, ny, mt, Jt[2, 2]), _bending_basis(link, nz, mt, Jt[1, 1]))
        per_row[i] = (link, sp, mt, Jt, (ny, nz, nt), bases, off)
        tag = "b" if i < 0 else str(i + 1)
        names += [f"q{tag}.{t}{j + 1}" for t, n in zip("yzt", (ny, nz, nt)) for j in range(n)]
        off += ny + nz + nt
    rows = [per_row[i] for i in range(nl)] + ([per_row[-1]] if spec.base is not None else [])
    nq = off
    G = max(_station_count(r[5], r[4][2], r[0].length) for r in rows)
    Y, Z, T = (max(r[4][k] for r in rows) for k in range(3))
    E = max(sum(r[4]) for r in rows)
    mass = [mass_rows(r[0].mass_per_length, r[5], r[0].length, G, geometric_stiffening) for r in rows]
    arrays = _empty_arrays(len(rows), G, max(x.shape[0] for x in mass), Y, Z, T, E)
    K, D = np.zeros((nq, nq)), np.zeros((nq, nq))
    for row, (link, sp, mt, Jt, n, bases, q0) in enumerate(rows):
        _pack_rows(arrays, row, mass[row], n)
        Ke, De = _pack_link(arrays, row, link, sp, mt, Jt, n, bases, q0, geometric_stiffening)
        sl = slice(q0, q0 + sum(n))
        K[sl, sl], D[sl, sl] = Ke, De
    _pack_chain(arrays, spec)
    arrays.glob[[L.GRAVITY_X, L.GRAVITY_Y, L.GRAVITY_Z]] = gravity
    arrays.glob[L.COMPLETE_MOTOR] = 1.0 if motor_model == "complete" else 0.0
    for a in arrays:
        a.flags.writeable = False
    links = rows[:nl]
    return SpatialModel(spec=spec, geometric_stiffening=bool(geometric_stiffening), motor_model=motor_model,
                        n_links=nl, nq=nq, n_modes=tuple(r[4] for r in links), q_names=tuple(names),
                        q_offsets=tuple(r[6] for r in links), bases=tuple(r[5] for r in links),
                        gravity=gravity, K=K, D=D, arrays=arrays, max_elastic=E,
                        base_modes=per_row[-1][4] if spec.base is not None else (), base_offset=nl)


def _pack_chain(a: L.SpatialArrays, spec: ArmSpec) -> None:
    """Joint kinds, joint coordinates, axes and the chain order of the rows (the base, row n,
    first); the base has no joint (FIXED, no coordinate, no rotor)."""
    from flexarm.engine import spatial_layout as L

    nl = spec.n_links
    order = ([nl] if spec.base is not None else []) + list(range(nl))
    for k, row in enumerate(order):
        a.ints[k, L.CHAIN] = row
        a.ints[row, L.PARENT] = order[k - 1] if k else -1
        a.ints[row, L.CHILD] = order[k + 1] if k + 1 < len(order) else -1
    for i, link in enumerate(spec.links):
        a.ints[i, L.KIND] = L.PRISMATIC if link.joint == "prismatic" else L.REVOLUTE
        a.axis[i], a.rotor_axis[i] = _joint_axis(link), _rotor_axis(link)
    if spec.base is not None:
        a.ints[nl, L.KIND], a.ints[nl, L.Q_JOINT] = L.FIXED, -1
        a.axis[nl] = a.rotor_axis[nl] = 0.0
        a.rotor_inertia[nl], a.gear_ratio[nl] = 0.0, 1.0


def _empty_arrays(nl: int, G: int, R: int, Y: int, Z: int, T: int, E: int) -> L.SpatialArrays:
    from flexarm.engine import spatial_layout as L

    shapes = dict(glob=(L.GLOB_SIZE,), axis=(nl, 3), rotor_axis=(nl, 3), mount=(nl, 3, 3), length=(nl,),
                  station_x=(nl, G), phi_y=(nl, G, Y), phi_z=(nl, G, Z), S_y=(nl, G, Y, Y),
                  S_z=(nl, G, Z, Z), row_one=(nl, R), row_x=(nl, R), row_phi_y=(nl, R, Y),
                  row_phi_z=(nl, R, Z), row_S_y=(nl, R, Y, Y), row_S_z=(nl, R, Z, Z),
                  polar_inertia=(nl,), polar_psi=(nl, T), polar_psi_psi=(nl, T, T),
                  tip_phi_y=(nl, Y), tip_dphi_y=(nl, Y), tip_phi_z=(nl, Z),
                  tip_dphi_z=(nl, Z), tip_psi=(nl, T), tip_S_y=(nl, Y, Y), tip_S_z=(nl, Z, Z),
                  K=(nl, E, E), D=(nl, E, E), tip_mass=(nl,), tip_inertia=(nl, 3, 3),
                  root_mass=(nl,), root_inertia=(nl, 3, 3), rotor_inertia=(nl,), gear_ratio=(nl,))
    fields = {name: np.zeros(shape) for name, shape in shapes.items()}
    return L.SpatialArrays(ints=np.zeros((nl, L.INT_COLUMNS), dtype=np.int64), **fields)


ROW_RTOL = 1e-14
"""Directions of the weighted station samples (columns scaled to unit norm) with a singular value
below ROW_RTOL x the largest are dropped from the reduced mass rows: the mass integrals then
change by about ROW_RTOL**2 relative."""


def mass_rows(mass_per_length: float, bases: tuple, length: float, points: int,
              stiffening: bool) -> np.ndarray:
    """The reduced mass rows of one link (docs/spatial.md section 4a), (R, F).

    Every mass integral of the link is ``int rho f g dx`` for f, g in the span of the station
    functions ``F(x) = (1, x, phi_y, phi_z, S_y (flat), S_z (flat))``. On the ``points``-point
    Gauss rule these are ``W^T W`` with ``W[g] = sqrt(rho w_g) F(x_g)``; with the thin SVD
    ``W = P diag(sigma) V^T`` (rank R) the rows ``P^T W`` give the same products over R rows
    instead of ``points`` stations, R at most the number of independent station functions.
    """
    x, w = gauss_points(length, points)
    columns = [np.ones_like(x), x]
    for basis in bases:
        if basis.n:
            columns += list(basis.shapes(x))
    for basis in bases:
        if basis.n:
            S = foreshortening_matrix(basis, x) if stiffening else np.zeros((x.size, basis.n, basis.n))
            columns += list(S.reshape(x.size, -1).T)
    W = np.sqrt(mass_per_length * w)[:, None] * np.column_stack(columns)
    scale = np.linalg.norm(W, axis=0)
    scale[scale == 0.0] = 1.0
    P, sigma, _ = np.linalg.svd(W / scale, full_matrices=False)
    rank = int(np.sum(sigma > ROW_RTOL * sigma[0])) if sigma.size and sigma[0] > 0 else 0
    return P[:, :rank].T @ W


def _pack_rows(a: L.SpatialArrays, i: int, rows: np.ndarray, n: tuple) -> None:
    """Row i of the reduced mass-row arrays from :func:`mass_rows`' columns."""
    from flexarm.engine import spatial_layout as L

    ny, nz = n[0], n[1]
    R = rows.shape[0]
    a.ints[i, L.NR] = R
    a.row_one[i, :R], a.row_x[i, :R] = rows[:, 0], rows[:, 1]
    at = 2
    a.row_phi_y[i, :R, :ny] = rows[:, at:at + ny]
    a.row_phi_z[i, :R, :nz] = rows[:, at + ny:at + ny + nz]
    at += ny + nz
    a.row_S_y[i, :R, :ny, :ny] = rows[:, at:at + ny * ny].reshape(R, ny, ny)
    at += ny * ny
    a.row_S_z[i, :R, :nz, :nz] = rows[:, at:at + nz * nz].reshape(R, nz, nz)


def _pack_link(a: L.SpatialArrays, i: int, link, sp: SpatialLink, mt: float, Jt: np.ndarray,
               n: tuple, bases: tuple, q0: int, stiffening: bool) -> tuple[np.ndarray, np.ndarray]:
    """Fill row i of the arrays; returns the link's elastic K and D blocks."""
    from flexarm.engine import spatial_layout as L
    from flexarm.link.shaft import shaft_shapes, shaft_stiffness

    ny, nz, nt = n
    l, rho = float(link.length), float(link.mass_per_length)
    G = a.station_x.shape[1]
    x, w = gauss_points(l, G)
    a.ints[i, [L.NY, L.NZ, L.NT, L.NE, L.NG, L.Q_JOINT, L.Q0]] = (ny, nz, nt, ny + nz + nt, G, i, q0)
    a.mount[i] = mounting_rotation(link)
    a.length[i] = l
    a.station_x[i] = x
    stiff_blocks, mass_diag = [], []
    for basis, EI, shapes, S, tip, dtip, tip_S in (
            (bases[0], link.EI, a.phi_y, a.S_y, a.tip_phi_y, a.tip_dphi_y, a.tip_S_y),
            (bases[1], sp.EI_y, a.phi_z, a.S_z, a.tip_phi_z, a.tip_dphi_z, a.tip_S_z)):
        m = basis.n
        if not m:
            stiff_blocks.append(np.zeros((0, 0)))
            continue
        shapes[i, :, :m] = basis.shapes(x).T
        tip[i, :m], dtip[i, :m] = basis.shapes([l])[:, 0], basis.shapes([l], 1)[:, 0]
        if stiffening:
            S[i, :, :m, :m] = foreshortening_matrix(basis, x)
            tip_S[i, :m, :m] = foreshortening_matrix(basis, [l])[0]
        mi = modal_integrals(basis, rho, EI)
        stiff_blocks.append(0.5 * (mi.Kee + mi.Kee.T))
        mass_diag.append(np.diag(mi.Mee))
    if nt:
        psi = shaft_shapes(nt, l, x)                     # (nt, G)
        a.polar_inertia[i] = sp.polar_mass * w.sum()
        a.polar_psi[i, :nt] = sp.polar_mass * (psi @ w)
        a.polar_psi_psi[i, :nt, :nt] = sp.polar_mass * (psi * w) @ psi.T
        a.tip_psi[i, :nt] = shaft_shapes(nt, l, [l])[:, 0]
    else:
        a.polar_inertia[i] = sp.polar_mass * l
    stiff_blocks.append(shaft_stiffness(nt, l, sp.GJ))
    mass_diag.append(np.full(nt, sp.polar_mass * l))
    ne = ny + nz + nt
    Ke = np.zeros((ne, ne))
    at = 0
    for blk in stiff_blocks:
        Ke[at:at + len(blk), at:at + len(blk)] = blk
        at += len(blk)
    md = np.concatenate(mass_diag) if mass_diag else np.zeros(0)
    De = np.diag(2.0 * link.damping_ratio * np.sqrt(np.clip(np.diag(Ke) * md, 0.0, None)))
    a.K[i, :ne, :ne], a.D[i, :ne, :ne] = Ke, De
    a.tip_mass[i], a.tip_inertia[i] = mt, Jt
    if link.root is not None:
        a.root_mass[i], a.root_inertia[i] = link.root.mass, body_inertia(link.root)
    if link.motor is not None:
        a.rotor_inertia[i], a.gear_ratio[i] = link.motor.rotor_inertia, link.motor.gear_ratio
    else:
        a.gear_ratio[i] = 1.0
    return Ke, De
