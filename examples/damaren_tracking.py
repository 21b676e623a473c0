"""Damaren (1998) section 5, Figs. 7-8: rigid inverse dynamics, then mu-tip PD on the Table 1 arm.

    .venv/bin/python examples/damaren_tracking.py OUT_FOLDER [--mu 0.96] [--inertia task|joint]

The Table 1 arm (``load_example('damaren1998')``: two identical links, l = 0.5 m, m_l = 0.1 kg,
EI = 1 N m^2, m_t = 1 kg, J_t = J_r = 0.001 kg m^2, two clamped-free modes per link) moves from
fully extended (theta = 0) to the L shape (theta_1 = theta_2 = 90 deg) in T = 5 s along the
cycloidal profile ``theta_d (t/T - sin(2 pi t/T) / (2 pi))``; 10 s are simulated with

- Fig. 7: the rigid inverse dynamics torque tau_inv alone (open loop);
- Fig. 8: tau_inv plus the mu-tip PD of eq. 39 (mu = 0.96, K_p = (4 rad/s)^2 M, K_d = (8 rad/s) M,
  M = M_rhorho(theta_d, 0) by default; ``--inertia joint`` uses the paper's literal M_thth).

Writes OUT_FOLDER/fig7_rigid_inverse_dynamics.png, fig8_mu_tip_pd.png, fig78_comparison.png and
summary.json, and prints the peak and final end-effector errors (actual end effector minus the
rigid reference F(theta_d, 0)) and the joint-rate vibration before and after T.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from flexarm.control import (end_effector_errors, make_controller, mode_frequencies,
                             mu_tip_gains, oscillation_amplitude, rigid_closed_loop_poles)
from flexarm.arm.examples import load_example
from flexarm.engine.model import build_model
from flexarm.sim.plot import save_figure
from flexarm.sim.simulate import simulate
from flexarm.sim.trajectory import JointTrajectory

T_MOVE = 5.0
T_END = 10.0


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def run(mu: float = 0.96, inertia: str = "task", t_end: float = T_END, dt_out: float = 1e-3,
        rtol: float = 1e-9):
    """Both runs; returns (model, trajectory, {'fig7': (result, errors), 'fig8': ...}, summary)."""
    spec = load_example("damaren1998")
    model = build_model(spec)
    theta_d = np.array([np.pi / 2, np.pi / 2])
    trajectory = JointTrajectory("cycloidal", np.zeros(2), theta_d, T_MOVE)
    period = 1.0 / mode_frequencies(model, theta_d)[0][0]
    runs, summary = {}, {"arm": spec.name, "T": T_MOVE, "t_end": t_end, "mu": mu, "inertia": inertia,
                         "first_mode_hz_at_L": 1.0 / period}
    for key, kind in (("fig7", "feedforward"), ("fig8", "mu-tip")):
        controller = make_controller(model, trajectory, kind, mu=mu, inertia=inertia)
        result = simulate(model, trajectory, controller, t_end=t_end, dt_out=dt_out, rtol=rtol,
                          atol=rtol * 1e-3)
        if result.status != "ok":
            raise SystemExit(f"{kind}: {result.status}")
        err = end_effector_errors(model, trajectory, result)
        move = result.t <= T_MOVE
        summary[key] = {
            "controller": kind,
            "peak_error_m": np.abs(err).max(axis=0).tolist(),
            "peak_error_during_move_m": np.abs(err[move]).max(axis=0).tolist(),
            "final_error_m": err[-1].tolist(),
            "final_error_norm_m": float(np.linalg.norm(err[-1])),
            "rate_vibration_during_move_rad_s": oscillation_amplitude(result.t, result.theta_rate, period,
                                                                      0.0, T_MOVE).tolist(),
            "rate_vibration_after_T_rad_s": oscillation_amplitude(result.t, result.theta_rate, period,
                                                                  T_MOVE, t_end).tolist(),
            "rate_vibration_last_2s_rad_s": oscillation_amplitude(result.t, result.theta_rate, period,
                                                                  t_end - 2.0, t_end).tolist(),
            "final_joint_rate_rad_s": result.theta_rate[-1].tolist(),
            "steps": result.meta["steps"], "wall_s": result.meta["wall_s"],
        }
        runs[key] = (result, err)
    gains = mu_tip_gains(model, theta_d, inertia=inertia)
    summary["Kp"] = gains.Kp.tolist()
    summary["Kd"] = gains.Kd.tolist()
    summary["rigid_closed_loop_poles"] = [[p.real, p.imag] for p in rigid_closed_loop_poles(model, theta_d, gains)]
    return model, trajectory, runs, summary


def _figure(result, err, title, path):
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    t = result.t
    for ax, series, label in ((axes[0, 0], err[:, 0], "x-position tracking error (m)"),
                              (axes[0, 1], err[:, 1], "y-position tracking error (m)"),
                              (axes[1, 0], result.theta_rate[:, 0], "joint rate 1 (rad/s)"),
                              (axes[1, 1], result.theta_rate[:, 1], "joint rate 2 (rad/s)")):
        ax.plot(t, series, lw=1)
        ax.axvline(T_MOVE, color="0.6", lw=0.8, ls="--")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)


def _comparison(runs, path):
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    for key, label in (("fig7", "rigid inverse dynamics"), ("fig8", "+ mu-tip PD")):
        result, err = runs[key]
        axes[0].plot(result.t, 1e3 * np.linalg.norm(err, axis=1), label=label)
        axes[1].plot(result.t, result.theta_rate[:, 1], label=label, lw=0.8)
    axes[0].set_ylabel("|end-effector error| (mm)")
    axes[1].set_ylabel("joint rate 2 (rad/s)")
    for ax in axes:
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    save_figure(fig, path)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out", help="folder for the figures and summary.json (created)")
    parser.add_argument("--mu", type=float, default=0.96)
    parser.add_argument("--inertia", choices=("task", "joint"), default="task")
    parser.add_argument("--t-end", type=float, default=T_END)
    args = parser.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    model, trajectory, runs, summary = run(args.mu, args.inertia, args.t_end)
    _figure(*runs["fig7"], "Damaren 1998 Fig. 7: response to rigid inverse dynamics",
            os.path.join(args.out, "fig7_rigid_inverse_dynamics.png"))
    _figure(*runs["fig8"], f"Damaren 1998 Fig. 8: rigid feedforward + mu-tip PD (mu = {args.mu}, "
            f"{args.inertia} inertia)", os.path.join(args.out, "fig8_mu_tip_pd.png"))
    _comparison(runs, os.path.join(args.out, "fig78_comparison.png"))
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    print(f"{summary['arm']}: 0 -> (90, 90) deg in T = {T_MOVE} s (cycloidal), {args.t_end} s simulated; "
          f"first free mode at the L shape {summary['first_mode_hz_at_L']:.3f} Hz")
    for key in ("fig7", "fig8"):
        s = summary[key]
        mm = lambda v: "(" + ", ".join(f"{1e3 * x:+.4g}" for x in v) + ") mm"  # noqa: E731
        print(f"{key} [{s['controller']}]:")
        print(f"  peak |error| x, y      {mm(s['peak_error_m'])}  (during the move {mm(s['peak_error_during_move_m'])})")
        print(f"  final error x, y       {mm(s['final_error_m'])}  |e| = {1e3 * s['final_error_norm_m']:.4g} mm")
        print("  joint-rate vibration   during move " + ", ".join(f"{v:.3g}" for v in s["rate_vibration_during_move_rad_s"])
              + " rad/s; after T " + ", ".join(f"{v:.3g}" for v in s["rate_vibration_after_T_rad_s"])
              + "; last 2 s " + ", ".join(f"{v:.3g}" for v in s["rate_vibration_last_2s_rad_s"]))
        print(f"  steps {s['steps']}, integration {s['wall_s']:.3f} s")
    print(f"figures and summary.json in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
