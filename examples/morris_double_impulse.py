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
from flexarm.engine.model import build_model
from flexarm.studies.double_impulse import double_impulse, morris_link
from flexarm.studies.morris import double_impulse_sets, link_state_space
from flexarm.arm.examples import example_path
from flexarm.arm.spec import load_arm


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def paper_model_sets(link: int, zeta: float) -> None:
    """The paper's per-link state space (eq. 43-55) with link 1's torque sets (Td1/10 steps)."""
    spec = load_arm(example_path("morris_madani"))
    reference = double_impulse_sets(link_state_space(spec, 1, damping_ratio=zeta))
    sets = double_impulse_sets(link_state_space(spec, link, damping_ratio=zeta),
                               spacing=reference.period / 10)
    print(f"paper's per-link model, link 1's sets (Td1/10 = {reference.period / 10:.5f} s) on link "
          f"{link}: mode-1 residual " + " ".join(f"#{k + 1} {100 * r:.1f}%" for k, r in enumerate(sets.residual)))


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

    paper_model_sets(args.link, args.zeta)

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
