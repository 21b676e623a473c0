"""Time simulation of flexible arms: compiled closed loop, integrators, results.

The state is ``x = (q, v, W, D)``: coordinates, rates, the work W done by the joint torques and
the energy D dissipated by damping, so the energy audit (E(t) - E(0) = W - D) is integrated to
the same accuracy as the motion. The right-hand side ``arm_rhs`` is one compiled function: the
reference trajectory, the controller (in-loop rigid inverse dynamics and/or a feedforward table,
joint PD or mu-tip PD), prescribed joints and the forward dynamics all run in machine code
inside the compiled integrators (``integrate_arm``: Dormand-Prince; ``integrate_arm_radau``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from flexarm.jit import njit

from flexarm.engine import kinematics
from flexarm.sim import radau
from flexarm.errors import ModelError, OptionError
from flexarm.sim.dopri5 import (STAGE_C, STATUS_MAX_STEPS, STATUS_NONFINITE, STATUS_OK, _all_finite,
                          advance, begin_run, first_step, should_stop, stage_state)
from flexarm.engine.model import Model, make_data
from flexarm.sim.results import Result
from flexarm.engine.rnea import _cholesky_solve, bias_kernel, energy_kernel, forward_dynamics_kernel, \
    mass_matrix_kernel, rnea_kernel
from flexarm.sim.trajectory import JointTrajectory, evaluate_reference

__all__ = ["Controller", "simulate", "FEEDBACKS", "METHODS"]

FEEDBACKS = ("none", "joint-pd", "mu-tip")
METHODS = ("dopri5", "radau", "bdf")
MAX_OUTPUT_ROWS = 10_000_000
STATUS_SOLVER_FAILED = 9  # the SciPy path's own failure (message kept apart)


@dataclass(frozen=True)
class Controller:
    """Joint torques ``tau = tau_ff(t) + feedback``.

    feedforward : (times (k,), torques (k, n)) table, linearly interpolated (zero if None).
    inverse_dynamics : a rigid Model (``flexarm.control.rigid_model``) whose inverse dynamics
        along the reference, with gravity, is added to the torque (Damaren's ``tau_inv``),
        evaluated in the compiled loop: exact and as smooth as the reference (a sampled table
        is only piecewise linear, which costs high-order integrators steps at tight tolerance).
    feedback : 'none', 'joint-pd' (``Kp (theta_d - theta) + Kd (theta_d' - theta')`` plus the
        gravity torque of the undeformed arm when ``gravity_compensation``), or 'mu-tip'
        (Damaren 1998 eq. 39: ``-J_theta(theta, 0)^T [Kd (rho_mu' - rho_d') + Kp (rho_mu - rho_d)]``
        with ``rho_mu = mu rho + (1 - mu) F(theta, 0)``).
    Kp, Kd : (n, n) joint-space gains for 'joint-pd'; (2, 2) Cartesian gains for 'mu-tip'.
    """

    feedback: str = "none"
    Kp: np.ndarray | None = None
    Kd: np.ndarray | None = None
    mu: float = 1.0
    gravity_compensation: bool = True
    feedforward: tuple | None = None
    inverse_dynamics: Model | None = None

    def __post_init__(self):
        if self.feedback not in FEEDBACKS:
            raise OptionError("--controller", self.feedback, f"expected one of {', '.join(FEEDBACKS)}")
        rigid = self.inverse_dynamics
        if rigid is not None and not (isinstance(rigid, Model) and rigid.nq == rigid.n_links):
            raise OptionError("inverse_dynamics", type(rigid).__name__,
                              "expected a rigid Model (flexarm.control.rigid_model)")

    def kernel_args(self, n: int):
        size = 2 if self.feedback == "mu-tip" else n
        gains = [self._gain(name, gain, size) for name, gain in (("Kp", self.Kp), ("Kd", self.Kd))]
        if self.feedforward is None:
            ff_t, ff_tau = np.zeros(1), np.zeros((1, n))
        else:
            ff_t, ff_tau = self._table(n)
        rigid = self.inverse_dynamics
        if rigid is not None and rigid.n_links != n:
            raise OptionError("inverse_dynamics", f"{rigid.n_links} joints", f"expected {n}")
        # without inverse dynamics a placeholder of the same types keeps one compiled loop
        id_args = (np.zeros((0, 1), np.int64), np.zeros((0, 1)), np.zeros(0), np.zeros(2),
                   np.zeros(0)) if rigid is None else (*rigid.kernel_args, make_data(rigid).work)
        return (FEEDBACKS.index(self.feedback), gains[0], gains[1], float(self.mu),
                bool(self.gravity_compensation), ff_t, ff_tau, rigid is not None, id_args)

    @staticmethod
    def _gain(name: str, gain, size: int) -> np.ndarray:
        expected = f"expected {size} finite gains (or a {size}x{size} matrix)"
        try:
            gain = np.zeros((size, size)) if gain is None else np.asarray(gain, float)
        except (TypeError, ValueError):
            raise OptionError(f"--{name.lower()}", repr(gain), expected) from None
        if gain.ndim == 1 and gain.size == size:
            gain = np.diag(gain)
        if gain.shape != (size, size) or not np.all(np.isfinite(gain)):
            raise OptionError(f"--{name.lower()}", gain.tolist(), expected)
        return gain

    def _table(self, n: int):
        expected = f"expected (times (k,), torques (k, {n})) with finite values, times increasing"
        try:
            times = np.asarray(self.feedforward[0], float).reshape(-1)
            torques = np.asarray(self.feedforward[1], float).reshape(times.size, n)
        except (TypeError, ValueError, IndexError):
            raise OptionError("feedforward", "table", expected) from None
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(torques))
                and np.all(np.diff(times) > 0)):
            raise OptionError("feedforward", "table", expected)
        return times, torques


# ---------------------------------------------------------------------------------------------
# compiled pieces
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def _interp_row(times, table, t, j):
    """Linear interpolation of column j of ``table`` at t (held constant outside the table)."""
    k = times.size
    if k == 1 or t <= times[0]:
        return table[0, j]
    if t >= times[k - 1]:
        return table[k - 1, j]
    i = np.searchsorted(times, t) - 1
    u = (t - times[i]) / (times[i + 1] - times[i])
    return (1.0 - u) * table[i, j] + u * table[i + 1, j]


@njit(cache=True)
def _link_tips(ilink, flink, modal, q, v, deflected, out):
    """Every link tip's position and velocity, out[i] = (x, y, x', y') (the last row is the end
    effector); rigid kinematics (q_e = 0) if not deflected."""
    nl = ilink.shape[0]
    px = 0.0; py = 0.0; vx = 0.0; vy = 0.0
    phi = 0.0; rate = 0.0
    for i in range(nl):
        n = ilink[i, 0] if deflected else 0
        qo = ilink[i, 1]
        mo = ilink[i, 2]
        phi += q[i]
        rate += v[i]
        dx = flink[i, 0]; dy = 0.0; ddx = 0.0; ddy = 0.0
        alpha = 0.0; alpha_rate = 0.0
        o_tip = mo + 2 * n
        o_slope = mo + 3 * n
        o_st = mo + 5 * n + 2 * n * n
        for j in range(n):
            dy += modal[o_tip + j] * q[qo + j]
            ddy += modal[o_tip + j] * v[qo + j]
            alpha += modal[o_slope + j] * q[qo + j]
            alpha_rate += modal[o_slope + j] * v[qo + j]
            for k in range(n):
                s = modal[o_st + j * n + k]
                dx -= 0.5 * s * q[qo + j] * q[qo + k]
                ddx -= s * q[qo + j] * v[qo + k]
        c = np.cos(phi); s_ = np.sin(phi)
        rx = c * dx - s_ * dy
        ry = s_ * dx + c * dy
        px += rx; py += ry
        vx += -rate * ry + c * ddx - s_ * ddy
        vy += rate * rx + s_ * ddx + c * ddy
        phi += alpha
        rate += alpha_rate
        out[i, 0] = px; out[i, 1] = py; out[i, 2] = vx; out[i, 3] = vy


@njit(cache=True)
def _rigid_jacobian(flink, theta, J):
    """J_theta(theta, 0) (2, n) of the rigid planar chain."""
    n = theta.size
    phi = 0.0
    for j in range(n):
        J[0, j] = 0.0; J[1, j] = 0.0
    for i in range(n):
        phi += theta[i]
        lx = -flink[i, 0] * np.sin(phi)
        ly = flink[i, 0] * np.cos(phi)
        for j in range(i + 1):
            J[0, j] += lx
            J[1, j] += ly


@njit(cache=True)
def controller_torque(t, q, v, kargs, work, ctrl, traj, scratch, tau):
    """The joint torques (n,) of the controller at time t and state (q, v), written into tau."""
    ilink, flink, modal, glob = kargs
    code, Kp, Kd, mu, gcomp, ff_t, ff_tau, with_id, id_args = ctrl
    n = ilink.shape[0]
    ref_th, ref_rate, ref_acc, qs, zeros, gen, tips, J = scratch
    evaluate_reference(*traj, t, ref_th, ref_rate, ref_acc)
    for j in range(n):
        tau[j] = _interp_row(ff_t, ff_tau, t, j)
    if with_id:
        # rigid inverse dynamics along the reference (Damaren's tau_inv)
        r_ilink, r_flink, r_modal, r_glob, r_work = id_args
        rnea_kernel(r_ilink, r_flink, r_modal, r_glob, r_work, ref_th, ref_rate, ref_acc, True,
                    gen)
        for j in range(n):
            tau[j] += gen[j]
    if code == 1:
        for j in range(n):
            for k in range(n):
                tau[j] += Kp[j, k] * (ref_th[k] - q[k]) + Kd[j, k] * (ref_rate[k] - v[k])
        if gcomp and (glob[0] != 0.0 or glob[1] != 0.0):
            # gravity torque of the undeformed arm at the measured joint angles
            for i in range(qs.size):
                qs[i] = q[i] if i < n else 0.0
            rnea_kernel(ilink, flink, modal, glob, work, qs, zeros, zeros, True, gen)
            for j in range(n):
                tau[j] += gen[j]
    elif code == 2:
        # Damaren eq. 39: mu-tip from joint angles and the end-point measurement
        _link_tips(ilink, flink, modal, q, v, True, tips[0])
        _link_tips(ilink, flink, modal, q, v, False, tips[1])
        _link_tips(ilink, flink, modal, ref_th, ref_rate, False, tips[2])
        _rigid_jacobian(flink, q[:n], J)
        e = n - 1
        for r in range(2):
            # tips[3, 0] = (position error, rate error) of the mu-tip against the rigid reference
            rho_mu = mu * tips[0, e, r] + (1.0 - mu) * tips[1, e, r]
            rate_mu = mu * tips[0, e, 2 + r] + (1.0 - mu) * tips[1, e, 2 + r]
            tips[3, 0, r] = rho_mu - tips[2, e, r]
            tips[3, 0, 2 + r] = rate_mu - tips[2, e, 2 + r]
        for j in range(n):
            for r in range(2):
                force = 0.0
                for c in range(2):
                    force += Kd[r, c] * tips[3, 0, 2 + c] + Kp[r, c] * tips[3, 0, c]
                tau[j] -= J[r, j] * force


@njit(cache=True)
def _prescribed_accelerations(kargs, work, q, v, tau, prescribed, ref_acc, reduced, out):
    """Accelerations with the joints where prescribed[j] is set driven along ref_acc[j]; the
    torque those joints need is written into tau[j]. Returns 0 or a Cholesky failure code."""
    ilink, flink, modal, glob = kargs
    nq = q.size
    M = reduced[: nq * nq].reshape(nq, nq)
    mass_matrix_kernel(ilink, flink, modal, glob, work, q, M)
    bias_kernel(ilink, flink, modal, glob, work, q, v, out)
    free = reduced[nq * nq: nq * nq + nq]
    rhs = reduced[nq * nq + nq: nq * nq + 2 * nq]
    nf = 0
    for i in range(nq):
        driven = i < prescribed.size and prescribed[i]
        if not driven:
            free[nf] = i
            nf += 1
    A = reduced[nq * nq + 2 * nq:]
    for a in range(nf):
        i = int(free[a])
        total = -out[i] + (tau[i] if i < tau.size else 0.0)
        for j in range(prescribed.size):
            if prescribed[j]:
                total -= M[i, j] * ref_acc[j]
        rhs[a] = total
        for b in range(nf):
            A[a * nf + b] = M[i, int(free[b])]
    status = _cholesky_solve(A, nf, rhs)
    bias = out.copy()
    for j in range(prescribed.size):
        if prescribed[j]:
            out[j] = ref_acc[j]
    for a in range(nf):
        out[int(free[a])] = rhs[a]
    for j in range(prescribed.size):
        if prescribed[j]:
            total = bias[j]
            for k in range(nq):
                total += M[j, k] * out[k]
            tau[j] = total
    return status


@njit(cache=True)
def arm_rhs(t, x, args, xdot):
    """x' for x = (q, v, W, D): the compiled closed loop (see the module docstring)."""
    kargs, work, ctrl, traj, prescribed, any_prescribed, scratch, tau, reduced, acc = args
    modal = kargs[2]
    ilink = kargs[0]
    nq = (x.size - 2) // 2
    q = x[:nq]
    v = x[nq: 2 * nq]
    controller_torque(t, q, v, kargs, work, ctrl, traj, scratch, tau)
    if any_prescribed:
        status = _prescribed_accelerations(kargs, work, q, v, tau, prescribed, scratch[2], reduced,
                                           acc)
    else:
        status = forward_dynamics_kernel(kargs[0], kargs[1], kargs[2], kargs[3], work, q, v, tau,
                                         acc)
    if status != 0:
        for i in range(x.size):
            xdot[i] = np.nan
        return
    power = 0.0
    for j in range(tau.size):
        power += tau[j] * v[j]
    dissipation = 0.0
    for i in range(ilink.shape[0]):
        n = ilink[i, 0]
        qo = ilink[i, 1]
        o_damp = ilink[i, 2] + 4 * n
        for j in range(n):
            dissipation += modal[o_damp + j] * v[qo + j] ** 2
    for i in range(nq):
        xdot[i] = v[i]
        xdot[nq + i] = acc[i]
    xdot[2 * nq] = power
    xdot[2 * nq + 1] = dissipation


