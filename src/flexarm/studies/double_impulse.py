"""Morris & Madani's double impulse (Figs. 5, 7) on flexarm's nonlinear engine: one link with
the rest of the arm lumped at its tip, hit by two joint-torque impulses (moved here from
examples/morris_double_impulse.py). The paper's own per-link state-space version is
:func:`flexarm.studies.morris.double_impulse_sets`."""

from __future__ import annotations

import numpy as np

from flexarm.engine.dynamics import mass_matrix
from flexarm.engine.model import make_data
from flexarm.sim.simulate import simulate
from flexarm.arm.spec import ArmSpec, Link, TipBody

__all__ = ["morris_link", "modal_amplitude", "transverse_deflection", "double_impulse"]


def morris_link(zeta: float = 0.01, modes: int = 3, which: int = 1) -> ArmSpec:
    """Morris & Madani's link 1 with the rest of their arm lumped at its tip (Fig. 5), or link 2
    with its 0.2 kg end-tip load (Fig. 7); see the module docstring."""
    tip = 0.8 if which == 1 else 0.2
    link = Link(length=0.976, EI=11.5, mass=0.4, modes=modes, mode_kind="clamped-free",
                damping_ratio=zeta, tip=TipBody(mass=tip))
    what = "rest of the arm as a 0.8 kg tip mass" if which == 1 else "0.2 kg end-tip load"
    return ArmSpec(links=(link,), name=f"Morris & Madani link {which} ({what})")


def _kick(model, data, q, v, impulse):
    """The state just after a joint-torque impulse: v + M(q)^-1 [impulse; 0]."""
    rhs = np.zeros(model.nq)
    rhs[0] = impulse
    return v + np.linalg.solve(mass_matrix(model, data, q), rhs)


def modal_amplitude(model, data, q, v, vector, omega, zeta):
    """Amplitude of one vibration mode in the state (q, v): with the M-orthonormal mode vector
    q_a, eta = q_a^T M q, eta' = q_a^T M v and A = sqrt(eta^2 + ((eta' + zeta w eta) / w_d)^2)
    (the rigid-body mode is M-orthogonal to q_a, so the joint's drift does not enter)."""
    M = mass_matrix(model, data, q)
    eta, rate = vector @ M @ q, vector @ M @ v
    wd = omega * np.sqrt(1.0 - zeta ** 2)
    return float(np.hypot(eta, (rate + zeta * omega * eta) / wd))


def transverse_deflection(result) -> np.ndarray:
    """Signed tip deflection of the (single) link normal to its rigid direction, (nt,) m."""
    d = result.tip_xy[:, 0, :] - result.tip_rigid_xy[:, 0, :]
    th = result.theta[:, 0]
    return -np.sin(th) * d[:, 0] + np.cos(th) * d[:, 1]


def double_impulse(model, delay: float, impulse: float, window: float, mode, dt: float = 1e-3,
                   amplitudes=(1.0, 1.0)):
    """Impulses ``a1 P`` at t = 0 and ``a2 P`` at ``delay`` on joint 1 of a link at rest.

    Returns ``(t, w, rms, A1)``: the tip deflection history w(t) up to ``window`` s after the
    second impulse, its RMS over that window (Morris's observable; all modes), and the
    amplitude of the first mode just after the second impulse (``mode = (vector, omega, zeta)``).
    """
    data = make_data(model)
    q = np.zeros(model.nq)
    v = np.zeros(model.nq)
    ts, ws = [], []
    if delay > 0:
        v = _kick(model, data, q, v, amplitudes[0] * impulse)
        # an output step that divides the delay exactly (simulate's last sample is the last
        # multiple of dt_out, so the run must end on one)
        step = delay / max(1, int(np.ceil(delay / dt - 1e-9)))
        first = simulate(model, t_end=delay, dt_out=step, q0=q, v0=v, rtol=1e-10, atol=1e-13)
        assert abs(first.t[-1] - delay) <= 1e-12 * max(1.0, delay), (first.t[-1], delay)
        q, v = first.q[-1].copy(), first.v[-1].copy()
        ts.append(first.t[:-1])
        ws.append(transverse_deflection(first)[:-1])
        v = _kick(model, data, q, v, amplitudes[1] * impulse)
    else:
        v = _kick(model, data, q, v, (amplitudes[0] + amplitudes[1]) * impulse)
    a1 = modal_amplitude(model, data, q, v, *mode)
    second = simulate(model, t_end=window, dt_out=dt, q0=q, v0=v, rtol=1e-10, atol=1e-13)
    ts.append(second.t + delay)
    w = transverse_deflection(second)
    ws.append(w)
    rms = float(np.sqrt(np.mean(w ** 2)))
    return np.concatenate(ts), np.concatenate(ws), rms, a1
