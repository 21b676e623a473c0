"""The compiled closed loop of a spatial arm (docs/spatial.md section 10): controller law,
prescribed joints and the spatial engine's O(n) forward dynamics, integrated by the one driver
loop of :mod:`flexarm.sim.dopri5` / :mod:`flexarm.sim.radau`, as :mod:`flexarm.sim.closed_loop`
does for planar arms.

The state is ``x = (q, v, W, D)``: coordinates, rates, the work W of the joint torques and the
energy D the modal damping dissipated, so that E(t) - E(0) = W - D is integrated with the motion.
Everything the right-hand side reads is in :class:`SpatialLoopArgs`::

    SpatialLoopArgs(arrays, work,                 the arm (flexarm.engine.spatial_layout)
                    control=SpatialControl(...),  the controller law
                    reference=ReferenceArgs(...), the joint reference
                    prescribed, any_prescribed,   joints driven along the reference
                    scratch=SpatialScratch(...))  preallocated vectors

Controllers (:class:`flexarm.sim.controller.Controller`, packed by :func:`pack_spatial_control`):
a feedforward table; the rigid spatial model's inverse dynamics along the reference (Damaren's
tau_inv: the spatial RNEA of ``Controller.inverse_dynamics``, a SpatialModel with q_e = 0); joint
PD with the undeformed arm's gravity torque; and the mu-tip PD (Damaren 1998 eq. 39) on the 3-D
end-effector position or on its 6-D pose: ``tau = -J(theta)^T [K_d e' + K_p e]`` with, for the
position, ``e = rho_mu - rho_d``, ``rho_mu = mu rho + (1 - mu) F(theta)`` (F the rigid tip, J
(3, n) its Jacobian, :func:`rigid_tip`), and for the pose (gains 6 x 6) three more rows: the
rotation error ``mu log(R R_d^T) + (1 - mu) log(R_F(theta) R_d^T)`` (world rotation vectors) and
its rate ``mu omega + (1 - mu) J_w theta' - J_w(theta_d) theta_d'``.

Prescribed joints (``prescribed``) follow the reference acceleration exactly: the mass matrix
and bias forces at (q, v), the free coordinates solved from their rows, the torque the driven
joints need read from theirs (as the planar loop, :func:`flexarm.sim.closed_loop.arm_rhs`).

Speed: nothing here or in the spatial engine's kernels allocates (their scratch is in
:class:`flexarm.engine.spatial_layout.SpatialWork`), so ``spatial_rhs`` and
``spatial_torques_along`` are compiled without Numba's reference counting
(:func:`flexarm.jit.njit_borrowing`, as the planar ``arm_rhs``; Numba compiles the functions they
call under the same flags), and the drivers call ``spatial_rhs``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flexarm.engine import spatial_layout as L
from flexarm.engine.spatial_energy import (end_effector_row, rotated, spatial_energy_kernel,
                                           world_point)
from flexarm.engine.spatial_forward_dynamics import spatial_forward_dynamics_kernel
from flexarm.engine.spatial_layout import make_work
from flexarm.engine.spatial_passes import position_pass, velocity_pass
from flexarm.engine.spatial_rnea import spatial_mass_matrix_kernel, spatial_rnea_kernel
from flexarm.jit import njit, njit_borrowing
from flexarm.sim import radau
from flexarm.sim.closed_loop import JOINT_PD, MU_TIP, ReferenceArgs, _reference_and_table
from flexarm.sim.dopri5 import dopri5_in
from flexarm.sim.prescribed import solve_with_prescribed
from flexarm.sim.segments import over_segments

__all__ = ["SpatialRigid", "SpatialControl", "SpatialScratch", "SpatialLoopArgs",
           "make_spatial_scratch", "spatial_loop_args", "pack_spatial_control", "spatial_rhs",
           "spatial_rhs_jacobian", "integrate_spatial", "integrate_spatial_radau",
           "spatial_torques_along", "spatial_along_the_run", "rigid_tip", "TIP_SIZE",
           "POSE_SIZE"]

TIP_SIZE = 3   # the mu-tip output on the position: the end effector's world position (m)
POSE_SIZE = 6  # on the pose: position (m) and world rotation vector (rad)


class SpatialRigid(NamedTuple):
    """The rigid spatial model's packed arrays and workspace (in-loop inverse dynamics)."""
    arrays: L.SpatialArrays
    work: L.SpatialWork