@njit(cache=True)
def _torques_along(t_out, x_out, args, torques):
    """Re-evaluate the controller (and prescribed-joint torques) at every output row."""
    kargs, work, ctrl, traj, prescribed, any_prescribed, scratch, tau, reduced, acc = args
    nq = (x_out.shape[1] - 2) // 2
    for k in range(t_out.size):
        q = x_out[k, :nq]
        v = x_out[k, nq: 2 * nq]
        controller_torque(t_out[k], q, v, kargs, work, ctrl, traj, scratch, tau)
        if any_prescribed:
            _prescribed_accelerations(kargs, work, q, v, tau, prescribed, scratch[2], reduced, acc)
        torques[k, :] = tau


@njit(cache=True)
def integrate_arm(args, x0, t_out, rtol, atol, max_steps, x_out, carry):
    """:func:`flexarm.sim.dopri5.dopri5` for ``arm_rhs`` (its driver loop, repeated here for a
    named rhs so that Numba caches the whole run on disk). Same arguments and returns, and
    ``carry`` (:func:`integrator_carry`): the step proposed at the end of the previous segment,
    so that a restart where nothing jumps does not start again from a tiny step."""
    k = np.empty((7, x0.size))
    x, stage, counters, t, t_end = begin_run(x0, t_out, x_out)
    arm_rhs(t, x, args, k[0])
    if not _all_finite(k[0]):
        return STATUS_NONFINITE, 1, 0, 0, t
    h = carry[0] if carry[0] > 0.0 else first_step(k[0], x, rtol, atol, t_end - t, np.inf)
    status = STATUS_OK
    while t < t_end and status == STATUS_OK:
        status = should_stop(h, t, counters, max_steps)
        if status != STATUS_OK:
            break
        unclipped, h = h, min(h, t_end - t)
        for s in range(1, 7):
            stage_state(k, x, h, s, stage)
            arm_rhs(t + STAGE_C[s] * h, stage, args, k[s])
        taken = h
        status, t, h = advance(k, x, stage, h, t, t_out, x_out, counters, rtol, atol, np.inf)
        # a final step clipped to the end whose error asked for no smaller step hands on the
        # step it was clipped from, if larger
        carry[0] = max(h, unclipped) if t >= t_end and unclipped > taken and h >= taken else h
    return status, counters[0], counters[1], counters[2], t


