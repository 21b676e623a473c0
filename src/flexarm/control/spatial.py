"""Controllers of spatial arms (docs/spatial.md section 10): the rigid spatial model for the
feedforward, the static sag, and the default joint PD and mu-tip gains by the planar rules of
:mod:`flexarm.control.gains`, with the spatial engine's mass matrix, stiffness and modes.

The mu-tip output is the end effector's 3-D world position (Damaren 1998 eq. 3 with rho in R^3:
``rho_mu = F(theta) + mu (rho - F(theta))``) or, with ``task='pose'``, its 6-D pose (position
and world rotation vector, :mod:`flexarm.sim.spatial_loop`); its gains are 3 x 3 or 6 x 6 and
scaled by the task-space inertia ``(J M_thth^-1 J^T)^+`` (a pseudo-inverse: a planar arm's
out-of-plane direction, or the three rotations a three-joint arm cannot set apart from its
position, get no gain).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flexarm.arm.spec import SpatialLink
from flexarm.control.feedforward import rigid_spec
from flexarm.choices import SPATIAL_TASKS
from flexarm.control.gains import (DAMAREN_RATE, DEFAULT_ZETA, GRAVITY_MARGIN,
                                   MAX_DEFAULT_BANDWIDTH_HZ, MODE_FRACTION, Gains,
                                   fastest_decaying_mu)
from flexarm.engine.spatial_dynamics import (make_spatial_data, spatial_mass_matrix, spatial_rnea,
                                             spatial_tip_pose)
from flexarm.engine.spatial_model import SpatialModel, build_spatial_model
from flexarm.errors import ModelError, OptionError
from flexarm.linear.spatial_modes import (spatial_modes, spatial_stiffness_matrix,
                                          spatial_task_jacobians)
from flexarm.sim.spatial_loop import POSE_SIZE

__all__ = ["rigid_spatial_model", "spatial_static_equilibrium", "spatial_holding_torques",
           "spatial_joint_inertia", "spatial_task_inertia", "spatial_gravity_frequency",
           "default_spatial_joint_pd_gains", "spatial_mu_tip_gains",
           "spatial_mu_tip_closed_loop_growth", "spatial_mu_tip_closed_loop", "default_spatial_mu",
           "gains_task", "spatial_inverse_kinematics"]


def rigid_spatial_model(model: SpatialModel) -> SpatialModel:
    """The arm with every link rigid (no bending in either plane, no torsion): nq = n_links, its
    mass matrix the joint block of ``model``'s at q_e = 0."""
    spec = rigid_spec(model.spec)

    def rigid(link):
        return replace(link, spatial=replace(link.spatial or SpatialLink(), modes_out_of_plane=0, torsion_modes=0))

    base = None if spec.base is None else rigid(spec.base)
    return build_spatial_model(replace(spec, links=tuple(rigid(link) for link in spec.links), base=base),
                               model.geometric_stiffening, model.motor_model)


def _undeformed(model: SpatialModel, theta) -> np.ndarray:
    q = np.zeros(model.nq)
    theta = np.asarray(theta, float).ravel()
    if theta.size != model.n_links or not np.all(np.isfinite(theta)):
        raise ModelError(f"theta = {theta.tolist()!r}: expected {model.n_links} finite joint angles (rad)")
    q[: model.n_links] = theta
    return q


def spatial_static_equilibrium(model: SpatialModel, theta, data=None, tol: float = 1e-13,
                               iterations: int = 100) -> np.ndarray:
    """q (nq,) at rest at ``theta`` with the links in their static sag: the elastic rows of the
    inverse dynamics at rest, ``K q_e + g_e(theta, q_e) = 0``, solved by the fixed-point
    iteration ``q_e <- q_e - K_ee^-1 (K q_e + g_e)`` (it contracts while gravity's stiffness is
    small beside the links', as for every sane arm)."""
    data = data or make_spatial_data(model)
    n, zero = model.n_links, np.zeros(model.nq)
    q = _undeformed(model, theta)
    if model.nq == n or not np.any(model.gravity != 0.0):
        return q
    K_ee = model.K[n:, n:]
    for _ in range(iterations):
        residual = spatial_rnea(model, data, q, zero, zero)[n:]
        step = np.linalg.solve(K_ee, residual)
        q[n:] -= step
        if np.max(np.abs(step)) <= tol * max(1.0, np.max(np.abs(q[n:]))):
            return q
    raise ModelError(f"theta = {np.asarray(theta).tolist()}: the static sag did not converge "
                     f"(gravity's stiffness rivals the links')")


