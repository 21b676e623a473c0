"""Spatial inverse dynamics (recursive Newton-Euler over flexible links) and the mass matrix
(docs/spatial.md section 5).

Forward: each link's frame acceleration ``A_i = X_i^T A_tip(i-1) + s_i theta_i'' + c_joint``
(``A_0`` the base's ``(0, -g)``), its tip's ``A_tip = T_A A_i + T_eta q_e'' + c_tip``, the rotor's
``psi'' = s.X^T A_tip(i-1) + N theta''``. Backward: the tip load (tip bodies + what link i+1 and
its rotor need), the link's own loads ``body [A; q_e''] + body_bias``, the elastic rows
``... + T_eta^T f_tip + K q_e + D q_e_dot`` and the joint row ``s.f_i + N J_r psi''`` (complete)
or ``+ N^2 J_r theta''`` (approximate).
"""

from __future__ import annotations

from flexarm.engine import spatial_layout as L
from flexarm.engine.spatial_passes import joint_rate, position_pass, velocity_pass
from flexarm.jit import njit

__all__ = ["spatial_rnea_kernel", "spatial_mass_matrix_kernel", "frame_acceleration",
           "add_joint_motion", "joint_component", "tip_acceleration"]


@njit(cache=True, inline="always")
def base_acceleration(m, w, i, gravity, out):
    """``(0, -g)`` in the axes of row i, the first of the chain (0 without gravity): the ground's
    acceleration seen by it."""
    C = w.C[i]
    for k in range(3):
        out[k] = 0.0
        out[3 + k] = -(C[0, k] * m.glob[L.GRAVITY_X] + C[1, k] * m.glob[L.GRAVITY_Y]
                       + C[2, k] * m.glob[L.GRAVITY_Z]) if gravity else 0.0


@njit(cache=True, inline="always")
def joint_acceleration(m, w, i, parent_tip, out):
    """``out = X_i^T A_tip(parent)``: the parent's tip acceleration carried to link i's origin
    in its axes (no joint rate; a prismatic joint's travel o adds ``w_dot x o``)."""
    for r in range(3):
        out[r] = w.C[i, 0, r] * parent_tip[0] + w.C[i, 1, r] * parent_tip[1] + w.C[i, 2, r] * parent_tip[2]
        out[3 + r] = (w.C[i, 0, r] * parent_tip[3] + w.C[i, 1, r] * parent_tip[4]
                      + w.C[i, 2, r] * parent_tip[5])
    o0, o1, o2 = w.offset[i, 0], w.offset[i, 1], w.offset[i, 2]  # 0 but on a slide
    out[3] += out[1] * o2 - out[2] * o1
    out[4] += out[2] * o0 - out[0] * o2
    out[5] += out[0] * o1 - out[1] * o0


@njit(cache=True, inline="always")
def frame_acceleration(m, w, i, gravity, out):
    """The acceleration row i's origin would have with its joint at rest (``out`` (6,)): the
    ground's for the first row, else its parent's tip's carried over."""
    parent = m.ints[i, L.PARENT]
    if parent < 0:
        base_acceleration(m, w, i, gravity, out)
    else:
        joint_acceleration(m, w, i, w.acc_tip[parent], out)


@njit(cache=True, inline="always")
def add_joint_motion(m, i, rate, out):
    """``out += s_i rate``: (n, 0) for a revolute joint, (0, n) for a prismatic one, 0 for the
    base (its axis is 0). Branch-free (see spatial_passes.joint_rate)."""
    at = 3 * (m.ints[i, L.KIND] == L.PRISMATIC)
    for r in range(3):
        out[at + r] += rate * m.axis[i, r]


@njit(cache=True, inline="always")
def joint_component(m, i, f):
    """``s_i . f`` of a 6-vector f (0 for the base, whose axis is 0)."""
    at = 3 * (m.ints[i, L.KIND] == L.PRISMATIC)
    return m.axis[i, 0] * f[at] + m.axis[i, 1] * f[at + 1] + m.axis[i, 2] * f[at + 2]


@njit(cache=True, inline="always")
def tip_acceleration(w, i, acc, q, q0, ne, out):
    """``out = T_A acc + T_eta q_e'' + c_tip`` (q holds q_e'' at q0)."""
    d0, d1, d2 = w.d[i, 0], w.d[i, 1], w.d[i, 2]
    out[0], out[1], out[2] = acc[0], acc[1], acc[2]
    out[3] = acc[3] + acc[1] * d2 - acc[2] * d1            # a + w_dot x d
    out[4] = acc[4] + acc[2] * d0 - acc[0] * d2
    out[5] = acc[5] + acc[0] * d1 - acc[1] * d0
    for r in range(3):
        rot, pos = w.c_tip[i, r], w.c_tip[i, 3 + r]
        for j in range(ne):
            rot += w.T_rot[i, r, j] * q[q0 + j]
            pos += w.T_pos[i, r, j] * q[q0 + j]
        out[r] += rot
        out[3 + r] += pos


# rows of SpatialWork.vec6 in the recursions
_PARENT, _TIP_LOAD, _CHILD_LOAD, _CHILD_OWN = 0, 1, 2, 3


@njit(cache=True)
def _forward(m, w, a, gravity):
    nl = m.ints.shape[0]
    parent = w.vec6[_PARENT]
    for row in range(nl):
        i = m.ints[row, L.CHAIN]
        q0, ne = m.ints[i, L.Q0], m.ints[i, L.NE]
        thdd = joint_rate(m, i, a)
        frame_acceleration(m, w, i, gravity, parent)
        for k in range(6):
            w.acc[i, k] = parent[k] + w.c_joint[i, k]
        add_joint_motion(m, i, thdd, w.acc[i])
        w.psi_dd[i] = (m.rotor_axis[i, 0] * parent[0] + m.rotor_axis[i, 1] * parent[1]
                       + m.rotor_axis[i, 2] * parent[2] + m.gear_ratio[i] * thdd)
        for j in range(ne):
            w.eta_dd[i, j] = a[q0 + j]
        tip_acceleration(w, i, w.acc[i], a, q0, ne, w.acc_tip[i])