@njit(cache=True)
def rhs_jacobian(t, x, args, f0, jac):
    """Forward-difference Jacobian d(arm_rhs)/dx (nx, nx) at (t, x), given f0 = arm_rhs(t, x).

    The last two columns (the work and dissipation integrals, which nothing depends on) are
    zero without an evaluation."""
    nx = x.size
    probe = x.copy()
    column = np.empty(nx)
    for j in range(nx - 2):
        step = 1.5e-8 * max(1.0, abs(x[j]))
        probe[j] = x[j] + step
        arm_rhs(t, probe, args, column)
        for i in range(nx):
            jac[i, j] = (column[i] - f0[i]) / step
        probe[j] = x[j]
    for i in range(nx):
        jac[i, nx - 2] = 0.0
        jac[i, nx - 1] = 0.0


@njit(cache=True)
def integrate_arm_radau(args, x0, t_out, rtol, atol, max_steps, x_out, ws):
    """:func:`flexarm.sim.radau.radau5` for ``arm_rhs`` and ``rhs_jacobian`` (its driver loop,
    repeated here so that Numba caches it). Same arguments and returns as integrate_arm; the
    carry ``ws`` is the Radau workspace, whose step, Jacobian and last collocation polynomial
    go on into the next segment."""
    x, stage, counters, t, t_end = begin_run(x0, t_out, x_out)
    f0, stage_f = ws[radau.F0], ws[radau.F]
    arm_rhs(t, x, args, f0)
    if not _all_finite(f0):
        return STATUS_NONFINITE, 1, 0, 0, t
    h, need_jacobian = radau.radau_resume(ws)
    if h <= 0.0:
        h = first_step(f0, x, rtol, atol, t_end - t, np.inf)
    tolerance = radau.newton_tolerance(rtol)
    status = STATUS_OK
    while t < t_end and status == STATUS_OK:
        status = should_stop(h, t, counters, max_steps)
        if status != STATUS_OK:
            break
        h = radau.radau_clip_step(ws, h, t_end - t)
        if need_jacobian:
            rhs_jacobian(t, x, args, f0, ws[radau.JAC])
        radau.radau_begin_step(ws, x, h, rtol, atol, need_jacobian)
        newton = radau.NEWTON_CONTINUE
        while newton == radau.NEWTON_CONTINUE:
            for s in range(3):
                radau.radau_stage(ws, x, s, stage)
                arm_rhs(t + radau.NODES[s] * h, stage, args, stage_f[s])
            newton = radau.radau_newton(ws, h, tolerance)
        error = np.inf
        if newton == radau.NEWTON_CONVERGED:
            error = radau.radau_error(ws, x, h, rtol, atol)
            if error > 1.0 and (counters[1] == 0 or ws[radau.INTS][radau.REJECTED]):
                radau.radau_error_probe(ws, x, stage)
                arm_rhs(t, stage, args, stage_f[0])
                error = radau.radau_refine_error(ws, x, stage_f[0], h, rtol, atol)
        status, t, h, need_jacobian, accepted = radau.radau_advance(
            ws, newton, error, x, h, t, t_out, x_out, counters, np.inf)
        if accepted and status == STATUS_OK:
            arm_rhs(t, x, args, f0)
            if not _all_finite(f0):
                status = STATUS_NONFINITE
    return status, counters[0], counters[1], counters[2], t


