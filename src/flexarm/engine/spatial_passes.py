"""The two passes every spatial kernel starts with (docs/spatial.md sections 2-4).

:func:`position_pass` (q only): link rotations and origins, the tip point ``d``, its partials
``T_pos = dd/dq_e``, the elastic tip rotation ``Re`` and ``T_rot`` (tip angular velocity per
``q_e_dot``), and the tip bodies' inertia in link axes. :func:`velocity_pass` (q, v): the frame
velocities, the velocity-product accelerations ``c_joint``, ``c_tip``, the rotor rates and
gyroscopic moments, and each link's own mass matrix and velocity loads over its reduced mass
rows (docs/spatial.md section 4a). Both write into
:class:`~flexarm.engine.spatial_layout.SpatialWork`.

The helpers address vectors and 3x3 matrices as ``(stack, index)`` pairs rather than as views
``stack[i]``: each view costs Numba two atomic reference-count updates, which made up half of a
call's time when taken per link and per mass row. For the same reason both passes are inlined
into the kernels: a compiled call taking the two NamedTuples updates the counts of all their
~70 arrays on entry and again on return.
"""

from __future__ import annotations

import numpy as np

from flexarm.engine import spatial_layout as L
from flexarm.jit import njit

__all__ = ["position_pass", "velocity_pass", "joint_rate", "cross", "axis_rotation", "station_point",
           "columns_times", "mat3_mul", "mat3t_vec"]

# rows of the 3-vector scratch of velocity_pass
_WM, _VREL, _T1, _T2, _DDOT, _WREL, _R, _RDOT, _ACC, _ACC_SUM = range(10)  # of SpatialWork.vec3


@njit(cache=True, inline="always")
def cross(A, a, B, b, out, o):
    """``out[o] = A[a] x B[b]`` (stacks of 3-vectors; out[o] must alias neither)."""
    out[o, 0] = A[a, 1] * B[b, 2] - A[a, 2] * B[b, 1]
    out[o, 1] = A[a, 2] * B[b, 0] - A[a, 0] * B[b, 2]
    out[o, 2] = A[a, 0] * B[b, 1] - A[a, 1] * B[b, 0]


@njit(cache=True, inline="always")
def mat3_vec(A, a, x, xi, out, o):
    """``out[o] = A[a] x[xi]`` (stacks of 3x3 matrices and of 3-vectors)."""
    for r in range(3):
        out[o, r] = A[a, r, 0] * x[xi, 0] + A[a, r, 1] * x[xi, 1] + A[a, r, 2] * x[xi, 2]


@njit(cache=True, inline="always")
def mat3t_vec(A, a, x, xi, x0, out, o, o0):
    """``out[o, o0:o0 + 3] = A[a]^T x[xi, x0:x0 + 3]``."""
    for r in range(3):
        out[o, o0 + r] = A[a, 0, r] * x[xi, x0] + A[a, 1, r] * x[xi, x0 + 1] + A[a, 2, r] * x[xi, x0 + 2]


@njit(cache=True, inline="always")
def mat3_mul(A, a, B, b, out, o):
    """``out[o] = A[a] B[b]`` (stacks of 3x3; out[o] must alias neither)."""
    for r in range(3):
        for c in range(3):
            out[o, r, c] = A[a, r, 0] * B[b, 0, c] + A[a, r, 1] * B[b, 1, c] + A[a, r, 2] * B[b, 2, c]


@njit(cache=True, inline="always")
def axis_rotation(axes, i, angle, out, o):
    """Rodrigues: ``out[o] = I + sin(a) [n]x + (1 - cos(a)) [n]x^2``, n = axes[i] a unit vector."""
    c, s = np.cos(angle), np.sin(angle)
    k = 1.0 - c
    n0, n1, n2 = axes[i, 0], axes[i, 1], axes[i, 2]
    out[o, 0, 0] = c + k * n0 * n0
    out[o, 0, 1] = k * n0 * n1 - s * n2
    out[o, 0, 2] = k * n0 * n2 + s * n1
    out[o, 1, 0] = k * n1 * n0 + s * n2
    out[o, 1, 1] = c + k * n1 * n1
    out[o, 1, 2] = k * n1 * n2 - s * n0
    out[o, 2, 0] = k * n2 * n0 - s * n1
    out[o, 2, 1] = k * n2 * n1 + s * n0
    out[o, 2, 2] = c + k * n2 * n2