class SpatialControl(NamedTuple):
    """The controller law, packed (fields as :class:`flexarm.sim.closed_loop.ControlArgs`)."""
    feedback: int
    Kp: np.ndarray                # (n, n) joint, (3, 3) position or (6, 6) pose gains
    Kd: np.ndarray
    mu: float
    gravity_compensation: bool
    ff_times: np.ndarray
    ff_torques: np.ndarray
    inverse_dynamics: bool
    rigid: SpatialRigid


class SpatialScratch(NamedTuple):
    """Preallocated vectors (n joints, nq coordinates)."""
    ref_theta: np.ndarray         # (n,) reference angle, rate, acceleration
    ref_rate: np.ndarray
    ref_accel: np.ndarray
    q_rigid: np.ndarray           # (nq,) the measured joints with q_e = 0
    zeros: np.ndarray             # (nq,)
    generalized: np.ndarray       # (nq,) inverse-dynamics output
    rigid_torque: np.ndarray      # (n,) the rigid model's inverse dynamics
    points: np.ndarray            # (6, 3) tip: deflected, rigid, reference; their velocities
    frames: np.ndarray            # (3, 3, 3) tip frames: deflected, rigid, reference
    spins: np.ndarray             # (4, 3) their angular velocities; a rotation error
    jacobian: np.ndarray          # (6, n) rigid end-effector Jacobian: velocity, angular velocity
    error: np.ndarray             # (3, 6) mu-tip error, its rate, the Cartesian force
    tau: np.ndarray               # (n,) joint torques
    acc: np.ndarray               # (nq,) accelerations
    mass: np.ndarray              # (nq, nq) mass matrix (prescribed joints)
    bias: np.ndarray              # (nq,) bias forces
    free: np.ndarray              # (nq,) int64 indices of the free coordinates
    reduced_rhs: np.ndarray       # (nq,) right-hand side of the free coordinates
    reduced_mass: np.ndarray      # (nq * nq,) their mass matrix, factored in place


class SpatialLoopArgs(NamedTuple):
    """Everything :func:`spatial_rhs` reads."""
    arrays: L.SpatialArrays
    work: L.SpatialWork
    control: SpatialControl
    reference: ReferenceArgs
    prescribed: np.ndarray        # (n,) bool
    any_prescribed: bool
    scratch: SpatialScratch


def make_spatial_scratch(n: int, nq: int) -> SpatialScratch:
    """Fresh scratch vectors for an arm of n joints and nq coordinates."""
    return SpatialScratch(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(nq), np.zeros(nq),
                          np.zeros(nq), np.zeros(n), np.zeros((6, 3)), np.zeros((3, 3, 3)),
                          np.zeros((4, 3)), np.zeros((POSE_SIZE, n)), np.zeros((3, POSE_SIZE)),
                          np.zeros(n), np.zeros(nq), np.zeros((nq, nq)), np.zeros(nq),
                          np.zeros(nq, dtype=np.int64), np.zeros(nq), np.zeros(nq * nq))


def _model_work(model) -> L.SpatialWork:
    return make_work(model.n_links, max(model.max_elastic, 1))


def mu_tip_size(controller) -> int:
    """The size of a spatial controller's mu-tip output: POSE_SIZE where its gains are 6 x 6
    (or six numbers), else TIP_SIZE."""
    size = np.shape(controller.Kp)[0] if controller.Kp is not None and np.ndim(controller.Kp) else 0
    return POSE_SIZE if controller.feedback == "mu-tip" and size == POSE_SIZE else TIP_SIZE


def pack_spatial_control(controller, n: int) -> SpatialControl:
    """The law of ``controller`` (a :class:`flexarm.sim.controller.Controller` whose
    ``inverse_dynamics`` is None or a rigid SpatialModel) as the compiled loop reads it."""
    law = controller.law_arrays(n, mu_tip_size(controller))
    rigid = controller.inverse_dynamics
    # without inverse dynamics a placeholder rigid arm of one link keeps one compiled loop
    packed = (SpatialRigid(rigid.arrays, _model_work(rigid)) if rigid is not None
              else _placeholder_rigid())
    return SpatialControl(*law, rigid is not None, packed)


