"""The compiled closed loop: controller law, prescribed joints, forward dynamics and the two
integrator drivers that run it, all in machine code.

The state is ``x = (q, v, W, D)``: coordinates, rates, the work W done by the joint torques and the
energy D dissipated by damping, so the energy audit (E(t) - E(0) = W - D) is integrated to the
same accuracy as the motion. Every compiled function takes its arguments by name, in the named
tuples below (Numba compiles a NamedTuple as a struct: no Python, no positional unpacking)::

    LoopArgs(ilink, flink, modal, glob, work,        the arm (flexarm.engine.layout) + workspace
             control=ControlArgs(...),               the controller law
             reference=ReferenceArgs(...),           the joint reference
             scratch=Scratch(...),                   preallocated vectors
             forward_dynamics=Articulated(nq),       how the accelerations are found
             control_law=None,                       or the generated C controller law
             base=None)                              or the prescribed base motion

On a moving base (``base`` a BaseMotionArgs) the base state at t is written at the head of
``work`` before anything else reads it (:func:`_move_base`), and the power the ground delivers
to the arm (the base's wrench times its velocity) is added to the integrated work W, so that
E(t) - E(0) = W - D still closes (docs/dynamics.md section 13). Like the engine, this is picked
by the field's type when Numba compiles: on a fixed base (None) both compile to nothing.

``dopri5_segment`` and ``radau_segment`` name ``arm_rhs`` and inline the one driver loop of
:mod:`flexarm.sim.dopri5` / :mod:`flexarm.sim.radau` (in a workspace the run allocates once);
``integrate_arm`` and ``integrate_arm_radau``, the entry points, run a batch of segments of them
(:mod:`flexarm.sim.segments`).

Engines: ``forward_dynamics`` names the route to the accelerations (:func:`loop_dynamics`): the
engine's articulated-body recursion (:class:`Articulated`), its mass matrix (:class:`MassMatrix`,
small arms), the mass matrix reduced to the free coordinates where joints are driven along the
reference (:class:`Prescribed`), or the generated ``fa_forward_dynamics`` of
:class:`flexarm.codegen.c_target.CompiledModel` (:class:`GeneratedDynamics`); ``control_law`` None
runs the engine's controller law, :class:`GeneratedLaw` the generated C one. :func:`_accelerations`
and :func:`_generated_law` pick one by the field's type when Numba compiles, so a run compiles the
one route it takes, each is its own cached specialisation and the path has no branch. The C
functions are called by their addresses, integers read from the argument at run time
(:mod:`flexarm.sim.c_calls`), so one compiled loop serves every arm, native library included.
``ControlArgs.feedback`` names the feedback law the same way (:func:`feedback_law`:
:class:`NoFeedback`, :class:`JointPD` or :class:`MuTip`, picked by :func:`_feedback`), so a
joint-PD run compiles no mu-tip kinematics and a mu-tip run no joint PD.

Speed: Numba counts references (an atomic add and subtract) to every array a variable takes
from the nested named tuples, which cost the right-hand side about 1.5 us per call on the
Damaren arm, more than its forward dynamics. So ``arm_rhs``, ``torques_along`` and the rows of
``along_the_run``, which allocate nothing, are compiled without reference counting
(:func:`flexarm.jit.njit_borrowing`), with their helpers inlined into them (``inline="always"``);
the drivers call ``arm_rhs``. Under mu-tip the arm's position pass at q serves both the
deflected end effector and forward dynamics.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flexarm.choices import FEEDBACKS
from flexarm.engine.base_motion import base_to_world, evaluate_base
from flexarm.engine.energy import energy_inlined
from flexarm.engine.forward_dynamics import (ARTICULATED_FROM_NQ, articulated_inlined,
                                             mass_matrix_inlined)
from flexarm.engine.layout import (BASE_STATE, BASE_STATE_SIZE, BASE_VX, BASE_VY, BASE_W,
                                   GRAVITY_X, GRAVITY_Y, JOINT_ANGLE, JOINT_KIND, JOINT_Q, LENGTH,
                                   N_MODES, OFF_DAMPING, Q0, ROOT_FX, ROOT_FY, ROOT_NZ)
from flexarm.engine.mass_matrix import mass_matrix_kernel
from flexarm.engine.positions import position_pass
from flexarm.engine.rnea import rnea_inlined, rnea_pass, root_acceleration
from flexarm.engine.tables import interval_of
from flexarm.engine.tips import end_effector_from_positions, link_tips, rigid_tip_and_jacobian
from flexarm import jit
from flexarm.jit import njit, njit_borrowing, overload
from flexarm.sim import radau
from flexarm.sim.dopri5 import dopri5_in
from flexarm.sim.prescribed import solve_with_prescribed
from flexarm.sim.segments import over_segments
from flexarm.sim.trajectory import evaluate_reference

__all__ = ["FEEDBACKS", "ReferenceArgs", "RigidArm", "ControlArgs", "Scratch", "LoopArgs",
           "Articulated", "MassMatrix", "Prescribed", "GeneratedDynamics", "GeneratedLaw",
           "loop_dynamics", "NoFeedback", "JointPD", "MuTip",
           "feedback_law", "make_scratch", "arm_rhs", "rhs_jacobian", "controller_torque", "torques_along",
           "integrate_arm", "integrate_arm_radau", "along_the_run"]

JOINT_PD, MU_TIP = FEEDBACKS.index("joint-pd"), FEEDBACKS.index("mu-tip")


class ReferenceArgs(NamedTuple):
    """The arguments of :func:`flexarm.sim.trajectory.evaluate_reference` (after the time)."""
    code: int
    theta0: np.ndarray
    theta1: np.ndarray
    duration: float
    times: np.ndarray
    values: np.ndarray
    rates: np.ndarray
    accels: np.ndarray


class RigidArm(NamedTuple):
    """A rigid model's packed arrays and its workspace, for in-loop inverse dynamics."""
    ilink: np.ndarray
    flink: np.ndarray
    modal: np.ndarray
    glob: np.ndarray
    work: np.ndarray


