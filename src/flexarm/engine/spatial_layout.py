"""The packed layout of a spatial model: the one module that knows where its numbers sit.

A spatial arm (docs/spatial.md) is packed, once, by :func:`flexarm.engine.spatial_model.
build_spatial_model` into :class:`SpatialArrays`, a NamedTuple of arrays with one leading row per
link (rows 0..n-1) and, with a flexible base, one more for the base (row n, last), *padded* to
the largest link: link i uses ``[i, :NG]`` of the station arrays, ``[i, :NR]``
of its reduced mass rows (docs/spatial.md section 4a), ``[i, :NY]`` of its in-plane bending
modes, ``[i, :NZ]`` out of plane, ``[i, :NT]`` of its torsion modes, and
``[i, :NE, :NE]`` (``NE = NY + NZ + NT``) of its elastic blocks, whose order is ``(q_y, q_z, q_t)``.
The sizes of link i are the named columns of ``ints[i]``. The kernels walk the rows in chain
order, ``ints[k, CHAIN]`` for k = 0, 1, ... (the base first), each row's inboard neighbour being
``ints[i, PARENT]`` (-1: the ground) and its outboard one ``ints[i, CHILD]`` (-1: none). Kernels index named fields and columns
only; the scratch arrays of :class:`SpatialWork` follow the same padding.

Spatial 6-vectors are ``(angular, linear)``: a frame acceleration is ``(w_dot, a_origin)``, a load
``(moment about the origin, force)``, both in the link frame's components.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["SpatialArrays", "SpatialWork", "INT_COLUMNS", "GLOB_SIZE", "make_work"]

# ---- ints columns ----------------------------------------------------------------------------
NY, NZ, NT, NE, NG = 0, 1, 2, 3, 4   # modes in plane, out of plane, torsion; their sum; stations
Q_JOINT, Q0 = 5, 6                     # index in q of the joint coordinate, of the first q_e
NR = 7                                 # reduced mass rows
KIND = 8                               # the row's joint: REVOLUTE, PRISMATIC or FIXED (the base)
PARENT, CHILD, CHAIN = 9, 10, 11       # inboard and outboard rows (-1: none), k-th row from the ground
INT_COLUMNS = 12

REVOLUTE, PRISMATIC, FIXED = 0, 1, 2

# ---- glob --------------------------------------------------------------------------------------
GRAVITY_X, GRAVITY_Y, GRAVITY_Z, COMPLETE_MOTOR = 0, 1, 2, 3
GLOB_SIZE = 4

ANGULAR, LINEAR = 0, 3                 # where the two halves of a 6-vector start
RIGID = 6                              # rows of the frame acceleration in a body's mass matrix


class SpatialArrays(NamedTuple):
    """Everything the spatial kernels read (padded per link; shapes with nl links, G stations,
    Y/Z/T modes per direction and E = Y + Z + T at most).

    ints (nl, INT_COLUMNS) int64; glob (GLOB_SIZE,); axis (nl, 3) unit joint axes (link frame: the
    turning axis of a revolute joint, the slide of a prismatic one); rotor_axis (nl, 3) the spin
    axis of the joint's rotor (link frame; 0 for the base);
    mount (nl, 3, 3) fixed mounting rotations; length (nl,);
    station_x (nl, G): Gauss stations (centre-line points for pictures);
    phi_y (nl, G, Y), phi_z (nl, G, Z): bending shapes at the stations;
    S_y (nl, G, Y, Y), S_z (nl, G, Z, Z): foreshortening matrices at the stations (0: stiffening off);
    row_one, row_x (nl, R), row_phi_y (nl, R, Y), row_phi_z (nl, R, Z), row_S_y (nl, R, Y, Y),
    row_S_z (nl, R, Z, Z): the reduced mass rows, values of (1, x, phi_y, phi_z, S_y, S_z) whose
    products summed over the R rows are the link's mass integrals ``int rho f g dx``;
    polar_inertia (nl,), polar_psi (nl, T), polar_psi_psi (nl, T, T): ``int rho I_p (1, psi,
    psi psi^T) dx``;
    tip_phi_y, tip_dphi_y (nl, Y), tip_phi_z, tip_dphi_z (nl, Z), tip_psi (nl, T): at x = l;
    tip_S_y (nl, Y, Y), tip_S_z (nl, Z, Z); K, D (nl, E, E) elastic stiffness and damping;
    tip_mass (nl,), tip_inertia (nl, 3, 3) (tip frame, about the tip point), root_mass (nl,),
    root_inertia (nl, 3, 3) (link frame); rotor_inertia, gear_ratio (nl,) of the motor at joint i.
    """

    ints: np.ndarray
    glob: np.ndarray
    axis: np.ndarray
    rotor_axis: np.ndarray
    mount: np.ndarray
    length: np.ndarray
    station_x: np.ndarray
    phi_y: np.ndarray
    phi_z: np.ndarray
    S_y: np.ndarray
    S_z: np.ndarray
    row_one: np.ndarray
    row_x: np.ndarray
    row_phi_y: np.ndarray
    row_phi_z: np.ndarray
    row_S_y: np.ndarray
    row_S_z: np.ndarray
    polar_inertia: np.ndarray
    polar_psi: np.ndarray
    polar_psi_psi: np.ndarray
    tip_phi_y: np.ndarray
    tip_dphi_y: np.ndarray
    tip_phi_z: np.ndarray
    tip_dphi_z: np.ndarray
    tip_psi: np.ndarray
    tip_S_y: np.ndarray
    tip_S_z: np.ndarray
    K: np.ndarray
    D: np.ndarray
    tip_mass: np.ndarray
    tip_inertia: np.ndarray
    root_mass: np.ndarray
    root_inertia: np.ndarray
    rotor_inertia: np.ndarray
    gear_ratio: np.ndarray


class SpatialWork(NamedTuple):
    """Scratch of the spatial kernels (one per thread of use), per link i (E = largest NE).

    Positions: R (world rotation), p (world origin), C (link frame -> parent link frame), Re
    (elastic tip rotation), d (tip point), offset (a prismatic joint's travel ``n d`` from its
    mounting point to the link origin, link frame; 0 otherwise), T_pos, T_rot (3, E): d(tip point)/dq_e and the tip
    rotation rate per q_e_dot, tip_axes (2, 3) the Cardan axes u2, u3. Velocities: w, v (link
    frame), w_tip, v_tip, c_tip (6) and c_joint (6) (velocity-product accelerations), psi_dot and gyro (3) of the rotor of joint i, tip_I
    (tip inertia in link axes), tip_bias (3); body (6+E, 6+E) and body_bias (6+E): the link's own
    mass matrix and velocity loads over (w_dot, a, q_e_ddot), first_moment (3) and link_mass
    (its stations and root body). Articulated: IA (6, 6), pA (6),
    I_tip (6, 6), p_tip (6), EG (E, 7) = E^-1 [G | h], chol (E, E), u (6), dj (1). Motion: acc (6),
    acc_tip (6), eta_dd (E), load (6), load_tip (6), psi_dd.

    Unindexed scratch of one kernel call (not per link), so that the kernels allocate nothing
    (the closed loop compiles them without reference counting, flexarm.jit.njit_borrowing):
    rot (2, 3, 3) rotations of the position pass; vec3 (10, 3) 3-vector rows of the passes;
    Phi, Phi_sum (3, E) and Lg (3, 3 + E) of a link's mass rows; vec6 (6, 6) 6-vector rows of
    the recursions; body_load (6 + E); body_rate (6 + E) a link's body velocity (energy);
    columns (3, nq_max): the mass matrix's zero rate, unit acceleration and column; ItTe (6, E)
    ``I_tip T_eta``, G (E, 7), Ia (2, 6, 6) and tmp (6, 6) of the articulated recursion.
    """

    R: np.ndarray
    p: np.ndarray
    C: np.ndarray
    Re: np.ndarray
    d: np.ndarray
    offset: np.ndarray
    T_pos: np.ndarray
    T_rot: np.ndarray
    tip_axes: np.ndarray
    w: np.ndarray
    v: np.ndarray
    w_tip: np.ndarray
    v_tip: np.ndarray
    c_tip: np.ndarray
    c_joint: np.ndarray
    psi_dot: np.ndarray
    gyro: np.ndarray
    tip_I: np.ndarray
    tip_bias: np.ndarray
    body: np.ndarray
    body_bias: np.ndarray
    first_moment: np.ndarray
    link_mass: np.ndarray
    IA: np.ndarray
    pA: np.ndarray
    I_tip: np.ndarray
    p_tip: np.ndarray
    EG: np.ndarray
    chol: np.ndarray
    u: np.ndarray
    dj: np.ndarray
    acc: np.ndarray
    acc_tip: np.ndarray
    eta_dd: np.ndarray
    load: np.ndarray
    load_tip: np.ndarray
    psi_dd: np.ndarray
    rot: np.ndarray
    vec3: np.ndarray
    Phi: np.ndarray
    Phi_sum: np.ndarray
    Lg: np.ndarray
    vec6: np.ndarray
    body_load: np.ndarray
    body_rate: np.ndarray
    columns: np.ndarray
    ItTe: np.ndarray
    G: np.ndarray
    Ia: np.ndarray
    tmp: np.ndarray


def make_work(n_links: int, max_elastic: int) -> SpatialWork:
    """Zeroed scratch for ``n_links`` links of at most ``max_elastic`` elastic coordinates (and one
    row more, for a flexible base; each row has at most one joint and E elastic coordinates,
    which bounds nq for the mass matrix's columns)."""
    n, E = n_links + 1, max_elastic
    shapes = dict(R=(n, 3, 3), p=(n, 3), C=(n, 3, 3), Re=(n, 3, 3), d=(n, 3), offset=(n, 3), T_pos=(n, 3, E),
                  T_rot=(n, 3, E), tip_axes=(n, 2, 3), w=(n, 3), v=(n, 3), w_tip=(n, 3),
                  v_tip=(n, 3), c_tip=(n, 6),
                  c_joint=(n, 6), psi_dot=(n,), gyro=(n, 3), tip_I=(n, 3, 3), tip_bias=(n, 3),
                  body=(n, 6 + E, 6 + E), body_bias=(n, 6 + E), first_moment=(n, 3), link_mass=(n,), IA=(n, 6, 6), pA=(n, 6),
                  I_tip=(n, 6, 6), p_tip=(n, 6), EG=(n, E, 7), chol=(n, E, E),
                  u=(n, 6), dj=(n,), acc=(n, 6), acc_tip=(n, 6), eta_dd=(n, E), load=(n, 6),
                  load_tip=(n, 6), psi_dd=(n,),
                  rot=(2, 3, 3), vec3=(10, 3), Phi=(3, E), Phi_sum=(3, E), Lg=(3, 3 + E),
                  vec6=(6, 6), body_load=(6 + E,), body_rate=(6 + E,), columns=(3, n * (1 + E)), ItTe=(6, E),
                  G=(E, 7), Ia=(2, 6, 6), tmp=(6, 6))
    return SpatialWork(**{name: np.zeros(shape) for name, shape in shapes.items()})