@njit(cache=True, inline="always")
def columns_times(T, i, x, x0, n, out, o, o0):
    """``out[o, o0:o0 + 3] = T[i, :, :n] @ x[x0:x0 + n]`` for a (nl, 3, E) partials stack."""
    for r in range(3):
        total = 0.0
        for j in range(n):
            total += T[i, r, j] * x[x0 + j]
        out[o, o0 + r] = total


@njit(cache=True, inline="always")
def _tip_angles(m, i, q, q0):
    """Cardan angles (az, ay, ax) of link i's tip: in-plane slope, minus out-of-plane slope, twist."""
    ny, nz, nt = m.ints[i, L.NY], m.ints[i, L.NZ], m.ints[i, L.NT]
    az = ay = ax = 0.0
    for j in range(ny):
        az += m.tip_dphi_y[i, j] * q[q0 + j]
    for j in range(nz):
        ay -= m.tip_dphi_z[i, j] * q[q0 + ny + j]
    for j in range(nt):
        ax += m.tip_psi[i, j] * q[q0 + ny + nz + j]
    return az, ay, ax


@njit(cache=True, inline="always")
def _dot3(S, i, j, q, q0, n):
    """``S[i, j, :n] . q[q0:q0 + n]``."""
    total = 0.0
    for c in range(n):
        total += S[i, j, c] * q[q0 + c]
    return total


@njit(cache=True, inline="always")
def _quadratic3(S, i, q, q0, n):
    """``q.S[i] q`` over n coordinates starting at q0 (S (nl, n, n))."""
    total = 0.0
    for j in range(n):
        total += q[q0 + j] * _dot3(S, i, j, q, q0, n)
    return total


@njit(cache=True, inline="always")
def _dot4(S, i, k, j, q, q0, n):
    """``S[i, k, j, :n] . q[q0:q0 + n]``."""
    total = 0.0
    for c in range(n):
        total += S[i, k, j, c] * q[q0 + c]
    return total


@njit(cache=True, inline="always")
def _quadratic4(S, i, k, q, q0, n):
    """``q.S[i, k] q`` (S (nl, K, n, n))."""
    total = 0.0
    for j in range(n):
        total += q[q0 + j] * _dot4(S, i, k, j, q, q0, n)
    return total


@njit(cache=True, inline="always")
def _point(X, PY, PZ, SY, SZ, i, k, ny, nz, q, q0, r, ri, Phi):
    """Centre-line point ``r[ri]`` and ``Phi = dr/dq_e`` (first ny + nz columns) of station (or
    reduced mass row) k of link i, from the packed values ``X[i, k]`` (x), ``PY, PZ`` (shapes)
    and ``SY, SZ`` (foreshortening)."""
    r[ri, 0], r[ri, 1], r[ri, 2] = X[i, k], 0.0, 0.0
    for j in range(ny):
        Sq = _dot4(SY, i, k, j, q, q0, ny)
        r[ri, 0] -= 0.5 * q[q0 + j] * Sq
        r[ri, 1] += PY[i, k, j] * q[q0 + j]
        Phi[0, j], Phi[1, j], Phi[2, j] = -Sq, PY[i, k, j], 0.0
    for j in range(nz):
        Sq = _dot4(SZ, i, k, j, q, q0 + ny, nz)
        r[ri, 0] -= 0.5 * q[q0 + ny + j] * Sq
        r[ri, 2] += PZ[i, k, j] * q[q0 + ny + j]
        Phi[0, ny + j], Phi[1, ny + j], Phi[2, ny + j] = -Sq, 0.0, PZ[i, k, j]


@njit(cache=True)
def station_point(m, i, g, q, r, Phi):
    """Centre-line point r (3,) of station g of link i and ``Phi = dr/dq_e`` (3, NE) (link frame)."""
    for j in range(Phi.shape[1]):
        Phi[0, j] = Phi[1, j] = Phi[2, j] = 0.0
    point = np.empty((1, 3))
    _point(m.station_x, m.phi_y, m.phi_z, m.S_y, m.S_z, i, g, m.ints[i, L.NY], m.ints[i, L.NZ],
           q, m.ints[i, L.Q0], point, 0, Phi)
    r[0], r[1], r[2] = point[0, 0], point[0, 1], point[0, 2]