class NoFeedback(NamedTuple):
    """``ControlArgs.feedback``: no feedback (the law is the feedforward alone)."""
    code: int                     # index in FEEDBACKS (the generated C law reads it)


class JointPD(NamedTuple):
    """``ControlArgs.feedback``: joint PD (and the undeformed arm's gravity torque)."""
    code: int


class MuTip(NamedTuple):
    """``ControlArgs.feedback``: Damaren's mu-tip law on the end effector."""
    code: int


FEEDBACK_LAWS = dict(zip(FEEDBACKS, (NoFeedback, JointPD, MuTip)))


def feedback_law(index: int):
    """The ``ControlArgs.feedback`` of the law FEEDBACKS[index]: its own type, so that Numba
    compiles that law alone (as ``LoopArgs.forward_dynamics`` names one route)."""
    return FEEDBACK_LAWS[FEEDBACKS[index]](index)


class ControlArgs(NamedTuple):
    """The controller law (:class:`flexarm.sim.controller.Controller`), packed."""
    feedback: object              # feedback_law(): NoFeedback, JointPD or MuTip
    Kp: np.ndarray                # (n, n) joint or (2, 2) Cartesian gains
    Kd: np.ndarray
    mu: float                     # Damaren's mu-tip parameter
    gravity_compensation: bool    # joint PD: add the undeformed arm's gravity torque
    ff_times: np.ndarray          # (k,) feedforward table, linearly interpolated
    ff_torques: np.ndarray        # (k, n)
    inverse_dynamics: bool        # add the rigid inverse dynamics along the reference
    rigid: RigidArm


class Scratch(NamedTuple):
    """Preallocated vectors of the closed loop (n joints, nq coordinates)."""
    ref_theta: np.ndarray         # (n,) reference angle, rate, acceleration
    ref_rate: np.ndarray
    ref_accel: np.ndarray
    q_rigid: np.ndarray           # (nq,) the measured joints with q_e = 0
    zeros: np.ndarray             # (nq,)
    generalized: np.ndarray       # (nq,) inverse-dynamics output
    tips: np.ndarray              # (4, n, 4) deflected, rigid, reference end effector (row
                                  # n - 1; the reference's link tips where they are computed
                                  # on their own); mu-tip errors (row 0)
    jacobian: np.ndarray          # (2, n) rigid Jacobian
    tau: np.ndarray               # (n,) joint torques
    acc: np.ndarray               # (nq,) accelerations
    mass: np.ndarray              # (nq, nq) mass matrix (prescribed joints)
    free: np.ndarray              # (nq,) int64 indices of the free coordinates
    reduced_rhs: np.ndarray       # (nq,) right-hand side of the free coordinates
    reduced_mass: np.ndarray      # (nq * nq,) their mass matrix, factored in place
    bias: np.ndarray              # (nq,) bias forces