def spatial_holding_torques(model: SpatialModel, theta, data=None) -> tuple[np.ndarray, np.ndarray]:
    """Joint torques holding the arm at rest at theta: the flexible arm in its sag, the rigid arm."""
    data = data or make_spatial_data(model)
    n, zero = model.n_links, np.zeros(model.nq)
    flexible = spatial_rnea(model, data, spatial_static_equilibrium(model, theta, data), zero, zero)
    rigid = spatial_rnea(model, data, _undeformed(model, theta), zero, zero)
    return flexible[:n], rigid[:n]


def spatial_joint_inertia(model: SpatialModel, theta) -> np.ndarray:
    """``M_thth(theta, 0)`` (n, n), rotors included."""
    n = model.n_links
    return spatial_mass_matrix(model, make_spatial_data(model), _undeformed(model, theta))[:n, :n]


def _task(task: str) -> str:
    if task not in SPATIAL_TASKS:
        raise OptionError("task", repr(task), f"expected one of {', '.join(SPATIAL_TASKS)}")
    return task


def spatial_task_inertia(model: SpatialModel, theta, task: str = "position") -> np.ndarray:
    """``(J M_thth^-1 J^T)^+`` at (theta, 0): Khatib's operational-space inertia of the end
    effector's position (3, 3) kg, or of its pose (``task='pose'``, 6 x 6 over x, y, z in m and
    the world rotation vector in rad), J the task rows of the tip Jacobian
    (:func:`flexarm.linear.spatial_modes.spatial_task_jacobians`); a pseudo-inverse where the
    arm cannot move the tip in some direction (a planar arm's normal, the pose of a three-joint
    arm); ModelError where it cannot move the position in two (singular J)."""
    J = spatial_task_jacobians(model, _undeformed(model, theta), _task(task))[0]
    A = J @ np.linalg.solve(spatial_joint_inertia(model, theta), J.T)
    A = 0.5 * (A + A.T)
    eig = np.linalg.eigvalsh(A[:3, :3])
    if np.sum(eig > 1e-9 * eig[-1]) < min(2, model.n_links):
        raise ModelError(f"theta = {np.degrees(theta).round(6).tolist()} deg: the end-effector "
                         f"Jacobian is singular there; the task-space inertia is undefined")
    return np.linalg.pinv(A, rcond=1e-9, hermitian=True)


def spatial_gravity_frequency(model: SpatialModel, theta) -> float:
    """The undeformed arm's gravity frequency at theta (Hz): ``sqrt(max eig(-M_thth^-1 dg/dtheta))
    / 2 pi`` (:func:`flexarm.control.gains.gravity_frequency`), dg/dtheta the joint block of
    :func:`flexarm.linear.spatial_modes.spatial_stiffness_matrix` (the elastic K has none)."""
    n = model.n_links
    q = _undeformed(model, theta)
    stiffness = spatial_stiffness_matrix(model, q)[0][:n, :n]
    rate = np.linalg.eigvals(np.linalg.solve(spatial_joint_inertia(model, theta), -stiffness)).real
    return float(np.sqrt(max(rate.max(), 0.0)) / (2.0 * np.pi))


def _joint_pd(model: SpatialModel, theta, bandwidth_hz: float, zeta: float, rule: str) -> Gains:
    """``K_p = w^2 M_thth``, ``K_d = 2 zeta w M_thth`` at theta (:func:`flexarm.control.joint_pd_gains`)."""
    if not (np.isfinite(bandwidth_hz) and bandwidth_hz > 0):
        raise OptionError("bandwidth_hz", bandwidth_hz, "expected a finite bandwidth > 0 Hz")
    if not (np.isfinite(zeta) and zeta >= 0):
        raise OptionError("zeta", zeta, "expected a finite damping ratio >= 0")
    M = spatial_joint_inertia(model, theta)
    w = 2.0 * np.pi * float(bandwidth_hz)
    law = f"Kp = w^2 M_thth, Kd = 2 zeta w M_thth at theta, w = 2 pi {bandwidth_hz:.4g} Hz"
    return Gains(w * w * M, 2.0 * zeta * w * M, "joint-pd", "joint", np.asarray(theta, float),
                 float(bandwidth_hz), float(zeta), f"{rule}; {law}" if rule else law)


