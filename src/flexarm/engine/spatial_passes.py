"""The two passes every spatial kernel starts with (docs/spatial.md sections 2-4).

:func:`position_pass` (q only): link rotations and origins, the tip point ``d``, its partials
``T_pos = dd/dq_e``, the elastic tip rotation ``Re`` and ``T_rot`` (tip angular velocity per
``q_e_dot``), and the tip bodies' inertia in link axes. :func:`velocity_pass` (q, v): the frame
velocities, the velocity-product accelerations ``c_joint``, ``c_tip``, the rotor rates and
gyroscopic moments, and each link's own mass matrix and velocity loads over its Gauss stations.
Both write into :class:`~flexarm.engine.spatial_layout.SpatialWork`.
"""

from __future__ import annotations

import numpy as np

from flexarm.engine import spatial_layout as L
from flexarm.jit import njit

__all__ = ["position_pass", "velocity_pass", "cross", "axis_rotation", "station_point", "columns_times"]


@njit(cache=True, inline="always")
def cross(a, b, out):
    """``out = a x b`` (3-vectors; out must not alias a or b)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def axis_rotation(n, angle, out):
    """Rodrigues: ``out = I + sin(a) [n]x + (1 - cos(a)) [n]x^2`` (n a unit vector)."""
    c, s = np.cos(angle), np.sin(angle)
    k = 1.0 - c
    out[0, 0] = c + k * n[0] * n[0]
    out[0, 1] = k * n[0] * n[1] - s * n[2]
    out[0, 2] = k * n[0] * n[2] + s * n[1]
    out[1, 0] = k * n[1] * n[0] + s * n[2]
    out[1, 1] = c + k * n[1] * n[1]
    out[1, 2] = k * n[1] * n[2] - s * n[0]
    out[2, 0] = k * n[2] * n[0] - s * n[1]
    out[2, 1] = k * n[2] * n[1] + s * n[0]
    out[2, 2] = c + k * n[2] * n[2]


@njit(cache=True, inline="always")
def columns_times(T, x, x0, n, out):
    """``out = T[:, :n] @ x[x0:x0 + n]`` for a (3, E) partials array."""
    for r in range(3):
        total = 0.0
        for j in range(n):
            total += T[r, j] * x[x0 + j]
        out[r] = total


@njit(cache=True)
def _tip_axes(az, ay, u2, u3):
    """The Cardan axes of ``Re = Rz(az) Ry(ay) Rx(ax)``: ``u2 = Rz e_y``, ``u3 = Rz Ry e_x``."""
    u2[0], u2[1], u2[2] = -np.sin(az), np.cos(az), 0.0
    u3[0], u3[1], u3[2] = np.cos(az) * np.cos(ay), np.sin(az) * np.cos(ay), -np.sin(ay)


@njit(cache=True)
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


@njit(cache=True)
def _quadratic(S, q, q0, n):
    """``q.S q`` over n coordinates starting at q0 (S (n, n) view)."""
    total = 0.0
    for j in range(n):
        row = 0.0
        for k in range(n):
            row += S[j, k] * q[q0 + k]
        total += q[q0 + j] * row
    return total


@njit(cache=True)
def station_point(m, i, g, q, r, Phi):
    """Centre-line point r (3,) of station g of link i and ``Phi = dr/dq_e`` (3, NE) (link frame)."""
    ny, nz, q0 = m.ints[i, L.NY], m.ints[i, L.NZ], m.ints[i, L.Q0]
    r[0], r[1], r[2] = m.station_x[i, g], 0.0, 0.0
    for j in range(Phi.shape[1]):
        Phi[0, j] = Phi[1, j] = Phi[2, j] = 0.0
    for j in range(ny):
        Sq = 0.0
        for k in range(ny):
            Sq += m.S_y[i, g, j, k] * q[q0 + k]
        r[0] -= 0.5 * q[q0 + j] * Sq
        r[1] += m.phi_y[i, g, j] * q[q0 + j]
        Phi[0, j], Phi[1, j] = -Sq, m.phi_y[i, g, j]
    for j in range(nz):
        Sq = 0.0
        for k in range(nz):
            Sq += m.S_z[i, g, j, k] * q[q0 + ny + k]
        r[0] -= 0.5 * q[q0 + ny + j] * Sq
        r[2] += m.phi_z[i, g, j] * q[q0 + ny + j]
        Phi[0, ny + j], Phi[2, ny + j] = -Sq, m.phi_z[i, g, j]


@njit(cache=True)
def position_pass(m, w, q):
    """Frames, tip points and their partials of every link (section 2)."""
    nl = m.ints.shape[0]
    rot = np.empty((3, 3))
    tmp = np.empty((3, 3))
    u2, u3 = np.empty(3), np.empty(3)
    for i in range(nl):
        ny, nz, nt = m.ints[i, L.NY], m.ints[i, L.NZ], m.ints[i, L.NT]
        q0 = m.ints[i, L.Q0]
        axis_rotation(m.axis[i], q[m.ints[i, L.Q_JOINT]], rot)
        C, R = w.C[i], w.R[i]
        C[:, :] = m.mount[i] @ rot
        if i == 0:
            R[:, :] = C
            w.p[i, :] = 0.0
        else:
            tmp[:, :] = w.Re[i - 1] @ C
            C[:, :] = tmp
            R[:, :] = w.R[i - 1] @ C
            w.p[i, :] = w.p[i - 1] + w.R[i - 1] @ w.d[i - 1]
        # tip point d and T_pos = dd/dq_e
        d, Tp, Tr = w.d[i], w.T_pos[i], w.T_rot[i]
        d[0] = m.length[i] - 0.5 * (_quadratic(m.tip_S_y[i], q, q0, ny)
                                    + _quadratic(m.tip_S_z[i], q, q0 + ny, nz))
        d[1] = d[2] = 0.0
        Tp[:, :] = 0.0
        Tr[:, :] = 0.0
        for j in range(ny):
            d[1] += m.tip_phi_y[i, j] * q[q0 + j]
            Tp[0, j] = -(m.tip_S_y[i, j, :ny] @ q[q0:q0 + ny])
            Tp[1, j] = m.tip_phi_y[i, j]
        for j in range(nz):
            d[2] += m.tip_phi_z[i, j] * q[q0 + ny + j]
            Tp[0, ny + j] = -(m.tip_S_z[i, j, :nz] @ q[q0 + ny:q0 + ny + nz])
            Tp[2, ny + j] = m.tip_phi_z[i, j]
        # elastic tip rotation Re = Rz(az) Ry(ay) Rx(ax) and its rate map T_rot
        az, ay, ax = _tip_angles(m, i, q, q0)
        _tip_axes(az, ay, u2, u3)
        for j in range(ny):
            Tr[2, j] = m.tip_dphi_y[i, j]
        for j in range(nz):
            Tr[:, ny + j] = -m.tip_dphi_z[i, j] * u2
        for j in range(nt):
            Tr[:, ny + nz + j] = m.tip_psi[i, j] * u3
        e = np.array([0.0, 0.0, 1.0])
        axis_rotation(e, az, rot)
        e[:] = (0.0, 1.0, 0.0)
        axis_rotation(e, ay, tmp)
        w.Re[i] = rot @ tmp
        e[:] = (1.0, 0.0, 0.0)
        axis_rotation(e, ax, tmp)
        w.Re[i] = w.Re[i] @ tmp
        w.tip_I[i] = w.Re[i] @ m.tip_inertia[i] @ w.Re[i].T


@njit(cache=True)
def velocity_pass(m, w, q, v):
    """Frame velocities, velocity-product accelerations, rotor terms and each link's own mass
    matrix and velocity loads (sections 3-4). Needs :func:`position_pass` first."""
    nl = m.ints.shape[0]
    complete = m.glob[L.COMPLETE_MOTOR] > 0.5
    wm, vrel, t1, t2, u2, u3 = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for i in range(nl):
        ny, nz, nt, ne = m.ints[i, L.NY], m.ints[i, L.NZ], m.ints[i, L.NT], m.ints[i, L.NE]
        q0, thd = m.ints[i, L.Q0], v[m.ints[i, L.Q_JOINT]]
        axis = m.axis[i]
        # the mounting frame's motion, the joint and its rotor
        if i == 0:
            wm[:] = 0.0
            w.v[i, :] = 0.0
        else:
            wm[:] = w.C[i].T @ w.w_tip[i - 1]
            w.v[i, :] = w.C[i].T @ w.v_tip[i - 1]
        w.w[i, :] = wm + thd * axis
        cross(wm, thd * axis, t1)
        w.c_joint[i, :3], w.c_joint[i, 3:] = t1, 0.0
        w.psi_dot[i] = axis @ wm + m.gear_ratio[i] * thd
        cross(wm, axis, t1)
        w.gyro[i, :] = (m.rotor_inertia[i] * w.psi_dot[i]) * t1 if complete else 0.0 * t1
        # the tip: velocity and velocity-product acceleration (T_rot's Cardan rate terms)
        ddot, wrel = np.empty(3), np.empty(3)
        columns_times(w.T_pos[i], v, q0, ne, ddot)
        columns_times(w.T_rot[i], v, q0, ne, wrel)
        om = w.w[i]
        w.w_tip[i, :] = om + wrel
        cross(om, w.d[i], t1)
        w.v_tip[i, :] = w.v[i] + t1 + ddot
        az, ay, _ = _tip_angles(m, i, q, q0)
        _tip_axes(az, ay, u2, u3)
        adz, ady, adx = _tip_angles(m, i, v, q0)
        vrel[:] = (0.0, 0.0, adz)                        # e_z rate
        cross(vrel, u2, t1)
        t2[:] = ady * t1                                 # ady (adz e_z x u2)
        vrel += ady * u2
        cross(vrel, u3, t1)
        t2 += adx * t1                                   # + adx ((adz e_z + ady u2) x u3)
        cross(om, wrel, t1)
        w.c_tip[i, :3] = t2 + t1
        cross(om, w.d[i], t1)
        cross(om, t1, t2)                                # w x (w x d)
        cross(om, ddot, t1)
        w.c_tip[i, 3:] = t2 + 2.0 * t1
        w.c_tip[i, 3] -= (_quadratic(m.tip_S_y[i], v, q0, ny) + _quadratic(m.tip_S_z[i], v, q0 + ny, nz))
        t1[:] = w.tip_I[i] @ w.w_tip[i]
        cross(w.w_tip[i], t1, t2)
        w.tip_bias[i, :] = t2
        _body(m, w, i, q, v, q0, ny, nz, nt, ne)


@njit(cache=True)
def _body(m, w, i, q, v, q0, ny, nz, nt, ne):
    """Link i's own mass matrix over (w_dot, a_origin, q_e_ddot) and its velocity loads, summed
    over the Gauss stations (point masses and thin rigid sections) and the root body."""
    Mb, bb, om = w.body[i], w.body_bias[i], w.w[i]
    Mb[:, :] = 0.0
    bb[:] = 0.0
    w.first_moment[i, :] = 0.0
    Phi = np.empty((3, ne))
    Lg = np.zeros((3, 6 + ne))
    r, rdot, acc, t1, t2 = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    mass = m.root_mass[i]
    eta_d = v[q0:q0 + ne]
    for g in range(m.ints[i, L.NG]):
        mg = m.station_mass[i, g]
        station_point(m, i, g, q, r, Phi)
        mass += mg
        for k in range(3):
            w.first_moment[i, k] += mg * r[k]
        for r_ in range(3):
            total = 0.0
            for j in range(ne):
                total += Phi[r_, j] * eta_d[j]
            rdot[r_] = total
        # a_bias = w x (w x r) + 2 w x r_dot + r_ddot(quadratic part)
        cross(om, r, t1)
        cross(om, t1, acc)
        cross(om, rdot, t2)
        acc += 2.0 * t2
        acc[0] -= _station_quadratic(m, i, g, v, q0, ny, nz)
        # L = [-[r]x | I | Phi]: the point's velocity per (w, v_origin, q_e_dot)
        Lg[0, 0], Lg[0, 1], Lg[0, 2] = 0.0, r[2], -r[1]
        Lg[1, 0], Lg[1, 1], Lg[1, 2] = -r[2], 0.0, r[0]
        Lg[2, 0], Lg[2, 1], Lg[2, 2] = r[1], -r[0], 0.0
        Lg[0, 3], Lg[1, 4], Lg[2, 5] = 1.0, 1.0, 1.0
        Lg[:, 6:] = Phi
        _accumulate(Mb, bb, Lg, acc, mg, 6 + ne)
        # thin section: inertia rho I_p dx about the link axis, turning at w_x + psi.q_t_dot
        # (upper triangle; the lower one is copied below)
        Jp = m.station_polar[i, g]
        if Jp != 0.0:
            Omega = om[0]
            Mb[0, 0] += Jp
            for k in range(nt):
                c = ny + nz + k
                Omega += m.psi[i, g, k] * eta_d[c]
                Mb[0, 6 + c] += Jp * m.psi[i, g, k]
                for kk in range(k, nt):
                    Mb[6 + c, 6 + ny + nz + kk] += Jp * m.psi[i, g, k] * m.psi[i, g, kk]
            bb[1] += Jp * Omega * om[2]                  # w x (J Omega e_x)
            bb[2] -= Jp * Omega * om[1]
    for a_ in range(6 + ne):
        for b_ in range(a_):
            Mb[a_, b_] = Mb[b_, a_]
    w.link_mass[i] = mass
    Mb[:3, :3] += m.root_inertia[i]
    for k in range(3):
        Mb[3 + k, 3 + k] += m.root_mass[i]
    t1[:] = m.root_inertia[i] @ om
    cross(om, t1, t2)
    bb[:3] += t2


@njit(cache=True, inline="always")
def _accumulate(Mb, bb, Lg, acc, mg, n):
    """Upper triangle of ``Mb += mg Lg^T Lg`` and ``bb += mg Lg^T acc`` (Lg (3, n))."""
    for a in range(n):
        la0, la1, la2 = Lg[0, a], Lg[1, a], Lg[2, a]
        if la0 == 0.0 and la1 == 0.0 and la2 == 0.0:
            continue
        bb[a] += mg * (la0 * acc[0] + la1 * acc[1] + la2 * acc[2])
        for b in range(a, n):
            Mb[a, b] += mg * (la0 * Lg[0, b] + la1 * Lg[1, b] + la2 * Lg[2, b])


@njit(cache=True)
def _station_quadratic(m, i, g, v, q0, ny, nz):
    """``v_y.S_y v_y + v_z.S_z v_z`` at station g (the foreshortening's velocity product)."""
    return _quadratic(m.S_y[i, g], v, q0, ny) + _quadratic(m.S_z[i, g], v, q0 + ny, nz)
