"""The compiled closed loop of a spatial arm (docs/spatial.md section 10): controller law and the
spatial engine's O(n) forward dynamics, integrated by the one driver loop of
:mod:`flexarm.sim.dopri5` / :mod:`flexarm.sim.radau`, as :mod:`flexarm.sim.closed_loop` does for
planar arms.

The state is ``x = (q, v, W, D)``: coordinates, rates, the work W of the joint torques and the
energy D the modal damping dissipated, so that E(t) - E(0) = W - D is integrated with the motion.
Everything the right-hand side reads is in :class:`SpatialLoopArgs`::

    SpatialLoopArgs(arrays, work,                 the arm (flexarm.engine.spatial_layout)
                    control=SpatialControl(...),  the controller law
                    reference=ReferenceArgs(...), the joint reference
                    scratch=SpatialScratch(...))  preallocated vectors

Controllers (:class:`flexarm.sim.controller.Controller`, packed by :func:`pack_spatial_control`):
a feedforward table; the rigid spatial model's inverse dynamics along the reference (Damaren's
tau_inv: the spatial RNEA of ``Controller.inverse_dynamics``, a SpatialModel with q_e = 0); joint
PD with the undeformed arm's gravity torque; and the mu-tip PD on the 3-D end-effector position
(Damaren 1998 eq. 39 with ``rho`` in R^3: ``tau = -J(theta)^T [K_d (rho_mu' - rho_d') + K_p
(rho_mu - rho_d)]``, ``rho_mu = mu rho + (1 - mu) F(theta)``, F the rigid tip, J (3, n) its
Jacobian, :func:`rigid_tip`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flexarm.engine import spatial_layout as L
from flexarm.engine.spatial_energy import spatial_energy_kernel
from flexarm.engine.spatial_forward_dynamics import spatial_forward_dynamics_kernel
from flexarm.engine.spatial_layout import make_work
from flexarm.engine.spatial_passes import position_pass, velocity_pass
from flexarm.engine.spatial_rnea import spatial_rnea_kernel
from flexarm.jit import njit
from flexarm.sim import radau
from flexarm.sim.closed_loop import JOINT_PD, MU_TIP, ReferenceArgs, _reference_and_table
from flexarm.sim.dopri5 import dopri5_loop

__all__ = ["SpatialRigid", "SpatialControl", "SpatialScratch", "SpatialLoopArgs",
           "make_spatial_scratch", "spatial_loop_args", "pack_spatial_control", "spatial_rhs",
           "spatial_rhs_jacobian", "integrate_spatial", "integrate_spatial_radau",
           "spatial_torques_along", "spatial_along_the_run", "rigid_tip", "TIP_SIZE"]

TIP_SIZE = 3   # the mu-tip output: the end effector's world position (m)


class SpatialRigid(NamedTuple):
    """The rigid spatial model's packed arrays and workspace (in-loop inverse dynamics)."""
    arrays: L.SpatialArrays
    work: L.SpatialWork


class SpatialControl(NamedTuple):
    """The controller law, packed (fields as :class:`flexarm.sim.closed_loop.ControlArgs`)."""
    feedback: int
    Kp: np.ndarray                # (n, n) joint or (3, 3) Cartesian gains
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
    points: np.ndarray            # (6, 3) tip: deflected, rigid, reference; their rates
    jacobian: np.ndarray          # (3, n) rigid end-effector Jacobian
    tau: np.ndarray               # (n,) joint torques
    acc: np.ndarray               # (nq,) accelerations


class SpatialLoopArgs(NamedTuple):
    """Everything :func:`spatial_rhs` reads."""
    arrays: L.SpatialArrays
    work: L.SpatialWork
    control: SpatialControl
    reference: ReferenceArgs
    scratch: SpatialScratch


def make_spatial_scratch(n: int, nq: int) -> SpatialScratch:
    """Fresh scratch vectors for an arm of n joints and nq coordinates."""
    return SpatialScratch(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(nq), np.zeros(nq),
                          np.zeros(nq), np.zeros(n), np.zeros((6, TIP_SIZE)),
                          np.zeros((TIP_SIZE, n)), np.zeros(n), np.zeros(nq))


def _model_work(model) -> L.SpatialWork:
    return make_work(model.n_links, max(model.max_elastic, 1))


def pack_spatial_control(controller, n: int) -> SpatialControl:
    """The law of ``controller`` (a :class:`flexarm.sim.controller.Controller` whose
    ``inverse_dynamics`` is None or a rigid SpatialModel) as the compiled loop reads it."""
    law = controller.law_arrays(n, TIP_SIZE)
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


def spatial_loop_args(model, controller, trajectory) -> SpatialLoopArgs:
    """Everything the compiled spatial loop reads, packed."""
    return SpatialLoopArgs(model.arrays, _model_work(model),
                           pack_spatial_control(controller, model.n_links),
                           ReferenceArgs(*trajectory.kernel_args()),
                           make_spatial_scratch(model.n_links, model.nq))


# ---------------------------------------------------------------------------------------------
# controller law
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def rigid_tip(m, w, q, n, position, jacobian):
    """The end effector's world position (3,) at q and, for revolute joints, the Jacobian (3, n)
    of its rigid motion ``z_j x (p_tip - p_j)`` (z_j the world axis of joint j at its origin p_j;
    with q_e = 0 in q this is the rigid arm's F(theta) and J_theta)."""
    position_pass(m, w, q)
    e = m.ints.shape[0] - 1
    position[:] = w.p[e] + w.R[e] @ w.d[e]
    for j in range(n):
        z = w.R[j] @ m.axis[j]
        r = position - w.p[j]
        jacobian[0, j] = z[1] * r[2] - z[2] * r[1]
        jacobian[1, j] = z[2] * r[0] - z[0] * r[2]
        jacobian[2, j] = z[0] * r[1] - z[1] * r[0]