COMPILED = {"dopri5": integrate_arm, "radau": integrate_arm_radau}


def integrator_carry(method: str, nx: int):
    """What one segment's integrator hands the next: the proposed step (dopri5, and a placeholder
    for SciPy's bdf) or the whole Radau workspace."""
    return radau.radau_workspace(nx) if method == "radau" else np.zeros(1)


# ---------------------------------------------------------------------------------------------
# the Python driver
# ---------------------------------------------------------------------------------------------
def _rhs_args(model: Model, controller: Controller, trajectory: JointTrajectory, prescribed):
    n, nq = model.n_links, model.nq
    data = make_data(model)
    mask = np.zeros(n, dtype=np.bool_)
    if prescribed is not None:
        mask[list(prescribed)] = True
    scratch = (np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(nq), np.zeros(nq), np.zeros(nq),
               np.zeros((4, n, 4)), np.zeros((2, n)))
    reduced = np.zeros(2 * nq * nq + 2 * nq)
    return (model.kernel_args, data.work, controller.kernel_args(n), trajectory.kernel_args(),
            mask, bool(mask.any()), scratch, np.zeros(n), reduced, np.zeros(nq))


def _segments(t_out, breakpoints):
    """Split the output grid at breakpoints (each segment restarts the integrator there).

    Cuts closer than 1e-12 (relative) to one another or to the ends are merged, so no segment is
    a rounding error long. Yields (grid, keep): the segment's integration grid (its start, the
    output times inside, its end) and a mask of the grid points after the start that are
    output times."""
    t0, t1 = t_out[0], t_out[-1]
    cuts = []
    for b in sorted(breakpoints):
        close = 1e-12 * max(1.0, abs(b))
        if t0 + close < b < t1 - close and (not cuts or b - cuts[-1] > close):
            cuts.append(b)
    edges = [t0, *cuts, t1]
    for start, stop in zip(edges, edges[1:]):
        inside = t_out[np.searchsorted(t_out, start, "right"): np.searchsorted(t_out, stop, "right")]
        ends_on_output = inside.size > 0 and inside[-1] == stop
        grid = np.concatenate(([start], inside) if ends_on_output else ([start], inside, [stop]))
        keep = np.ones(grid.size - 1, dtype=np.bool_)
        keep[-1] = ends_on_output
        yield grid, keep