def default_spatial_joint_pd_gains(model: SpatialModel, theta, bandwidth_hz: float | None = None,
                                   zeta: float | None = None) -> Gains:
    """The planar rule (:func:`flexarm.control.default_joint_pd_gains`): bandwidth
    MODE_FRACTION x the first joints-locked mode at theta (at most MAX_DEFAULT_BANDWIDTH_HZ),
    raised to GRAVITY_MARGIN x the gravity frequency where needed; zeta DEFAULT_ZETA."""
    zeta = DEFAULT_ZETA if zeta is None else zeta
    if bandwidth_hz is not None:
        return _joint_pd(model, theta, bandwidth_hz, zeta, "")
    locked = spatial_modes(model, theta, "locked") if model.nq > model.n_links else np.zeros(0)
    if locked.size == 0:
        bandwidth_hz, rule = MAX_DEFAULT_BANDWIDTH_HZ, f"no flexible modes: {MAX_DEFAULT_BANDWIDTH_HZ:g} Hz"
    else:
        bandwidth_hz = min(MODE_FRACTION * locked[0], MAX_DEFAULT_BANDWIDTH_HZ)
        rule = (f"bandwidth = min({MODE_FRACTION:g} x the first joints-locked mode "
                f"{locked[0]:.4g} Hz, {MAX_DEFAULT_BANDWIDTH_HZ:g} Hz) at the gain configuration")
    falling = spatial_gravity_frequency(model, theta)
    if GRAVITY_MARGIN * falling > bandwidth_hz:
        bandwidth_hz = GRAVITY_MARGIN * falling
        rule = (f"bandwidth = {GRAVITY_MARGIN:g} x the gravity frequency {falling:.4g} Hz at the "
                f"gain configuration, above [{rule}]: a slower PD loses the arm to gravity")
    return _joint_pd(model, theta, bandwidth_hz, zeta, rule)


def spatial_mu_tip_gains(model: SpatialModel, theta_d, kp_rate: float | None = None,
                         kd_rate: float | None = None, task: str = "position") -> Gains:
    """Damaren's section 5 gains on the 3-D tip position (3 x 3) or its pose (``task='pose'``,
    6 x 6): ``K_p = k^2 M``, ``K_d = 2 k M`` (kd_rate given: ``kd_rate M``), M the task-space
    inertia at theta_d (:func:`spatial_task_inertia`); k None: Damaren's 4 rad/s, raised to
    GRAVITY_MARGIN x the rate 2 pi f_g at which the undeformed arm falls from theta_d
    (:func:`spatial_gravity_frequency`; the planar rule takes the flexible arm's rate)."""
    why = "given"
    if kp_rate is None:
        sigma = 2.0 * np.pi * spatial_gravity_frequency(model, theta_d)
        kp_rate, why = DAMAREN_RATE, f"Damaren's {DAMAREN_RATE:g} rad/s"
        if GRAVITY_MARGIN * sigma > DAMAREN_RATE:
            kp_rate = GRAVITY_MARGIN * sigma
            why = (f"{GRAVITY_MARGIN:g} x the rate {sigma:.4g} 1/s at which gravity makes the "
                   f"rigid arm fall at theta (above Damaren's {DAMAREN_RATE:g} rad/s)")
    kd_rate = 2.0 * kp_rate if kd_rate is None else kd_rate
    for name, val in (("kp_rate", kp_rate), ("kd_rate", kd_rate)):
        if not (np.isfinite(val) and val >= 0):
            raise OptionError(name, val, "expected a finite rate >= 0 rad/s")
    M = spatial_task_inertia(model, theta_d, task)
    what = "3-D tip" if task == "position" else "tip pose (x, y, z, rotation vector)"
    return Gains(kp_rate ** 2 * M, kd_rate * M, "mu-tip", "task", np.asarray(theta_d, float),
                 rule=f"Damaren section 5 on the {what}: Kp = ({kp_rate:.4g} rad/s)^2 M, "
                      f"Kd = {kd_rate:.4g} rad/s M, M = the task-space inertia at theta; "
                      f"rate: {why}")


def gains_task(Kp) -> str:
    """The mu-tip task that gains of this size act on: 'pose' for 6 x 6, else 'position'."""
    return "pose" if np.shape(Kp)[0] == POSE_SIZE else "position"