class Articulated(NamedTuple):
    """``LoopArgs.forward_dynamics``: the engine's articulated-body recursion (O(bodies))."""
    nq: int


class MassMatrix(NamedTuple):
    """``LoopArgs.forward_dynamics``: the engine's mass matrix and its Cholesky factors (the
    faster route below ARTICULATED_FROM_NQ coordinates)."""
    nq: int


class Prescribed(NamedTuple):
    """``LoopArgs.forward_dynamics`` where joints are driven along the reference: the engine's
    mass matrix reduced to the free coordinates (and the torque the driven joints need)."""
    mask: np.ndarray              # (n,) bool: the driven joints


class GeneratedDynamics(NamedTuple):
    """``LoopArgs.forward_dynamics``: the generated C ``fa_forward_dynamics`` at ``address``
    (:meth:`flexarm.codegen.c_target.CompiledModel.address`; its library loaded for the run)."""
    address: int


class GeneratedLaw(NamedTuple):
    """``LoopArgs.control_law``: the generated C ``fa_control_law`` at ``address``."""
    address: int


def loop_dynamics(nq: int, prescribed: np.ndarray, generated=None):
    """The ``LoopArgs.forward_dynamics`` of an arm of nq coordinates with the joints of the
    mask ``prescribed`` (n,) driven: Prescribed where any is (on the engine's kernels, as the
    post-processing), else the generated C forward dynamics (a GeneratedDynamics) if given,
    else the engine's faster route for nq. Numba compiles only the route named."""
    if prescribed.any():
        return Prescribed(prescribed)
    if generated is not None:
        return generated
    return Articulated(nq) if nq >= ARTICULATED_FROM_NQ else MassMatrix(nq)


class LoopArgs(NamedTuple):
    """Everything :func:`arm_rhs` reads."""
    ilink: np.ndarray
    flink: np.ndarray
    modal: np.ndarray
    glob: np.ndarray
    work: np.ndarray
    control: ControlArgs
    reference: ReferenceArgs
    scratch: Scratch
    forward_dynamics: object      # loop_dynamics(): Articulated, MassMatrix, Prescribed, Generated..
    control_law: object = None    # None: the engine's law; else a GeneratedLaw
    base: object = None           # None: a fixed base; else BaseMotionArgs


def make_scratch(n: int, nq: int) -> Scratch:
    """Fresh scratch vectors for an arm of n joints and nq coordinates."""
    return Scratch(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(nq), np.zeros(nq), np.zeros(nq),
                   np.zeros((4, n, 4)), np.zeros((2, n)), np.zeros(n), np.zeros(nq),
                   np.zeros((nq, nq)), np.zeros(nq, dtype=np.int64), np.zeros(nq),
                   np.zeros(nq * nq), np.zeros(nq))


# ---------------------------------------------------------------------------------------------
# controller law
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def _interp_row(times, table, t, j):
    """Linear interpolation of column j of ``table`` at t (held constant outside the table)."""
    k = times.size
    if k == 1 or t <= times[0]:
        return table[0, j]
    if t >= times[k - 1]:
        return table[k - 1, j]
    i = interval_of(times, k, t)
    u = (t - times[i]) / (times[i + 1] - times[i])
    return (1.0 - u) * table[i, j] + u * table[i + 1, j]


@njit(cache=True, inline="always")
def _reference_and_table(t, control, reference, scratch, tau):
    """The reference at t into the scratch vectors, and the feedforward table's torque into tau."""
    code, theta0, theta1, duration, times, values, rates, accels = reference
    evaluate_reference(code, theta0, theta1, duration, times, values, rates, accels, t,
                       scratch.ref_theta, scratch.ref_rate, scratch.ref_accel)
    ff_times, ff_torques = control.ff_times, control.ff_torques
    for j in range(tau.size):
        tau[j] = _interp_row(ff_times, ff_torques, t, j)