def _placeholder_rigid() -> SpatialRigid:
    from flexarm.arm.spec import ArmSpec, Link
    from flexarm.engine.spatial_model import build_spatial_model

    model = build_spatial_model(ArmSpec(links=(Link(length=1.0, EI=1.0, mass=1.0, modes=0),),
                                        space="spatial"))
    return SpatialRigid(model.arrays, _model_work(model))


def spatial_loop_args(model, controller, trajectory, prescribed=None) -> SpatialLoopArgs:
    """Everything the compiled spatial loop reads, packed (``prescribed``: joint indices)."""
    mask = np.zeros(model.n_links, dtype=np.bool_)
    if prescribed is not None:
        mask[list(prescribed)] = True
    return SpatialLoopArgs(model.arrays, _model_work(model),
                           pack_spatial_control(controller, model.n_links),
                           ReferenceArgs(*trajectory.kernel_args()), mask, bool(mask.any()),
                           make_spatial_scratch(model.n_links, model.nq))


# ---------------------------------------------------------------------------------------------
# controller law
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def rigid_tip(m, w, q, n, position, jacobian):
    """The end effector's world position (3,) at q and the Jacobian of its rigid motion: for a
    revolute joint j rows 0-2 ``z_j x (p_tip - p_j)`` and rows 3-5 (where ``jacobian`` has six) the
    angular velocity ``z_j``; for a prismatic joint rows 0-2 ``z_j`` and rows 3-5 zero (z_j the
    world axis of joint j, p_j its origin; with q_e = 0 in q this is the rigid arm's F(theta) and
    J_theta)."""
    position_pass(m, w, q)
    _rigid_rows(m, w, n, position, jacobian)


@njit(cache=True, inline="always")
def _rigid_rows(m, w, n, position, jacobian):
    """rigid_tip's position and Jacobian from the position pass in w."""
    e = end_effector_row(m)
    for r in range(3):
        position[r] = world_point(w.p, w.R, e, w.d[e], r)
    for j in range(n):
        z0 = w.R[j, 0, 0] * m.axis[j, 0] + w.R[j, 0, 1] * m.axis[j, 1] + w.R[j, 0, 2] * m.axis[j, 2]
        z1 = w.R[j, 1, 0] * m.axis[j, 0] + w.R[j, 1, 1] * m.axis[j, 1] + w.R[j, 1, 2] * m.axis[j, 2]
        z2 = w.R[j, 2, 0] * m.axis[j, 0] + w.R[j, 2, 1] * m.axis[j, 1] + w.R[j, 2, 2] * m.axis[j, 2]
        r0, r1, r2 = position[0] - w.p[j, 0], position[1] - w.p[j, 1], position[2] - w.p[j, 2]
        turns = 1.0 * (m.ints[j, L.KIND] == L.REVOLUTE)     # else a slide along z_j
        slides = 1.0 - turns
        jacobian[0, j] = turns * (z1 * r2 - z2 * r1) + slides * z0
        jacobian[1, j] = turns * (z2 * r0 - z0 * r2) + slides * z1
        jacobian[2, j] = turns * (z0 * r1 - z1 * r0) + slides * z2
        if jacobian.shape[0] == POSE_SIZE:
            jacobian[3, j], jacobian[4, j], jacobian[5, j] = turns * z0, turns * z1, turns * z2


@njit(cache=True, inline="always")
def _tip_frame(m, w, frames, f):
    """The last link's tip frame ``R Re`` (world) into frames[f], from the position pass in w."""
    e = end_effector_row(m)
    for r in range(3):
        for c in range(3):
            frames[f, r, c] = rotated(w.R, e, w.Re[e, :, c], r)