def simulate(model: Model, trajectory: JointTrajectory | None = None,
             controller: Controller | None = None, t_end: float = 1.0, dt_out: float = 1e-3,
             q0=None, v0=None, rtol: float = 1e-9, atol: float = 1e-12, prescribed=None,
             max_steps: int = 10_000_000, progress=None, method: str = "dopri5",
             callback=None, control_rate: float = 1000.0) -> Result:
    """Simulate the arm from (q0, v0) to ``t_end`` and sample the run every ``dt_out`` seconds.

    Parameters
    ----------
    model : the arm (``build_model``)
    trajectory : joint reference for the controller and for prescribed joints (hold q0 if None)
    controller : torques; default: no torque
    q0, v0 : (nq,) initial state; default: the file's ``initial_theta`` (or zero), at rest
    rtol, atol : integrator tolerances (per step, RMS norm; atol applies to every state entry)
    prescribed : joint indices (0-based) driven exactly along the trajectory (e.g. the spin-up
        beam); the torque they need is reported in ``Result.tau``
    progress : optional callable ``progress(fraction)`` called between segments
    method : 'dopri5' (compiled explicit Dormand-Prince 5(4), the default), 'radau' (compiled
        implicit Radau IIA of order 5, :mod:`flexarm.sim.radau`, for stiff arms: many modes, stiff
        feedback) or 'bdf' (SciPy's solve_ivp, driven from Python per step with the compiled
        right-hand side and finite-difference Jacobian)
    callback : optional Python controller ``callback(t, q, v) -> tau (n,)`` run at
        ``control_rate`` Hz with zero-order hold (a digital controller); its torque adds to the
        controller's (the integrator restarts at every control tick); ``Result.tau`` at a
        tick shows the torque held before it

    Returns
    -------
    Result with status 'ok' or a message naming the time and what diverged (the rows up to
    that time are kept).
    """
    n, nq = model.n_links, model.nq
    if not (np.isfinite(t_end) and t_end > 0):
        raise OptionError("--t-end", t_end, "expected a finite end time > 0 s")
    if not (np.isfinite(dt_out) and 0 < dt_out <= t_end):
        raise OptionError("--dt", dt_out, f"expected an output step in (0, {t_end}] s")
    for name, tol in (("--rtol", rtol), ("--atol", atol)):
        if not (np.isfinite(tol) and 0 < tol < 1):
            raise OptionError(name, tol, "expected a tolerance in (0, 1)")
    if method not in METHODS:
        raise OptionError("--method", method, f"expected one of {', '.join(METHODS)}")
    if t_end / dt_out > MAX_OUTPUT_ROWS:
        raise OptionError("--dt", dt_out, f"expected at most {MAX_OUTPUT_ROWS:.0e} output rows "
                                          f"(t_end / dt = {t_end / dt_out:.3g}); raise the step")
    q0 = _initial_q(model, q0)
    v0 = _initial_vector(model, v0, "v0")
    controller = controller or Controller()
    if callback is not None:
        if not (np.isfinite(control_rate) and control_rate > 0):
            raise OptionError("control_rate", control_rate, "expected a rate > 0 Hz")
        if controller.feedforward is not None:
            raise OptionError("callback", "with a feedforward table",
                              "expected one of them: the callback's torque is held in the table")
        controller = replace(controller, feedforward=(np.zeros(1), np.zeros((1, n))))
    trajectory = trajectory or JointTrajectory("hold", q0[:n], q0[:n], 1.0)
    _check_trajectory(trajectory, n)
    prescribed = _check_prescribed(prescribed, n)
    args = _rhs_args(model, controller, trajectory, prescribed)
    t_out = np.arange(0.0, t_end + 0.5 * dt_out, dt_out)
    t_out[-1] = min(t_out[-1], t_end)
    if t_out[-1] < t_end:   # t_end is not a multiple of dt_out: the run still ends at t_end
        t_out = np.append(t_out, t_end)
    x = np.concatenate([q0, v0, [0.0, 0.0]])
    if not np.all(np.isfinite(x)):
        raise ModelError("initial state: expected finite q0 and v0")
    rows, torques, steps, status, reached = [x[None, :]], [], 0, STATUS_OK, 0.0
    jit_s = _warm_up(COMPILED.get(method, integrate_arm), method, args, x, rtol, atol)
    carry = integrator_carry(method, x.size)
    started = time.perf_counter()
    # restart points: where the reference jumps, the control ticks, and 40 chunks to report
    # progress between (always there, so that a run does not depend on who watches it)
    chunks = tuple(np.linspace(0.0, t_end, 41)[1:-1])
    ticks = _control_ticks(t_end, control_rate) if callback is not None else ()
    next_tick = 0
    failures: list = []
    integrate = COMPILED.get(method) or _bdf_integrator(failures)
    for grid, keep in _segments(t_out, trajectory.breakpoints + chunks + ticks):
        if callback is not None and (next_tick == 0 or (
                next_tick <= len(ticks) and abs(grid[0] - ticks[next_tick - 1]) <= 1e-9)):
            _hold_callback_torque(callback, grid[0], x, model, args)   # at t = 0 and each tick
            next_tick += 1
        if callback is not None and not torques:  # at t = 0, under the callback's first output
            torques.append(_torques(grid[:1], x[None, :], args, n))
        x_seg = np.empty((grid.size, x.size))
        status, written, accepted, rejected, reached = integrate(
            args, x, grid, rtol, atol, max_steps - steps, x_seg, carry)
        steps += accepted + rejected
        kept = keep[: written - 1]
        rows.append(x_seg[1:written][kept])
        if callback is not None:  # torques now, while the held value is this segment's
            torques.append(_torques(grid[1:written][kept], rows[-1], args, n))
        if status != STATUS_OK:
            break
        x = x_seg[written - 1]
        if progress is not None:
            progress(grid[-1] / t_end)
    wall = time.perf_counter() - started
    x_all = np.concatenate(rows)
    t_all = t_out[: x_all.shape[0]]
    if callback is None:
        torques = [_torques(t_all, x_all, args, n)]
    message = _status_message(model, status, reached, x_all, failures, method)
    result = _result(model, t_all, x_all, np.concatenate(torques), message)
    # steps: accepted + rejected steps; for bdf, SciPy's right-hand-side evaluations
    result.meta.update(steps=int(steps), wall_s=wall, jit_s=jit_s, rtol=rtol, atol=atol,
                       t_end=float(t_end), method=method, controller=controller.feedback,
                       trajectory=trajectory.profile,
                       move_end_s=float(max(trajectory.breakpoints, default=0.0)))
    return result