@njit(cache=True, inline="always")
def controller_torque(t, q, v, ilink, flink, modal, glob, work, control, reference, scratch, tau,
                      control_law):
    """The joint torques (n,) of the controller at time t and state (q, v), written into tau:
    feedforward table + rigid inverse dynamics along the reference + feedback, on the engine's
    kernels (``control_law`` None) or in the generated C ``fa_control_law``. Returns True when
    it leaves the arm's position pass at q in work (for forward dynamics to share)."""
    _reference_and_table(t, control, reference, scratch, tau)
    if _generated_law(control_law, q, v, control, scratch, tau):
        return False
    return _engine_law(q, v, ilink, flink, modal, glob, work, control, scratch, tau)


@njit(cache=True, inline="always")
def _engine_law(q, v, ilink, flink, modal, glob, work, control, scratch, tau):
    """Add the rigid inverse dynamics along the reference (in scratch) and the feedback to tau;
    True when the position pass at q is left in work (mu-tip)."""
    inverse_dynamics, rigid = control.inverse_dynamics, control.rigid
    generalized = scratch.generalized
    if inverse_dynamics:
        # rigid inverse dynamics along the reference (Damaren's tau_inv)
        r_ilink, r_flink, r_modal, r_glob, r_work = rigid
        rnea_inlined(r_ilink, r_flink, r_modal, r_glob, r_work, scratch.ref_theta,
                    scratch.ref_rate, scratch.ref_accel, True, generalized)
        for j in range(tau.size):
            tau[j] += generalized[j]
    positioned = _feedback(control.feedback, q, v, ilink, flink, modal, glob, work, control,
                           scratch, tau)
    if (_compensates_gravity(control.feedback) and control.gravity_compensation
            and (glob[GRAVITY_X] != 0.0 or glob[GRAVITY_Y] != 0.0)):
        # joint PD's gravity torque of the undeformed arm (here, not in _joint_pd: the law's
        # overload then compiles without the inverse dynamics linked into it)
        q_rigid, zeros, n = scratch.q_rigid, scratch.zeros, tau.size
        for i in range(q_rigid.size):
            q_rigid[i] = q[i] if i < n else 0.0
        rnea_inlined(ilink, flink, modal, glob, work, q_rigid, zeros, zeros, True, generalized)
        for j in range(n):
            tau[j] += generalized[j]
    return positioned


def _feedback(law, q, v, ilink, flink, modal, glob, work, control, scratch, tau):
    """Add the feedback of the law ``law`` (NoFeedback, JointPD or MuTip: chosen when Numba
    compiles, so a run compiles its own law alone) to tau; True when the position pass at q
    is left in work (mu-tip)."""


def _joint_pd(law, q, v, ilink, flink, modal, glob, work, control, scratch, tau):
    """Joint PD on the reference (its gravity torque: :func:`_engine_law`)."""
    Kp, Kd, ref_theta, ref_rate = control.Kp, control.Kd, scratch.ref_theta, scratch.ref_rate
    n = tau.size
    for j in range(n):
        for k in range(n):
            tau[j] += Kp[j, k] * (ref_theta[k] - q[k]) + Kd[j, k] * (ref_rate[k] - v[k])
    return False


def _mu_tip(law, q, v, ilink, flink, modal, glob, work, control, scratch, tau):
    """Damaren's mu-tip law (eq. 39) on the deflected, rigid and reference end effectors."""
    Kp, Kd, mu, rigid = control.Kp, control.Kd, control.mu, control.rigid
    ref_theta, ref_rate = scratch.ref_theta, scratch.ref_rate
    tips, jacobian = scratch.tips, scratch.jacobian
    n = tau.size
    e = n - 1
    # the deflected tip on the position pass that forward dynamics then reuses; the rigid
    # tip and the Jacobian in one pass; the reference's tip on the rigid model's position
    # pass of its inverse dynamics where that is the same chain
    position_pass(ilink, flink, modal, glob, q, work)
    end_effector_from_positions(ilink, flink, modal, work, v, tips[0, e])
    rigid_tip_and_jacobian(ilink, flink, q, v, jacobian, tips[1, e])
    if control.inverse_dynamics and _same_rigid_chain(ilink, flink, rigid.ilink, rigid.flink):
        end_effector_from_positions(rigid.ilink, rigid.flink, rigid.modal, rigid.work,
                                    ref_rate, tips[2, e])
    else:   # bool(): one compiled link_tips for this and along_the_run (not per literal)
        link_tips(ilink, flink, modal, ref_theta, ref_rate, bool(False), tips[2])
    for r in range(2):
        rho_mu = mu * tips[0, e, r] + (1.0 - mu) * tips[1, e, r]
        rate_mu = mu * tips[0, e, 2 + r] + (1.0 - mu) * tips[1, e, 2 + r]
        tips[3, 0, r] = rho_mu - tips[2, e, r]
        tips[3, 0, 2 + r] = rate_mu - tips[2, e, 2 + r]
    err = tips[3, 0]        # the Cartesian force, once (not per joint)
    fx = Kd[0, 0] * err[2] + Kp[0, 0] * err[0] + Kd[0, 1] * err[3] + Kp[0, 1] * err[1]
    fy = Kd[1, 0] * err[2] + Kp[1, 0] * err[0] + Kd[1, 1] * err[3] + Kp[1, 1] * err[1]
    for j in range(n):
        tau[j] -= jacobian[0, j] * fx + jacobian[1, j] * fy
    return True