def spatial_mu_tip_closed_loop_growth(model: SpatialModel, theta, Kp, Kd, mu: float) -> float:
    """The largest real part (1/s) of the mu-tip loop's poles linearised about (theta, 0):
    ``M x'' + D x' + K_t x = -B J^T (K_p C_mu x + K_d C_mu x')``, ``C_mu = [J, mu J_e]`` (the
    tip's position, or pose for 6 x 6 gains, per joint and per elastic coordinate), K_t the
    elastic and gravity stiffness, B the joint rows
    (:func:`flexarm.control.mu_tip_closed_loop_growth`)."""
    return _largest_real_part(spatial_mu_tip_closed_loop(model, theta, Kp, Kd, mu))


def spatial_mu_tip_closed_loop(model: SpatialModel, theta, Kp, Kd, mu: float) -> np.ndarray:
    """A (2 nq, 2 nq) of the mu-tip loop linearised about (theta, 0), state (x, x')
    (:func:`spatial_mu_tip_closed_loop_growth`)."""
    return _spatial_mu_tip_loops(model, theta, Kp, Kd)(mu)


def _spatial_mu_tip_loops(model: SpatialModel, theta, Kp, Kd):
    """``loop(mu)``: :func:`spatial_mu_tip_closed_loop` for any mu, from one linearisation."""
    n, nq = model.n_links, model.nq
    q = _undeformed(model, theta)
    data = make_spatial_data(model)
    M, K = spatial_mass_matrix(model, data, q), spatial_stiffness_matrix(model, q, data)[0]
    J, J_e = spatial_task_jacobians(model, q, gains_task(Kp), data)
    Kp, Kd, Minv = np.asarray(Kp), np.asarray(Kd), np.linalg.inv(M)

    def loop(mu: float) -> np.ndarray:
        C = np.hstack([J, mu * J_e])
        feedback_p, feedback_d = np.zeros((nq, nq)), np.zeros((nq, nq))
        feedback_p[:n], feedback_d[:n] = J.T @ Kp @ C, J.T @ Kd @ C
        return np.block([[np.zeros((nq, nq)), np.eye(nq)],
                         [-Minv @ (K + feedback_p), -Minv @ (model.D + feedback_d)]])
    return loop


def _largest_real_part(A: np.ndarray) -> float:
    return float(np.max(np.linalg.eigvals(A).real))


def default_spatial_mu(model: SpatialModel, theta, Kp, Kd) -> tuple[float, str]:
    """(mu, rule): the candidate whose linearised loop decays fastest
    (:func:`flexarm.control.gains.fastest_decaying_mu`, the planar default's rule)."""
    loops = _spatial_mu_tip_loops(model, theta, Kp, Kd)    # one linearisation for every mu
    return fastest_decaying_mu(lambda mu: _largest_real_part(loops(mu)))


def spatial_inverse_kinematics(model: SpatialModel, point, theta0, tol: float = 1e-12,
                               iterations: int = 100) -> np.ndarray:
    """Joint angles (n,) at which the rigid arm's end effector is at ``point`` (3,) m: Newton's
    iteration on ``F(theta) = point`` from theta0 (so the solution branch nearest the start),
    least-squares steps ``J^+ (point - F)`` (J the (3, n) position rows of the tip Jacobian at
    q_e = 0) halved until the distance falls. ModelError where it stalls above
    ``tol`` x the reach (the point is out of reach, or a two-joint arm's surface misses it)."""
    data = make_spatial_data(model)
    goal = np.asarray(point, float).reshape(3)
    theta = np.asarray(theta0, float).copy()
    reach = float(np.sum(model.arrays.length))

    def miss(angles):
        return goal - spatial_tip_pose(model, data, _undeformed(model, angles))[0]

    error = miss(theta)
    for _ in range(iterations):
        if np.linalg.norm(error) <= tol * reach:
            return theta
        J = spatial_task_jacobians(model, _undeformed(model, theta), "position", data)[0]
        step = np.linalg.lstsq(J, error, rcond=1e-12)[0]
        for _ in range(40):
            trial = theta + step
            trial_error = miss(trial)
            if np.linalg.norm(trial_error) < np.linalg.norm(error):
                break
            step *= 0.5
        else:
            break
        theta, error = trial, trial_error
    if np.linalg.norm(error) <= tol * reach:
        return theta
    raise ModelError(f"point = {goal.tolist()} m: the rigid arm's end effector cannot reach it "
                     f"(closest {np.linalg.norm(error):.3g} m away, from theta = "
                     f"{np.degrees(theta0).round(3).tolist()} deg)")