@njit(cache=True, inline="always")
def _rotation_error(frames, a, b, out, o):
    """``out[o] = log(R_a R_b^T)`` (3,): the world rotation vector taking frame b to frame a
    (angle from the trace and the skew part of R_a R_b^T; exact below pi)."""
    trace, s0, s1, s2 = 0.0, 0.0, 0.0, 0.0
    for k in range(3):
        trace += (frames[a, 0, k] * frames[b, 0, k] + frames[a, 1, k] * frames[b, 1, k]
                  + frames[a, 2, k] * frames[b, 2, k])
        s0 += 0.5 * (frames[a, 2, k] * frames[b, 1, k] - frames[a, 1, k] * frames[b, 2, k])
        s1 += 0.5 * (frames[a, 0, k] * frames[b, 2, k] - frames[a, 2, k] * frames[b, 0, k])
        s2 += 0.5 * (frames[a, 1, k] * frames[b, 0, k] - frames[a, 0, k] * frames[b, 1, k])
    sine = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    angle = np.arctan2(sine, 0.5 * (trace - 1.0))
    scale = angle / sine if sine > 1e-12 else 1.0 + sine * sine / 6.0
    out[o, 0], out[o, 1], out[o, 2] = scale * s0, scale * s1, scale * s2


@njit(cache=True, inline="always")
def _times_rate(jacobian, row, rate, n):
    """Row ``row`` of the Jacobian times the joint rates (n,)."""
    total = 0.0
    for j in range(n):
        total += jacobian[row, j] * rate[j]
    return total


@njit(cache=True, inline="always")
def _rigid_tip_row(arrays, work, angles, rates, n, scratch, row, size):
    """The rigid arm's tip at the joint angles (points[row], frames[row]), its velocity
    (points[row + 3]) and, on the pose, angular velocity (spins[row]) at the joint rates; the
    Jacobian there in scratch.jacobian."""
    pts, J = scratch.points, scratch.jacobian
    for i in range(scratch.q_rigid.size):
        scratch.q_rigid[i] = angles[i] if i < n else 0.0
    position_pass(arrays, work, scratch.q_rigid)
    _rigid_rows(arrays, work, n, pts[row], J)
    _tip_frame(arrays, work, scratch.frames, row)
    for r in range(3):
        pts[row + 3, r] = _times_rate(J, r, rates, n)
        if size == POSE_SIZE:
            scratch.spins[row, r] = _times_rate(J, 3 + r, rates, n)


@njit(cache=True)
def _mu_tip_torque(q, v, arrays, work, control, scratch, n, tau):
    """Subtract the mu-tip torque ``J^T (K_d e' + K_p e)`` from tau (module docstring): the
    deflected tip and its motion, the reference's rigid tip and the measured angles' rigid tip
    and Jacobian (left in scratch.jacobian)."""
    pts, frames, spins, J, err = (scratch.points, scratch.frames, scratch.spins,
                                  scratch.jacobian, scratch.error)
    size, mu = control.Kp.shape[0], control.mu
    e = end_effector_row(arrays)
    position_pass(arrays, work, q)
    velocity_pass(arrays, work, q, v)
    _tip_frame(arrays, work, frames, 0)
    for r in range(3):
        pts[0, r] = world_point(work.p, work.R, e, work.d[e], r)
        pts[3, r] = rotated(work.R, e, work.v_tip[e], r)
        spins[0, r] = rotated(work.R, e, work.w_tip[e], r)
    # the reference's rigid tip (row 2), then the measured angles' (row 1), leaving J at theta
    _rigid_tip_row(arrays, work, scratch.ref_theta, scratch.ref_rate, n, scratch, 2, size)
    _rigid_tip_row(arrays, work, q, v, n, scratch, 1, size)
    for r in range(3):
        err[0, r] = mu * pts[0, r] + (1.0 - mu) * pts[1, r] - pts[2, r]
        err[1, r] = mu * pts[3, r] + (1.0 - mu) * pts[4, r] - pts[5, r]
    if size == POSE_SIZE:
        _rotation_error(frames, 0, 2, spins, 3)
        for r in range(3):
            err[0, 3 + r] = mu * spins[3, r]
            err[1, 3 + r] = mu * spins[0, r] + (1.0 - mu) * spins[1, r] - spins[2, r]
        _rotation_error(frames, 1, 2, spins, 3)
        for r in range(3):
            err[0, 3 + r] += (1.0 - mu) * spins[3, r]
    Kp, Kd = control.Kp, control.Kd
    for r in range(size):
        force = 0.0
        for c in range(size):
            force += Kd[r, c] * err[1, c] + Kp[r, c] * err[0, c]
        err[2, r] = force
    for j in range(n):
        for r in range(size):
            tau[j] -= J[r, j] * err[2, r]