@overload(_feedback, inline="always")
def _feedback_of(law, q, v, ilink, flink, modal, glob, work, control, scratch, tau):
    if _is_route(law, JointPD):
        return _joint_pd
    if _is_route(law, MuTip):
        return _mu_tip
    if _is_route(law, NoFeedback):
        return lambda law, q, v, ilink, flink, modal, glob, work, control, scratch, tau: False
    return None


def _compensates_gravity(law):
    """Whether the law adds the undeformed arm's gravity torque (joint PD; a constant when
    Numba compiles)."""


@overload(_compensates_gravity, inline="always")
def _compensates_gravity_of(law):
    compensates = _is_route(law, JointPD)
    return lambda law: compensates


@njit(cache=True)
def _same_rigid_chain(ilink, flink, r_ilink, r_flink):
    """Whether the rigid model's bodies are the arm's, joint for joint and length for length
    (then its position pass along the reference gives the reference's tip)."""
    if r_ilink.shape[0] != ilink.shape[0]:
        return False
    for i in range(ilink.shape[0]):
        if (r_ilink[i, JOINT_KIND] != ilink[i, JOINT_KIND] or r_ilink[i, JOINT_Q] != ilink[i, JOINT_Q]
                or r_flink[i, LENGTH] != flink[i, LENGTH]
                or r_flink[i, JOINT_ANGLE] != flink[i, JOINT_ANGLE]):
            return False
    return True


def _generated_law(control_law, q, v, control, scratch, tau):
    """With a generated ``fa_control_law`` (a GeneratedLaw), add its torques to tau and return
    True; with None, return False (chosen when Numba compiles, like :func:`_accelerations`; the
    overload calls nothing inlined, which Numba's inliner does not support inside an
    overload)."""


@overload(_generated_law, inline="always")
def _generated_law_of(control_law, q, v, control, scratch, tau):
    if isinstance(control_law, jit.types.NoneType):
        def engine(control_law, q, v, control, scratch, tau):
            return False
        return engine
    if not _is_route(control_law, GeneratedLaw):
        return None
    from flexarm.sim.c_calls import call_control_law

    def generated(control_law, q, v, control, scratch, tau):
        # the C law adds the rigid inverse dynamics and the feedback (Kp, Kd: C-contiguous,
        # Controller.pack); the reference and the table are the run's, evaluated before
        call_control_law(control_law.address, q.ctypes.data, v.ctypes.data,
                         scratch.ref_theta.ctypes.data, scratch.ref_rate.ctypes.data,
                         scratch.ref_accel.ctypes.data, np.int32(control.feedback.code),
                         np.int32(control.inverse_dynamics),
                         np.int32(control.gravity_compensation), control.mu,
                         control.Kp.ctypes.data, control.Kd.ctypes.data, tau.ctypes.data)
        return True
    return generated


# ---------------------------------------------------------------------------------------------
# dynamics with prescribed joints, the right-hand side and its Jacobian
# ---------------------------------------------------------------------------------------------
@njit_borrowing(cache=True)
def _prescribed_accelerations(prescribed, ilink, flink, modal, glob, work, s, q, v, tau, acc):
    """Accelerations acc with the joints of the mask ``prescribed`` (n,) driven along the
    reference acceleration (in the scratch s); the torque those joints need is written into
    tau[j]. Returns 0 or a Cholesky failure code. (Compiled on its own, for Prescribed
    dynamics only: inlined through the overloads below it computed nothing, Numba 0.68.)"""
    # the mass matrix's position pass at q serves the bias forces too
    mass_matrix_kernel(ilink, flink, modal, glob, work, q, s.mass)
    a0x, a0y = root_acceleration(glob, work, True)
    rnea_pass(ilink, flink, modal, glob, work, q, v, v, False, a0x, a0y, True, s.bias)
    return solve_with_prescribed(s.mass, s.bias, prescribed, s.ref_accel, tau, acc, s.free,
                                 s.reduced_rhs, s.reduced_mass)