def _bdf_integrator(failures: list):
    """An integrate_arm look-alike over scipy.integrate.solve_ivp's BDF.

    Its step count is SciPy's number of right-hand-side evaluations (SciPy reports no step
    count), and the budget ``max_steps`` is not enforced; a solver failure's message is appended
    to ``failures``."""
    from scipy.integrate import solve_ivp

    def integrate(args, x0, grid, rtol, atol, max_steps, x_out, carry):
        f0 = np.empty(x0.size)
        jac = np.empty((x0.size, x0.size))

        def fun(t, x):
            out = np.empty(x.size)
            arm_rhs(t, x, args, out)
            return out

        def jacobian(t, x):
            arm_rhs(t, x, args, f0)
            rhs_jacobian(t, x, args, f0, jac)
            return jac

        solution = solve_ivp(fun, (grid[0], grid[-1]), x0, method="BDF", t_eval=grid, rtol=rtol,
                             atol=atol, jac=jacobian)
        written = solution.y.shape[1]
        x_out[:written] = solution.y.T
        finite = np.all(np.isfinite(x_out[:written]), axis=1)
        if not finite.all():
            written = int(np.argmin(finite))
        reached = float(grid[max(written, 1) - 1])
        if solution.status == 0 and written == grid.size:
            return STATUS_OK, written, int(solution.nfev), 0, reached
        failures.append(solution.message if finite.all() else "the state became non-finite")
        return STATUS_SOLVER_FAILED, max(written, 1), int(solution.nfev), 0, reached

    return integrate