@njit(cache=True)
def _add_joint_pd(q, v, arrays, work, control, scratch, tau):
    """Joint PD on the reference, and the undeformed arm's gravity torque when asked for."""
    n = tau.size
    Kp, Kd = control.Kp, control.Kd
    for j in range(n):
        for k in range(n):
            tau[j] += (Kp[j, k] * (scratch.ref_theta[k] - q[k])
                       + Kd[j, k] * (scratch.ref_rate[k] - v[k]))
    g = arrays.glob
    if control.gravity_compensation and (g[L.GRAVITY_X] != 0.0 or g[L.GRAVITY_Y] != 0.0
                                         or g[L.GRAVITY_Z] != 0.0):
        for i in range(scratch.q_rigid.size):
            scratch.q_rigid[i] = q[i] if i < n else 0.0
        spatial_rnea_kernel(arrays, work, scratch.q_rigid, scratch.zeros, scratch.zeros, True,
                            scratch.generalized)
        for j in range(n):
            tau[j] += scratch.generalized[j]


@njit(cache=True, inline="always")
def spatial_controller_torque(t, q, v, arrays, work, control, reference, scratch, tau):
    """The joint torques (n,) at time t and state (q, v), into tau: table + rigid inverse
    dynamics along the reference + feedback."""
    _reference_and_table(t, control, reference, scratch, tau)
    n = tau.size
    if control.inverse_dynamics:
        rigid = control.rigid
        spatial_rnea_kernel(rigid.arrays, rigid.work, scratch.ref_theta, scratch.ref_rate,
                            scratch.ref_accel, True, scratch.rigid_torque)
        for j in range(n):
            tau[j] += scratch.rigid_torque[j]
    if control.feedback == JOINT_PD:
        _add_joint_pd(q, v, arrays, work, control, scratch, tau)
    elif control.feedback == MU_TIP:
        _mu_tip_torque(q, v, arrays, work, control, scratch, n, tau)


# ---------------------------------------------------------------------------------------------
# prescribed joints, the right-hand side, its Jacobian and the integrators
# ---------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _prescribed_accelerations(arrays, work, prescribed, s, q, v, tau, out):
    """Accelerations (nq,) with the joints where ``prescribed[j]`` is set on the reference
    acceleration (:func:`flexarm.sim.prescribed.solve_with_prescribed` on the spatial engine's
    mass matrix and bias forces); the torque the driven joints need is written into tau[j].
    Returns 0 or a Cholesky failure code."""
    spatial_mass_matrix_kernel(arrays, work, q, s.mass)
    spatial_rnea_kernel(arrays, work, q, v, s.zeros, True, s.bias)      # h(q, v): a = 0
    return solve_with_prescribed(s.mass, s.bias, prescribed, s.ref_accel, tau, out, s.free,
                                 s.reduced_rhs, s.reduced_mass)


@njit(cache=True, inline="always")
def _dissipation(arrays, v):
    """Power taken by the modal damping, sum over links of q_e'^T D q_e'."""
    total = 0.0
    for i in range(arrays.ints.shape[0]):
        q0, ne = arrays.ints[i, L.Q0], arrays.ints[i, L.NE]
        for j in range(ne):
            for k in range(ne):
                total += arrays.D[i, j, k] * v[q0 + j] * v[q0 + k]
    return total


@njit_borrowing(cache=True)
def spatial_rhs(t, x, args, xdot):
    """x' for x = (q, v, W, D): the compiled spatial closed loop (module docstring)."""
    nq = (x.size - 2) // 2
    q = x[:nq]
    v = x[nq: 2 * nq]
    arrays, work, s = args.arrays, args.work, args.scratch
    tau, acc = s.tau, s.acc
    spatial_controller_torque(t, q, v, arrays, work, args.control, args.reference, s, tau)
    if args.any_prescribed:
        status = _prescribed_accelerations(arrays, work, args.prescribed, s, q, v, tau, acc)
    else:
        status = spatial_forward_dynamics_kernel(arrays, work, q, v, tau, acc)
    if status != 0:
        for i in range(x.size):
            xdot[i] = np.nan
        return
    power = 0.0
    for j in range(tau.size):
        power += tau[j] * v[j]
    for i in range(nq):
        xdot[i] = v[i]
        xdot[nq + i] = acc[i]
    xdot[2 * nq] = power
    xdot[2 * nq + 1] = _dissipation(arrays, v)