def _prescribed(forward_dynamics, ilink, flink, modal, glob, work, scratch, q, v, tau, acc,
                positioned):
    """The implementation of :func:`_accelerations` and :func:`_driven_torques` for Prescribed."""
    return _prescribed_accelerations(forward_dynamics.mask, ilink, flink, modal, glob, work,
                                     scratch, q, v, tau, acc)


def _accelerations(forward_dynamics, ilink, flink, modal, glob, work, scratch, q, v, tau, acc,
                   positioned):
    """Accelerations acc (nq,) under tau, by the route ``forward_dynamics`` names
    (:func:`loop_dynamics`); returns 0 or a Cholesky failure code. The engine's routes start
    from the position pass at q, already in work when ``positioned``."""


def _is_route(numba_type, route):
    """Whether the Numba type ``numba_type`` is the named tuple class ``route`` (a forward
    dynamics route or a feedback law)."""
    return isinstance(numba_type, jit.types.BaseNamedTuple) and numba_type.instance_class is route


@overload(_accelerations, inline="always")
def _accelerations_of(forward_dynamics, ilink, flink, modal, glob, work, scratch, q, v, tau, acc,
                      positioned):
    if _is_route(forward_dynamics, Prescribed):
        return _prescribed
    if _is_route(forward_dynamics, Articulated) or _is_route(forward_dynamics, MassMatrix):
        route = (articulated_inlined if _is_route(forward_dynamics, Articulated)
                 else mass_matrix_inlined)

        def engine(forward_dynamics, ilink, flink, modal, glob, work, scratch, q, v, tau, acc,
                   positioned):
            if not positioned:
                position_pass(ilink, flink, modal, glob, q, work)
            return route(ilink, flink, modal, glob, work, q, v, tau, acc)
        return engine
    if _is_route(forward_dynamics, GeneratedDynamics):
        from flexarm.sim.c_calls import call_forward_dynamics

        def generated(forward_dynamics, ilink, flink, modal, glob, work, scratch, q, v, tau, acc,
                      positioned):
            # q and v are unit-stride slices of the state; tau and acc are scratch vectors
            return call_forward_dynamics(forward_dynamics.address, q.ctypes.data, v.ctypes.data,
                                         tau.ctypes.data, acc.ctypes.data)
        return generated
    return None


def _driven_torques(forward_dynamics, ilink, flink, modal, glob, work, scratch, q, v, tau, acc,
                    positioned):
    """With Prescribed dynamics, the torque the driven joints need into tau (and the
    accelerations into acc); nothing otherwise (chosen when Numba compiles)."""


@overload(_driven_torques, inline="always")
def _driven_torques_of(forward_dynamics, ilink, flink, modal, glob, work, scratch, q, v, tau, acc,
                       positioned):
    if _is_route(forward_dynamics, Prescribed):
        return _prescribed
    return (lambda forward_dynamics, ilink, flink, modal, glob, work, scratch, q, v, tau, acc,
            positioned: 0)


def _move_base(base, t, work, control):
    """The base state at time t into the head of work, and of the rigid model's work when the
    controller's feedforward uses it: the controller knows the prescribed motion of its
    vehicle (nothing on a fixed base, ``base`` None)."""


@overload(_move_base, inline="always")
def _move_base_of(base, t, work, control):
    if isinstance(base, jit.types.NoneType):
        return lambda base, t, work, control: None

    def move(base, t, work, control):
        evaluate_base(base.shapes, base.knots, base.splines, base.counts, t,
                      work[BASE_STATE:BASE_STATE + BASE_STATE_SIZE])
        if control.inverse_dynamics:
            rigid_work = control.rigid.work
            for i in range(BASE_STATE, BASE_STATE + BASE_STATE_SIZE):
                rigid_work[i] = work[i]
    return move


def _ground_power(base, ilink, flink, modal, glob, work, q, v, acc, generalized):
    """Power the moving base delivers to the arm at acceleration acc: its wrench (inverse
    dynamics with gravity, left in the ROOT_* slots) times the base's velocity and rate (0 on
    a fixed base, ``base`` None)."""


