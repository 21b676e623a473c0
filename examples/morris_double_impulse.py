"""Morris & Madani (1995) Figs. 5 and 7: cancelling a link's vibration with a second torque impulse.

    .venv/bin/python examples/morris_double_impulse.py [OUT_FOLDER] [--impulse 0.01] [--zeta 0.01]

Morris and Madani apply "a set of input torques (numbered 1 to 11) consisting of two consecutive
impulses" to the actuator of one flexible link and find that "the forced vibration can be stopped
by applying an impulse in the same direction as the initial impulse but after a delay determined
by the frequency of the forced vibration, i.e. the second impulse should be generated during the
second half-period of the first oscillation, or any consecutive second half-period". This is the
two-impulse zero-vibration (ZV) shaper: equal impulses cancel an undamped mode exactly when the
second comes half a period after the first.

Here one flexible link (Morris & Madani's link 1: l = 0.976 m, EI = 11.5 N m^2, m = 0.4 kg, three
clamped-free modes, carrying the rest of their arm as a 0.8 kg tip mass: the 0.2 kg actuator of
joint 2, the 0.4 kg link 2 and the 0.2 kg end-tip load; ``--link 2``: link 2 with its 0.2 kg
end-tip load, Fig. 7; horizontal plane, modal damping zeta) is
hit by two equal joint-torque impulses P (exact impulses: the joint rate jumps by M^-1 [P; 0]) a
delay d apart, with the nonlinear engine. For each of 11 delays (Morris's torques 1-11,
0.1 to 1.1 damped periods) it prints the amplitude of the first mode just after the second
impulse (from the M-orthonormal free-joint mode vector of flexarm.linear.modes) and the RMS tip
deflection over three periods after it (Morris's observable, which also holds the higher modes the
impulses excite), both relative to a single impulse 2P; then it minimises the first-mode residual
and prints the cancelling delay next to half the damped period (and the next one, near 3 Td/2).
Measured (zeta = 0.01): 0.05501 s against Td/2 = 0.05446 s (ratio 1.010; undamped, --zeta 0:
ratio 0.999). The engine's damping is modal in the clamped link modes, so it is not classical in
the free-joint modes: that coupling, not the delay, limits the cancellation of the damped case.
With OUT_FOLDER, writes morris_double_impulse_link{1,2}.png (residual against delay and the tip deflection
of each torque, as in Fig. 5(a)).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import scipy.optimize

from flexarm.control import Shaper, residual_vibration, zv
from flexarm.linear import modes
from flexarm.engine.dynamics import mass_matrix
from flexarm.engine.model import build_model, make_data
from flexarm.sim.simulate import simulate
from flexarm.arm.spec import ArmSpec, Link, TipBody


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out", nargs="?", help="folder for the figure (optional)")
    parser.add_argument("--impulse", type=float, default=0.01, help="each impulse, N m s (default 0.01)")
    parser.add_argument("--zeta", type=float, default=0.01, help="modal damping ratio of the link (default 0.01)")
    parser.add_argument("--link", type=int, choices=(1, 2), default=1,
                        help="1: link 1 carrying the rest of the arm (Fig. 5); 2: link 2 with the end-tip load (Fig. 7)")
    args = parser.parse_args(argv)

    model = build_model(morris_link(args.zeta, which=args.link))
    res = modes(model, [0.0], joints="free", n_points=2)
    f1, z1 = float(res.frequencies_hz[0]), float(np.nan_to_num(res.damping_ratios[0]))
    mode = (res.vectors[:, 0], float(res.omega[0]), z1)
    Td = 1.0 / (f1 * np.sqrt(1.0 - z1 ** 2))
    window = 3.0 * Td
    print(f"{model.spec.name}: first free-joint mode {f1:.4f} Hz, zeta {z1:.4f}, damped period "
          f"Td = {Td:.5f} s (higher modes: " + ", ".join(f"{x:.2f}" for x in res.frequencies_hz[1:]) + " Hz)")
    _, _, base_rms, base_a1 = double_impulse(model, 0.0, args.impulse, window, mode)
    print(f"two impulses of {args.impulse} N m s on joint 1, relative to one impulse of "
          f"{2 * args.impulse} N m s: mode-1 amplitude after the second impulse, and the RMS tip "
          f"deflection over 3 Td after it ({1e3 * base_rms:.4g} mm for the single impulse; all modes)")
    delays = np.linspace(0.1, 1.1, 11) * Td
    histories = []
    print(" torque  delay (s)  delay/Td  mode 1  [theory]  tip RMS")
    for k, d in enumerate(delays, start=1):
        t, w, rms, a1 = double_impulse(model, d, args.impulse, window, mode)
        histories.append((t, w))
        theory = residual_vibration(Shaper([0.0, d], [0.5, 0.5]), f1, z1)
        print(f"  {k:5d}  {d:9.5f}  {d / Td:8.3f}  {100 * a1 / base_a1:6.2f} % [{100 * theory:5.2f} %]"
              f"  {100 * rms / base_rms:6.2f} %")

    def residual(d):
        return double_impulse(model, d, args.impulse, window, mode)[3] / base_a1

    found = []
    for lo, hi in ((0.3, 0.7), (1.3, 1.7)):
        opt = scipy.optimize.minimize_scalar(residual, bounds=(lo * Td, hi * Td), method="bounded",
                                             options={"xatol": 1e-6})
        found.append((float(opt.x), float(opt.fun)))
    print(f"cancelling delay (second half-period): {found[0][0]:.5f} s   half the damped period Td/2 = "
          f"{Td / 2:.5f} s   (ratio {found[0][0] / (Td / 2):.4f}; mode-1 residual {100 * found[0][1]:.2f} %)")
    print(f"next cancelling delay:                 {found[1][0]:.5f} s   3 Td/2 = {1.5 * Td:.5f} s   "
          f"(ratio {found[1][0] / (1.5 * Td):.4f}; mode-1 residual {100 * found[1][1]:.2f} %)")
    shaper = zv(f1, z1)
    K = shaper.amplitudes[1] / shaper.amplitudes[0]
    _, _, zv_rms, zv_a1 = double_impulse(model, shaper.times[1], 2 * args.impulse * shaper.amplitudes[0],
                                         window, mode, amplitudes=(1.0, K))
    print(f"equal impulses leave (1 - K)/2 = {50 * (1 - K):.2f} % of the damped mode; the ZV pair "
          f"(second/first = K = {K:.4f}, delay Td/2) leaves {100 * zv_a1 / base_a1:.2e} % of mode 1 "
          f"(tip RMS {100 * zv_rms / base_rms:.2f} %: the higher modes, which the impulses also excite)")

    if args.out:
        from flexarm.sim.plot import save_figure

        os.makedirs(args.out, exist_ok=True)
        plt = _pyplot()
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
        fine = np.linspace(0.05, 1.15, 45) * Td
        axes[0].plot(fine / Td, [100 * residual(d) for d in fine], "-", lw=1, label="simulated (mode 1)")
        axes[0].plot(fine / Td, [100 * residual_vibration(Shaper([0.0, d], [0.5, 0.5]), f1, z1) for d in fine],
                     "--", lw=1, label="two-impulse V(d)")
        axes[0].axvline(0.5, color="0.5", ls=":", lw=0.8)
        axes[0].set_xlabel("delay / damped period")
        axes[0].set_ylabel("residual vibration of mode 1 (%)")
        axes[0].legend()
        axes[0].grid(alpha=0.3)
        for k in (1, 3, 5, 7, 9, 11):
            t, w = histories[k - 1]
            axes[1].plot(t, 1e3 * w, lw=0.8, label=f"torque {k}")
        axes[1].set_xlabel("time (s)")
        axes[1].set_ylabel("tip deflection (mm)")
        axes[1].legend(fontsize=7)
        axes[1].grid(alpha=0.3)
        fig.suptitle(f"Morris & Madani Fig. {5 if args.link == 1 else 7}: two torque impulses on link {args.link}")
        fig.tight_layout()
        path = os.path.join(args.out, f"morris_double_impulse_link{args.link}.png")
        save_figure(fig, path)
        print(f"figure: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