@njit(cache=True)
def spatial_rhs_jacobian(t, x, args, f0, jac):
    """Forward-difference Jacobian of :func:`spatial_rhs` (:func:`flexarm.sim.radau.difference_jacobian`)."""
    radau.difference_jacobian(spatial_rhs, t, x, args, f0, jac)


@njit(inline="always")
def spatial_dopri5_segment(args, x0, t_out, rtol, atol, max_steps, x_out, ws):
    """Dormand-Prince 5(4) on ``spatial_rhs`` over one segment, as
    :func:`flexarm.sim.closed_loop.dopri5_segment`."""
    return dopri5_in(spatial_rhs, args, x0, t_out, rtol, atol, max_steps, np.inf, x_out, ws)


@njit(inline="always")
def spatial_radau_segment(args, x0, t_out, rtol, atol, max_steps, x_out, ws):
    """Radau IIA(5) on ``spatial_rhs`` over one segment, as
    :func:`flexarm.sim.closed_loop.radau_segment`."""
    return radau.radau5_in(spatial_rhs, spatial_rhs_jacobian, args, x0, t_out, rtol, atol,
                           max_steps, np.inf, x_out, ws)


@njit_borrowing(cache=True, native=True)
def integrate_spatial(args, x0, grids, offsets, first, last, rtol, atol, max_steps, soft_steps,
                      rows, carry, counts):
    """Dormand-Prince 5(4) over a batch of segments (:func:`flexarm.sim.segments.over_segments`)."""
    return over_segments(spatial_dopri5_segment, args, x0, grids, offsets, first, last, rtol,
                         atol, max_steps, soft_steps, rows, carry, counts)


@njit_borrowing(cache=True, native=True)
def integrate_spatial_radau(args, x0, grids, offsets, first, last, rtol, atol, max_steps,
                            soft_steps, rows, ws, counts):
    """Radau IIA(5) over a batch of segments (:func:`flexarm.sim.segments.over_segments`)."""
    return over_segments(spatial_radau_segment, args, x0, grids, offsets, first, last, rtol,
                         atol, max_steps, soft_steps, rows, ws, counts)


# ---------------------------------------------------------------------------------------------
# post-processing
# ---------------------------------------------------------------------------------------------
@njit_borrowing(cache=True, native=True)
def spatial_torques_along(t_out, x_out, args, torques):
    """The controller's torques (nt, n) at every output row (and the prescribed joints' own)."""
    nq = (x_out.shape[1] - 2) // 2
    s = args.scratch
    for k in range(t_out.size):
        q, v = x_out[k, :nq], x_out[k, nq: 2 * nq]
        spatial_controller_torque(t_out[k], q, v, args.arrays, args.work, args.control,
                                  args.reference, s, s.tau)
        if args.any_prescribed:
            _prescribed_accelerations(args.arrays, args.work, args.prescribed, s, q, v, s.tau,
                                      s.acc)
        for j in range(s.tau.size):
            torques[k, j] = s.tau[j]


@njit(cache=True, native=True)
def spatial_along_the_run(m, w, x, n, energies, tips, rigid):
    """Per output row: energies (3,) and the deflected and rigid world tips of every link (n, 3)
    (the row's q and v copied into vectors allocated once: the kernel builds natively)."""
    nq = (x.shape[1] - 2) // 2
    q, v, q_rigid = np.empty(nq), np.empty(nq), np.zeros(nq)
    for k in range(x.shape[0]):
        for j in range(nq):
            q[j], v[j] = x[k, j], x[k, nq + j]
        spatial_energy_kernel(m, w, q, v, energies[k])   # leaves the position pass at q in w
        _link_tips(w.p, w.R, w.d, n, tips[k])
        for j in range(n):
            q_rigid[j] = q[j]
        position_pass(m, w, q_rigid)
        _link_tips(w.p, w.R, w.d, n, rigid[k])


@njit(cache=True, inline="always")
def _link_tips(p, R, d, n, out):
    """``out[i] = p_i + R_i d_i`` (n, 3): every link's tip point (world), from the position pass."""
    for i in range(n):
        for r in range(3):
            out[i, r] = world_point(p, R, i, d[i], r)