@overload(_ground_power, inline="always")
def _ground_power_of(base, ilink, flink, modal, glob, work, q, v, acc, generalized):
    if isinstance(base, jit.types.NoneType):
        return lambda base, ilink, flink, modal, glob, work, q, v, acc, generalized: 0.0

    def power(base, ilink, flink, modal, glob, work, q, v, acc, generalized):
        rnea_inlined(ilink, flink, modal, glob, work, q, v, acc, True, generalized)
        return (work[BASE_STATE + ROOT_FX] * work[BASE_STATE + BASE_VX]
                + work[BASE_STATE + ROOT_FY] * work[BASE_STATE + BASE_VY]
                + work[BASE_STATE + ROOT_NZ] * work[BASE_STATE + BASE_W])
    return power


@njit(cache=True, inline="always")
def _torques_and_accelerations(t, q, v, args, tau, acc):
    """Controller torques into tau and accelerations into acc; returns 0 or a Cholesky failure
    code. (The named tuples are unpacked here, once per evaluation, and leaves handed down:
    each nested tuple bound to a local costs reference counts on all its arrays.)"""
    (ilink, flink, modal, glob, work, control, reference, scratch, forward_dynamics, control_law,
     base) = args
    _move_base(base, t, work, control)
    positioned = controller_torque(t, q, v, ilink, flink, modal, glob, work, control, reference,
                                   scratch, tau, control_law)
    return _accelerations(forward_dynamics, ilink, flink, modal, glob, work, scratch, q, v, tau,
                          acc, positioned)


@njit_borrowing(cache=True)
def arm_rhs(t, x, args, xdot):
    """x' for x = (q, v, W, D): the compiled closed loop (see the module docstring)."""
    nq = (x.size - 2) // 2
    q = x[:nq]
    v = x[nq: 2 * nq]
    tau = args.scratch.tau
    acc = args.scratch.acc
    if _torques_and_accelerations(t, q, v, args, tau, acc) != 0:
        for i in range(x.size):
            xdot[i] = np.nan
        return
    power = 0.0
    for j in range(tau.size):
        power += tau[j] * v[j]
    ilink, modal = args.ilink, args.modal
    power += _ground_power(args.base, ilink, args.flink, modal, args.glob, args.work, q, v, acc,
                           args.scratch.generalized)
    dissipation = 0.0
    for i in range(ilink.shape[0]):
        qo = ilink[i, Q0]
        damping = ilink[i, OFF_DAMPING]
        for j in range(ilink[i, N_MODES]):
            dissipation += modal[damping + j] * v[qo + j] ** 2
    for i in range(nq):
        xdot[i] = v[i]
        xdot[nq + i] = acc[i]
    xdot[2 * nq] = power
    xdot[2 * nq + 1] = dissipation


@njit(cache=True)
def rhs_jacobian(t, x, args, f0, jac):
    """Forward-difference Jacobian d(arm_rhs)/dx (nx, nx) at (t, x), given f0 = arm_rhs(t, x)
    (:func:`flexarm.sim.radau.difference_jacobian`)."""
    radau.difference_jacobian(arm_rhs, t, x, args, f0, jac)


@njit_borrowing(cache=True, native=True)
def torques_along(t_out, x_out, args, torques):
    """Re-evaluate the controller (and prescribed-joint torques) at every output row."""
    nq = (x_out.shape[1] - 2) // 2
    scratch = args.scratch
    tau, acc = scratch.tau, scratch.acc
    for k in range(t_out.size):
        q, v = x_out[k, :nq], x_out[k, nq: 2 * nq]
        _move_base(args.base, t_out[k], args.work, args.control)
        positioned = controller_torque(t_out[k], q, v, args.ilink, args.flink, args.modal,
                                       args.glob, args.work, args.control, args.reference,
                                       scratch, tau, args.control_law)
        # the torque the driven joints need (no forward dynamics otherwise)
        _driven_torques(args.forward_dynamics, args.ilink, args.flink, args.modal, args.glob,
                        args.work, scratch, q, v, tau, acc, positioned)
        for j in range(tau.size):
            torques[k, j] = tau[j]