@njit(cache=True)
def _tip_motion(m, w, q, v, position, rate):
    """The end effector's world position and velocity (3,) at (q, v), deflections included."""
    position_pass(m, w, q)
    velocity_pass(m, w, q, v)
    e = m.ints.shape[0] - 1
    position[:] = w.p[e] + w.R[e] @ w.d[e]
    rate[:] = w.R[e] @ w.v_tip[e]


@njit(cache=True)
def _mu_tip_force(q, v, arrays, work, control, scratch, n):
    """The mu-tip Cartesian force (3,) ``K_d e' + K_p e`` and the rigid Jacobian in scratch."""
    pts, J = scratch.points, scratch.jacobian
    _tip_motion(arrays, work, q, v, pts[0], pts[3])
    for i in range(scratch.q_rigid.size):
        scratch.q_rigid[i] = scratch.ref_theta[i] if i < n else 0.0
    rigid_tip(arrays, work, scratch.q_rigid, n, pts[2], J)
    pts[5] = J @ scratch.ref_rate
    for i in range(n):
        scratch.q_rigid[i] = q[i]
    rigid_tip(arrays, work, scratch.q_rigid, n, pts[1], J)
    pts[4] = J @ np.ascontiguousarray(v[:n])
    mu = control.mu
    err = mu * pts[0] + (1.0 - mu) * pts[1] - pts[2]
    err_rate = mu * pts[3] + (1.0 - mu) * pts[4] - pts[5]
    return control.Kd @ err_rate + control.Kp @ err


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
        force = _mu_tip_force(q, v, arrays, work, control, scratch, n)
        J = scratch.jacobian
        for j in range(n):
            tau[j] -= J[0, j] * force[0] + J[1, j] * force[1] + J[2, j] * force[2]


# ---------------------------------------------------------------------------------------------
# the right-hand side, its Jacobian and the integrators
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def _dissipation(arrays, v):
    """Power taken by the modal damping, sum over links of q_e'^T D q_e'."""
    total = 0.0
    for i in range(arrays.ints.shape[0]):
        q0, ne = arrays.ints[i, L.Q0], arrays.ints[i, L.NE]
        for j in range(ne):
            for k in range(ne):
                total += arrays.D[i, j, k] * v[q0 + j] * v[q0 + k]
    return total


@njit(cache=True, inline="always")
def spatial_rhs(t, x, args, xdot):
    """x' for x = (q, v, W, D): the compiled spatial closed loop (module docstring)."""
    nq = (x.size - 2) // 2
    q = x[:nq]
    v = x[nq: 2 * nq]
    s = args.scratch
    tau, acc = s.tau, s.acc
    spatial_controller_torque(t, q, v, args.arrays, args.work, args.control, args.reference, s, tau)
    if spatial_forward_dynamics_kernel(args.arrays, args.work, q, v, tau, acc) != 0:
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
    xdot[2 * nq + 1] = _dissipation(args.arrays, v)


@njit(cache=True)
def spatial_rhs_jacobian(t, x, args, f0, jac):
    """Forward-difference Jacobian of :func:`spatial_rhs` (:func:`flexarm.sim.radau.difference_jacobian`)."""
    radau.difference_jacobian(spatial_rhs, t, x, args, f0, jac)


@njit(cache=True)
def integrate_spatial(args, x0, t_out, rtol, atol, max_steps, x_out, carry):
    """Dormand-Prince 5(4) on ``spatial_rhs`` (:func:`flexarm.sim.dopri5.dopri5_loop`)."""
    return dopri5_loop(spatial_rhs, args, x0, t_out, rtol, atol, max_steps, np.inf, x_out, carry)


@njit(cache=True)
def integrate_spatial_radau(args, x0, t_out, rtol, atol, max_steps, x_out, ws):
    """Radau IIA(5) on ``spatial_rhs`` (:func:`flexarm.sim.radau.radau5_loop`)."""
    return radau.radau5_loop(spatial_rhs, spatial_rhs_jacobian, args, x0, t_out, rtol, atol,
                             max_steps, np.inf, x_out, ws)


# ---------------------------------------------------------------------------------------------
# post-processing
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def spatial_torques_along(t_out, x_out, args, torques):
    """The controller's torques (nt, n) at every output row."""
    nq = (x_out.shape[1] - 2) // 2
    s = args.scratch
    for k in range(t_out.size):
        q, v = x_out[k, :nq], x_out[k, nq: 2 * nq]
        spatial_controller_torque(t_out[k], q, v, args.arrays, args.work, args.control,
                                  args.reference, s, s.tau)
        torques[k, :] = s.tau


@njit(cache=True)
def spatial_along_the_run(m, w, x, n, energies, tips, rigid):
    """Per output row: energies (3,) and the deflected and rigid world tips of every link (n, 3)."""
    nq = (x.shape[1] - 2) // 2
    q_rigid = np.zeros(nq)
    for k in range(x.shape[0]):
        q = np.ascontiguousarray(x[k, :nq])
        spatial_energy_kernel(m, w, q, np.ascontiguousarray(x[k, nq: 2 * nq]), energies[k])
        position_pass(m, w, q)
        for i in range(n):
            tips[k, i] = w.p[i] + w.R[i] @ w.d[i]
        q_rigid[:n] = q[:n]
        position_pass(m, w, q_rigid)
        for i in range(n):
            rigid[k, i] = w.p[i] + w.R[i] @ w.d[i]