@njit(cache=True, inline="always")
def _cardan(az, ay, ax, out, o):
    """``out[o] = Rz(az) Ry(ay) Rx(ax)``."""
    cz, sz, cy, sy, cx, sx = np.cos(az), np.sin(az), np.cos(ay), np.sin(ay), np.cos(ax), np.sin(ax)
    out[o, 0, 0], out[o, 1, 0], out[o, 2, 0] = cz * cy, sz * cy, -sy
    out[o, 0, 1], out[o, 1, 1], out[o, 2, 1] = -sz * cx + cz * sy * sx, cz * cx + sz * sy * sx, cy * sx
    out[o, 0, 2], out[o, 1, 2], out[o, 2, 2] = sz * sx + cz * sy * cx, -cz * sx + sz * sy * cx, cy * cx
    return cz, sz, cy, sy


@njit(cache=True, inline="always")
def _tip_point(m, w, i, q, q0, ny, nz, nt):
    """Tip point d, ``T_pos = dd/dq_e`` and the bending columns of ``T_rot`` of link i."""
    w.d[i, 0] = m.length[i] - 0.5 * (_quadratic3(m.tip_S_y, i, q, q0, ny)
                                     + _quadratic3(m.tip_S_z, i, q, q0 + ny, nz))
    w.d[i, 1] = w.d[i, 2] = 0.0
    for j in range(ny + nz + nt):
        for r in range(3):
            w.T_pos[i, r, j] = w.T_rot[i, r, j] = 0.0
    for j in range(ny):
        w.d[i, 1] += m.tip_phi_y[i, j] * q[q0 + j]
        w.T_pos[i, 0, j] = -_dot3(m.tip_S_y, i, j, q, q0, ny)
        w.T_pos[i, 1, j] = m.tip_phi_y[i, j]
        w.T_rot[i, 2, j] = m.tip_dphi_y[i, j]
    for j in range(nz):
        w.d[i, 2] += m.tip_phi_z[i, j] * q[q0 + ny + j]
        w.T_pos[i, 0, ny + j] = -_dot3(m.tip_S_z, i, j, q, q0 + ny, nz)
        w.T_pos[i, 2, ny + j] = m.tip_phi_z[i, j]


@njit(cache=True, inline="always")
def joint_rate(m, i, v):
    """The joint rate of row i (0 for the flexible base, which has no joint: its Q_JOINT of -1
    reads v's last entry, times 0). Branch-free, as every joint-kind test in the kernels: a
    branch around array accesses keeps Numba from pruning the reference counts of the whole
    inlined kernel (measured: 2.4 -> 6.1 us per velocity pass on spatial_waist)."""
    return v[m.ints[i, L.Q_JOINT]] * (1.0 * (m.ints[i, L.KIND] != L.FIXED))


@njit(cache=True, inline="always")
def position_pass(m, w, q):
    """Frames, tip points and their partials of every link (section 2), in chain order."""
    nl = m.ints.shape[0]
    rot, shift = w.rot, w.vec3                            # Rot(n, theta), M Rot; shift in row _T1
    for row in range(nl):
        i = m.ints[row, L.CHAIN]
        parent, kind = m.ints[i, L.PARENT], m.ints[i, L.KIND]
        ny, nz, nt = m.ints[i, L.NY], m.ints[i, L.NZ], m.ints[i, L.NT]
        q0 = m.ints[i, L.Q0]
        axis_rotation(m.axis, i, q[m.ints[i, L.Q_JOINT]] if kind == L.REVOLUTE else 0.0, rot, 0)
        travel = q[m.ints[i, L.Q_JOINT]] if kind == L.PRISMATIC else 0.0
        for r in range(3):
            w.offset[i, r] = travel * m.axis[i, r]        # a prismatic joint's n d (link frame)
        if parent < 0:
            mat3_mul(m.mount, i, rot, 0, w.C, i)
            for r in range(3):
                for c in range(3):
                    w.R[i, r, c] = w.C[i, r, c]
            mat3_vec(w.R, i, w.offset, i, w.p, i)
        else:
            mat3_mul(m.mount, i, rot, 0, rot, 1)
            mat3_mul(w.Re, parent, rot, 1, w.C, i)
            mat3_mul(w.R, parent, w.C, i, w.R, i)
            mat3_vec(w.R, parent, w.d, parent, shift, _T1)
            for r in range(3):
                w.p[i, r] = w.p[parent, r] + shift[_T1, r]
            if kind == L.PRISMATIC:                       # + R_i n d
                mat3_vec(w.R, i, w.offset, i, shift, _T1)
                for r in range(3):
                    w.p[i, r] += shift[_T1, r]
        _tip_point(m, w, i, q, q0, ny, nz, nt)
        # elastic tip rotation Re = Rz(az) Ry(ay) Rx(ax), its Cardan axes u2 = Rz e_y, u3 = Rz Ry e_x
        az, ay, ax = _tip_angles(m, i, q, q0)
        cz, sz, cy, sy = _cardan(az, ay, ax, w.Re, i)
        u = w.tip_axes
        u[i, 0, 0], u[i, 0, 1], u[i, 0, 2] = -sz, cz, 0.0
        u[i, 1, 0], u[i, 1, 1], u[i, 1, 2] = cz * cy, sz * cy, -sy
        for j in range(nz):
            for k in range(3):
                w.T_rot[i, k, ny + j] = -m.tip_dphi_z[i, j] * u[i, 0, k]
        for j in range(nt):
            for k in range(3):
                w.T_rot[i, k, ny + nz + j] = m.tip_psi[i, j] * u[i, 1, k]
        mat3_mul(w.Re, i, m.tip_inertia, i, rot, 0)
        for r in range(3):
            for c in range(3):
                w.tip_I[i, r, c] = (rot[0, r, 0] * w.Re[i, c, 0] + rot[0, r, 1] * w.Re[i, c, 1]
                                    + rot[0, r, 2] * w.Re[i, c, 2])