@njit(cache=True)
def child_load(m, w, c, out):
    """What link c and the rotor of joint c need from the tip of its parent, in the parent's
    axes (moment about the parent's tip point: a prismatic joint's travel o adds ``o x f``)."""
    f = w.vec6[_CHILD_OWN]
    for k in range(6):
        f[k] = w.load[c, k]
    if m.glob[L.COMPLETE_MOTOR] > 0.5:
        for k in range(3):
            f[k] += m.rotor_inertia[c] * w.psi_dd[c] * m.rotor_axis[c, k] + w.gyro[c, k]
    o0, o1, o2 = w.offset[c, 0], w.offset[c, 1], w.offset[c, 2]  # 0 but on a slide
    f[0] += o1 * f[5] - o2 * f[4]
    f[1] += o2 * f[3] - o0 * f[5]
    f[2] += o0 * f[4] - o1 * f[3]
    for r in range(3):
        out[r] = w.C[c, r, 0] * f[0] + w.C[c, r, 1] * f[1] + w.C[c, r, 2] * f[2]
        out[3 + r] = w.C[c, r, 0] * f[3] + w.C[c, r, 1] * f[4] + w.C[c, r, 2] * f[5]


@njit(cache=True)
def body_loads(w, i, acc, eta_dd, ne):
    """``body [acc; eta_dd] + body_bias``: link i's own inertial loads, into w.body_load
    (6 + ne,)."""
    y = w.body_load
    for r in range(6 + ne):
        total = 0.0
        for c in range(6):
            total += w.body[i, r, c] * acc[c]
        for c in range(ne):
            total += w.body[i, r, 6 + c] * eta_dd[c]
        y[r] = w.body_bias[i, r] + total


@njit(cache=True)
def _backward(m, w, q, v, a, stiffness, out):
    nl = m.ints.shape[0]
    complete = m.glob[L.COMPLETE_MOTOR] > 0.5
    ft, fc, y = w.vec6[_TIP_LOAD], w.vec6[_CHILD_LOAD], w.body_load
    for row in range(nl - 1, -1, -1):
        i = m.ints[row, L.CHAIN]
        q0, ne, child = m.ints[i, L.Q0], m.ints[i, L.NE], m.ints[i, L.CHILD]
        # the tip load: tip bodies, then the child link and its rotor
        for r in range(3):
            ft[r] = (w.tip_I[i, r, 0] * w.acc_tip[i, 0] + w.tip_I[i, r, 1] * w.acc_tip[i, 1]
                     + w.tip_I[i, r, 2] * w.acc_tip[i, 2] + w.tip_bias[i, r])
            ft[3 + r] = m.tip_mass[i] * w.acc_tip[i, 3 + r]
        if child >= 0:
            child_load(m, w, child, fc)
            for k in range(6):
                ft[k] += fc[k]
        for k in range(6):
            w.load_tip[i, k] = ft[k]
        # the link's own loads over (A, q_e'')
        body_loads(w, i, w.acc[i], w.eta_dd[i], ne)
        d0, d1, d2 = w.d[i, 0], w.d[i, 1], w.d[i, 2]
        w.load[i, 0] = y[0] + ft[0] + (d1 * ft[5] - d2 * ft[4])   # + d x f_tip
        w.load[i, 1] = y[1] + ft[1] + (d2 * ft[3] - d0 * ft[5])
        w.load[i, 2] = y[2] + ft[2] + (d0 * ft[4] - d1 * ft[3])
        for k in range(3):
            w.load[i, 3 + k] = y[3 + k] + ft[3 + k]
        for j in range(ne):
            Qe = y[6 + j]
            for r in range(3):
                Qe += w.T_rot[i, r, j] * ft[r] + w.T_pos[i, r, j] * ft[3 + r]
            if stiffness:
                for k in range(ne):
                    Qe += m.K[i, j, k] * q[q0 + k] + m.D[i, j, k] * v[q0 + k]
            out[q0 + j] = Qe
        qj = m.ints[i, L.Q_JOINT]                         # -1: the base (no joint row)
        rotor = (m.gear_ratio[i] * w.psi_dd[i] if complete else m.gear_ratio[i] ** 2 * a[qj])
        joint = joint_component(m, i, w.load[i]) + m.rotor_inertia[i] * rotor
        if qj >= 0:
            out[qj] = joint


@njit(cache=True, native=True)
def spatial_rnea_kernel(m, w, q, v, a, gravity, out):
    """``out = M(q) a + h(q, v)`` (gravity on or off), K and D included (nq,)."""
    position_pass(m, w, q)
    velocity_pass(m, w, q, v)
    _forward(m, w, a, gravity)
    _backward(m, w, q, v, a, True, out)


@njit(cache=True, native=True)
def spatial_mass_matrix_kernel(m, w, q, M):
    """``M`` (nq, nq): one inverse-dynamics column per coordinate at v = 0, no gravity, no K."""
    nq = M.shape[0]
    zero, unit, column = w.columns[0, :nq], w.columns[1, :nq], w.columns[2, :nq]
    for j in range(nq):
        zero[j] = unit[j] = 0.0
    position_pass(m, w, q)
    velocity_pass(m, w, q, zero)
    for j in range(nq):
        unit[j] = 1.0
        _forward(m, w, unit, False)
        _backward(m, w, q, zero, unit, False, column)
        for r in range(nq):
            M[r, j] = column[r]
        unit[j] = 0.0