def _control_ticks(t_end: float, control_rate: float) -> tuple:
    count = int(np.floor(t_end * control_rate + 1e-9))
    return tuple(np.arange(1, count + 1) / control_rate)


def _hold_callback_torque(callback, t: float, x: np.ndarray, model: Model, args) -> None:
    """Call the user's controller at a tick and hold its torque in the feedforward table."""
    nq, n = model.nq, model.n_links
    tau = np.asarray(callback(float(t), x[:nq].copy(), x[nq: 2 * nq].copy()), dtype=float)
    if tau.shape != (n,) or not np.all(np.isfinite(tau)):
        raise ModelError(f"controller callback at t = {t:.6g} s returned {tau.tolist()!r}: "
                         f"expected {n} finite joint torques")
    hold = args[2][6]          # the controller's feedforward torque table (1, n)
    hold[0, :] = tau


def _warm_up(integrate, method, args, x0, rtol, atol) -> float:
    """Compile (or load from the disk cache) the integrator with one step; returns its seconds,
    so that ``wall_s`` measures the run alone."""
    started = time.perf_counter()
    integrate(args, x0.copy(), np.array([0.0, 1e-9]), rtol, atol, 1, np.empty((2, x0.size)),
              integrator_carry(method, x0.size))
    _torques(np.zeros(1), x0[None, :], args, args[7].size)
    return time.perf_counter() - started