@njit(cache=True, inline="always")
def velocity_pass(m, w, q, v):
    """Frame velocities, velocity-product accelerations, rotor terms and each link's own mass
    matrix and velocity loads (sections 3-4). Needs :func:`position_pass` first."""
    nl = m.ints.shape[0]
    complete = m.glob[L.COMPLETE_MOTOR] > 0.5
    s, Phi, Lg, Phi_sum = w.vec3, w.Phi, w.Lg, w.Phi_sum
    Lg[0, 0] = Lg[1, 1] = Lg[2, 2] = 0.0                  # the diagonal of -[r]x
    for row in range(nl):
        i = m.ints[row, L.CHAIN]
        parent, kind = m.ints[i, L.PARENT], m.ints[i, L.KIND]
        ny, nz, ne = m.ints[i, L.NY], m.ints[i, L.NZ], m.ints[i, L.NE]
        q0, thd = m.ints[i, L.Q0], joint_rate(m, i, v)
        # the mounting frame's motion, the joint and its rotor
        if parent < 0:
            s[_WM, :] = 0.0
            w.v[i, :] = 0.0
        else:
            mat3t_vec(w.C, i, w.w_tip, parent, 0, s, _WM, 0)
            mat3t_vec(w.C, i, w.v_tip, parent, 0, w.v, i, 0)
        cross(s, _WM, m.rotor_axis, i, s, _T1)
        w.psi_dot[i] = (m.rotor_axis[i, 0] * s[_WM, 0] + m.rotor_axis[i, 1] * s[_WM, 1]
                        + m.rotor_axis[i, 2] * s[_WM, 2] + m.gear_ratio[i] * thd)
        gyro = m.rotor_inertia[i] * w.psi_dot[i] if complete else 0.0
        for k in range(3):
            w.gyro[i, k] = gyro * s[_T1, k]
        turn = thd * (1.0 * (kind == L.REVOLUTE))
        _joint_motion(m, w, i, turn, thd - turn, s)       # the base: thd = 0
        # the tip: velocity and velocity-product acceleration (T_rot's Cardan rate terms)
        columns_times(w.T_pos, i, v, q0, ne, s, _DDOT, 0)
        columns_times(w.T_rot, i, v, q0, ne, s, _WREL, 0)
        cross(w.w, i, w.d, i, s, _T1)
        for k in range(3):
            w.w_tip[i, k] = w.w[i, k] + s[_WREL, k]
            w.v_tip[i, k] = w.v[i, k] + s[_T1, k] + s[_DDOT, k]
        adz, ady, adx = _tip_angles(m, i, v, q0)
        u = w.tip_axes[i]
        s[_VREL, 0], s[_VREL, 1], s[_VREL, 2] = 0.0, 0.0, adz        # e_z rate
        cross(s, _VREL, u, 0, s, _T1)
        for k in range(3):
            s[_T2, k] = ady * s[_T1, k]                   # ady (adz e_z x u2)
            s[_VREL, k] += ady * u[0, k]
        cross(s, _VREL, u, 1, s, _T1)
        for k in range(3):
            s[_T2, k] += adx * s[_T1, k]                  # + adx ((adz e_z + ady u2) x u3)
        cross(w.w, i, s, _WREL, s, _T1)
        for k in range(3):
            w.c_tip[i, k] = s[_T2, k] + s[_T1, k]
        cross(w.w, i, w.d, i, s, _T1)
        cross(w.w, i, s, _T1, s, _T2)                     # w x (w x d)
        cross(w.w, i, s, _DDOT, s, _T1)
        for k in range(3):
            w.c_tip[i, 3 + k] = s[_T2, k] + 2.0 * s[_T1, k]
        w.c_tip[i, 3] -= _quadratic3(m.tip_S_y, i, v, q0, ny) + _quadratic3(m.tip_S_z, i, v, q0 + ny, nz)
        mat3_vec(w.tip_I, i, w.w_tip, i, s, _T1)
        cross(w.w_tip, i, s, _T1, w.tip_bias, i)
        _body(m, w, i, q, v, Phi, Lg, Phi_sum, s)