# ---------------------------------------------------------------------------------------------
# the integrators, one driver loop each, named for arm_rhs so that Numba caches them
# ---------------------------------------------------------------------------------------------
@njit(inline="always")
def dopri5_segment(args, x0, t_out, rtol, atol, max_steps, x_out, ws):
    """Dormand-Prince 5(4) on ``arm_rhs`` over one segment, in the arrays of a
    :func:`flexarm.sim.dopri5.dopri5_workspace` (:func:`flexarm.sim.dopri5.dopri5_in`); inlined
    into :func:`integrate_arm`, which runs without reference counting: an atomic count per
    array view (the stage rows) was 1-3 % of a step on Damaren's arm under mu-tip, 5-9 % under
    Radau. (Inlined, not a compiled layer of its own: that layer cost 1.7 s of a first run's
    compiling.)"""
    return dopri5_in(arm_rhs, args, x0, t_out, rtol, atol, max_steps, np.inf, x_out, ws)


@njit(inline="always")
def radau_segment(args, x0, t_out, rtol, atol, max_steps, x_out, ws):
    """Radau IIA(5) on ``arm_rhs`` and ``rhs_jacobian`` over one segment
    (:func:`flexarm.sim.radau.radau5_in`), inlined into :func:`integrate_arm_radau`, as
    :func:`dopri5_segment`."""
    return radau.radau5_in(arm_rhs, rhs_jacobian, args, x0, t_out, rtol, atol, max_steps, np.inf,
                           x_out, ws)


@njit_borrowing(cache=True, native=True)
def integrate_arm(args, x0, grids, offsets, first, last, rtol, atol, max_steps, soft_steps, rows,
                  carry, counts):
    """Dormand-Prince 5(4) over a batch of segments (:func:`flexarm.sim.segments.over_segments`)."""
    return over_segments(dopri5_segment, args, x0, grids, offsets, first, last, rtol, atol,
                         max_steps, soft_steps, rows, carry, counts)


@njit_borrowing(cache=True, native=True)
def integrate_arm_radau(args, x0, grids, offsets, first, last, rtol, atol, max_steps, soft_steps,
                        rows, ws, counts):
    """Radau IIA(5) over a batch of segments (:func:`flexarm.sim.segments.over_segments`)."""
    return over_segments(radau_segment, args, x0, grids, offsets, first, last, rtol, atol,
                         max_steps, soft_steps, rows, ws, counts)


# ---------------------------------------------------------------------------------------------
# post-processing
# ---------------------------------------------------------------------------------------------
def _base_at(base, t, state):
    """The base state at time t into state (left as it is, zero, on a fixed base: ``base``
    None)."""


@overload(_base_at, inline="always")
def _base_at_of(base, t, state):
    if isinstance(base, jit.types.NoneType):
        return lambda base, t, state: None
    return lambda base, t, state: evaluate_base(base.shapes, base.knots, base.splines,
                                                base.counts, t, state)


def _tips_to_world(base, state, tips, rigid):
    """Tip rows from the base frame into the world's where the base moves (nothing on a fixed
    base, ``base`` None)."""


@overload(_tips_to_world, inline="always")
def _tips_to_world_of(base, state, tips, rigid):
    if isinstance(base, jit.types.NoneType):
        return lambda base, state, tips, rigid: None

    def turn(base, state, tips, rigid):
        if base.moving:
            base_to_world(state, tips)
            base_to_world(state, rigid)
    return turn


@njit_borrowing(cache=True, native=True)
def along_the_run(ilink, flink, modal, glob, base, t, x, energies, tips, rigid, state):
    """Energies (nt, 3) and deflected / rigid link tips (nt, n, 4) in the world at every output
    row (times t (nt,), on the base motion ``base``: a BaseMotionArgs, or None for a fixed
    base, which compiles no base motion); ``state`` (BASE_STATE_SIZE,): scratch for the base
    state (zeros: a fixed base)."""
    nq = (x.shape[1] - 2) // 2
    for k in range(x.shape[0]):
        q = x[k, :nq]
        v = x[k, nq: 2 * nq]
        _base_at(base, t[k], state)
        energy_inlined(ilink, flink, modal, glob, state, q, v, energies[k])
        for rigid_pass in range(2):   # a run-time flag: one compiled link_tips for both
            deflected = rigid_pass == 0
            link_tips(ilink, flink, modal, q, v, deflected, tips[k] if deflected else rigid[k])
        _tips_to_world(base, state, tips[k], rigid[k])