def _initial_vector(model: Model, value, name: str) -> np.ndarray:
    if value is None:
        return np.zeros(model.nq)
    try:
        out = np.asarray(value, float).reshape(-1)
    except (TypeError, ValueError):
        raise OptionError(name, repr(value), f"expected {model.nq} numbers") from None
    if out.size != model.nq:
        raise OptionError(name, f"{out.size} values", f"expected {model.nq} (one per coordinate)")
    return out


def _initial_q(model: Model, q0) -> np.ndarray:
    if q0 is not None:
        return _initial_vector(model, q0, "q0")
    q = np.zeros(model.nq)
    if model.spec.initial_theta is not None:
        q[: model.n_links] = model.spec.initial_theta
    return q


def _check_trajectory(trajectory: JointTrajectory, n: int) -> None:
    """The compiled loop writes one reference per joint: the sizes must agree."""
    sizes = {trajectory.theta0.size, trajectory.theta1.size}
    for table in (trajectory.values, trajectory.rates, trajectory.accels):
        if table is not None:
            sizes.add(np.shape(table)[1] if np.ndim(table) == 2 else -1)
    if sizes != {n}:
        raise OptionError("trajectory", f"{trajectory.theta0.size} joints",
                          f"expected {n} (one reference per joint of the arm)")


def _check_prescribed(prescribed, n: int):
    if prescribed is None:
        return None
    joints = list(prescribed)
    if not all(isinstance(j, (int, np.integer)) and not isinstance(j, bool) and 0 <= j < n
               for j in joints):
        raise OptionError("prescribed", joints, f"expected joint indices 0..{n - 1}")
    return joints


def _status_message(model: Model, status: int, reached: float, x_all: np.ndarray,
                    failures: list, method: str) -> str:
    if status == STATUS_OK:
        return "ok"
    if status == STATUS_SOLVER_FAILED:
        return f"stopped at t = {reached:.6g} s: the implicit solver failed: {failures[-1]}"
    if status == STATUS_MAX_STEPS:
        advice = "the arm may be too stiff for the explicit integrator: try --method radau, " \
            "loosen --rtol or use fewer modes" if method == "dopri5" else \
            "loosen --rtol or use fewer modes"
        return f"stopped at t = {reached:.6g} s: step budget spent ({advice})"
    last = x_all[-1]
    nq = model.nq
    worst = int(np.argmax(np.abs(last[:nq] / (1.0 + np.abs(x_all[0, :nq])))))
    what = "the state became non-finite" if status == STATUS_NONFINITE else "the step size collapsed"
    return (f"stopped at t = {reached:.6g} s: {what}; the largest coordinate was "
            f"{model.q_names[worst]} = {last[worst]:.4g}")


@njit(cache=True)
def _along_the_run(kargs, x, energies, tips, rigid):
    """Energies (nt, 3) and deflected / rigid link tips (nt, n, 4) at every output row."""
    ilink, flink, modal, glob = kargs
    nq = (x.shape[1] - 2) // 2
    for k in range(x.shape[0]):
        q = x[k, :nq]
        v = x[k, nq: 2 * nq]
        energy_kernel(ilink, flink, modal, glob, q, v, energies[k])
        _link_tips(ilink, flink, modal, q, v, True, tips[k])
        _link_tips(ilink, flink, modal, q, v, False, rigid[k])


def _torques(t, x, args, n) -> np.ndarray:
    out = np.zeros((t.size, n))
    _torques_along(t, x, args, out)
    return out


def _result(model: Model, t, x, torques, status: str) -> Result:
    n, nq = model.n_links, model.nq
    q, v = x[:, :nq], x[:, nq: 2 * nq]
    energies, tips, rigid = np.zeros((t.size, 3)), np.zeros((t.size, n, 4)), np.zeros((t.size, n, 4))
    _along_the_run(model.kernel_args, x, energies, tips, rigid)
    y_max = kinematics.section_y_max(model)
    y_max = np.where(np.isfinite(y_max), y_max, 0.0)
    curvatures = np.zeros((t.size, n))
    for i, basis in enumerate(model.bases):
        if basis.n:
            curvatures[:, i] = q[:, model.elastic_slice(i)] @ basis.shapes([0.0], 2)[:, 0]
    return Result(t=t, q=q, v=v, tau=torques, work=x[:, 2 * nq], dissipated=x[:, 2 * nq + 1],
                  kinetic=energies[:, 0], elastic=energies[:, 1], gravitational=energies[:, 2],
                  tip_xy=tips[:, :, :2].copy(), tip_rigid_xy=rigid[:, :, :2].copy(),
                  root_strain=curvatures * y_max, root_curvature=curvatures, q_names=list(model.q_names),
                  status=status, meta={"arm": model.spec.name})