@njit(cache=True, inline="always")
def _joint_motion(m, w, i, turn, slide, s):
    """Link i's rate and origin velocity from its mounting frame's (rate w_m = s[_WM]) and
    ``c_joint``: a revolute joint turns at ``turn`` about n (``w = w_m + turn n``, ``c_joint =
    (turn w_m x n, 0)``), a prismatic one slides at ``slide`` along n, its travel o = n d
    (``v += w_m x o + slide n``, ``c_joint = (0, w_m x (w_m x o) + 2 slide w_m x n)``); the
    other rate is 0 (both for the base). Uses the scratch rows _T2, _R, _RDOT."""
    cross(s, _WM, m.axis, i, s, _T2)                      # w_m x n
    cross(s, _WM, w.offset, i, s, _R)                     # w_m x o
    cross(s, _WM, s, _R, s, _RDOT)                        # w_m x (w_m x o)
    for k in range(3):
        w.w[i, k] = s[_WM, k] + turn * m.axis[i, k]
        w.v[i, k] += s[_R, k] + slide * m.axis[i, k]
        w.c_joint[i, k] = turn * s[_T2, k]
        w.c_joint[i, 3 + k] = s[_RDOT, k] + 2.0 * slide * s[_T2, k]


@njit(cache=True, inline="always")
def _body(m, w, i, q, v, Phi, Lg, Phi_sum, s):
    """Link i's own mass matrix over (w_dot, a_origin, q_e_ddot) and its velocity loads: point
    masses summed over the link's reduced mass rows (section 4a), the sections' torsion
    integrals and the root body. The rows of a_origin come from the sums of c, c r, c Phi and
    c a_bias (its velocity column of each row is c I)."""
    ny, nz, ne, q0 = m.ints[i, L.NY], m.ints[i, L.NZ], m.ints[i, L.NE], m.ints[i, L.Q0]
    n, nb = 6 + ne, 6 + ny + nz
    Mb, bb = w.body, w.body_bias
    for a in range(n):
        bb[i, a] = 0.0
        for b in range(n):
            Mb[i, a, b] = 0.0
    w.first_moment[i, :] = 0.0
    s[_ACC_SUM, :] = 0.0
    Phi_sum[:, :] = 0.0
    mass = 0.0
    for k in range(m.ints[i, L.NR]):
        c = m.row_one[i, k]
        _point(m.row_x, m.row_phi_y, m.row_phi_z, m.row_S_y, m.row_S_z, i, k, ny, nz, q, q0,
               s, _R, Phi)
        mass += c * c
        for a in range(3):
            w.first_moment[i, a] += c * s[_R, a]
            total = 0.0
            for j in range(ny + nz):
                total += Phi[a, j] * v[q0 + j]
                Phi_sum[a, j] += c * Phi[a, j]
            s[_RDOT, a] = total
        # a_bias = w x (w x r) + 2 w x r_dot + r_ddot(quadratic part)
        cross(w.w, i, s, _R, s, _T1)
        cross(w.w, i, s, _T1, s, _ACC)
        cross(w.w, i, s, _RDOT, s, _T1)
        for a in range(3):
            s[_ACC, a] += 2.0 * s[_T1, a]
        s[_ACC, 0] -= (_quadratic4(m.row_S_y, i, k, v, q0, ny)
                       + _quadratic4(m.row_S_z, i, k, v, q0 + ny, nz))
        for a in range(3):
            s[_ACC_SUM, a] += c * s[_ACC, a]
        # L = [-[r]x | c I | Phi]: the point's velocity per (w, v_origin, q_e_dot), without its
        # c I columns
        Lg[0, 1], Lg[0, 2] = s[_R, 2], -s[_R, 1]
        Lg[1, 0], Lg[1, 2] = -s[_R, 2], s[_R, 0]
        Lg[2, 0], Lg[2, 1] = s[_R, 1], -s[_R, 0]
        for j in range(ny + nz):
            Lg[0, 3 + j], Lg[1, 3 + j], Lg[2, 3 + j] = Phi[0, j], Phi[1, j], Phi[2, j]
        _accumulate(Mb, bb, i, Lg, s, nb - 3)
    _origin_rows(w, i, ny + nz, mass, Phi_sum, s)
    mass += m.root_mass[i]
    _sections(m, w, i, v)
    for a in range(n):
        for b in range(a):
            Mb[i, a, b] = Mb[i, b, a]
    w.link_mass[i] = mass
    for a in range(3):
        Mb[i, 3 + a, 3 + a] += m.root_mass[i]
        for b in range(3):
            Mb[i, a, b] += m.root_inertia[i, a, b]
    mat3_vec(m.root_inertia, i, w.w, i, s, _T1)
    cross(w.w, i, s, _T1, s, _ACC)
    for a in range(3):
        bb[i, a] += s[_ACC, a]


@njit(cache=True, inline="always")
def _origin_rows(w, i, nb, mass, Phi_sum, s):
    """Upper triangle of the a_origin rows of link i's mass matrix: ``(sum c^2) I``, ``[f]x^T``
    against w_dot (f = sum c r the first moment), ``sum c Phi`` against q_e''; and their loads
    ``sum c a_bias``."""
    f0, f1, f2 = w.first_moment[i, 0], w.first_moment[i, 1], w.first_moment[i, 2]
    Mb = w.body
    Mb[i, 0, 4], Mb[i, 0, 5] = -f2, f1                    # (-[f]x)[k, a] at [a, 3 + k]
    Mb[i, 1, 3], Mb[i, 1, 5] = f2, -f0
    Mb[i, 2, 3], Mb[i, 2, 4] = -f1, f0
    for k in range(3):
        Mb[i, 3 + k, 3 + k] = mass
        w.body_bias[i, 3 + k] = s[_ACC_SUM, k]
        for j in range(nb):
            Mb[i, 3 + k, 6 + j] = Phi_sum[k, j]


@njit(cache=True, inline="always")
def _sections(m, w, i, v):
    """The sections' inertia ``rho I_p dx`` about the link axis, turning at ``w_x + psi.q_t_dot``:
    upper triangle of the mass rows (e_x, psi) and the bias ``w x (J Omega e_x)``, from the
    integrals ``int rho I_p (1, psi, psi psi^T)``."""
    nb, nt, q0 = m.ints[i, L.NY] + m.ints[i, L.NZ], m.ints[i, L.NT], m.ints[i, L.Q0]
    Mb = w.body
    Mb[i, 0, 0] += m.polar_inertia[i]
    spin = m.polar_inertia[i] * w.w[i, 0]                # int rho I_p Omega
    for k in range(nt):
        c = 6 + nb + k
        Mb[i, 0, c] += m.polar_psi[i, k]
        spin += m.polar_psi[i, k] * v[q0 + nb + k]
        for kk in range(k, nt):
            Mb[i, c, 6 + nb + kk] += m.polar_psi_psi[i, k, kk]
    w.body_bias[i, 1] += spin * w.w[i, 2]
    w.body_bias[i, 2] -= spin * w.w[i, 1]


@njit(cache=True, inline="always")
def _accumulate(Mb, bb, i, Lg, s, n):
    """Upper triangle of ``Mb[i] += Lg^T Lg`` and ``bb[i] += Lg^T acc`` (acc = s[_ACC]) over the
    w_dot and q_e'' columns: Lg (3, n) holds columns 0-2 (w_dot) and then those of q_e'' (at
    6 + j in Mb)."""
    a0, a1, a2 = s[_ACC, 0], s[_ACC, 1], s[_ACC, 2]
    for a in range(n):
        la0, la1, la2 = Lg[0, a], Lg[1, a], Lg[2, a]
        row = a if a < 3 else a + 3
        bb[i, row] += la0 * a0 + la1 * a1 + la2 * a2
        for b in range(a, n):
            Mb[i, row, b if b < 3 else b + 3] += la0 * Lg[0, b] + la1 * Lg[1, b] + la2 * Lg[2, b]
