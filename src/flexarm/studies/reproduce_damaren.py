"""Damaren (1998) for ``flexarm reproduce``: Figs. 2-5 (J_alpha, eq. 33, against the text's
bounds), Fig. 6 (mode shapes and the pinned-pinned frequencies), Figs. 7-8 (section 5 tracking)."""

from __future__ import annotations

import numpy as np

from flexarm.studies.reproduce import Entry, Item, row, save_figure_in

PAPER = "damaren1998"
POINTS = 400


def jalpha_figure(sweep, x, xlabel: str, title: str, logx: bool = True, count: int | None = None):
    """Damaren Figs. 2-5: each J_alpha of a :func:`flexarm.linear.jalpha_sweep` against x (the
    first ``count`` modes; a mode the joints do not move, J_alpha = inf, is left out)."""
    from flexarm.sim.plot import _pyplot

    fig = _pyplot().figure(figsize=(6, 4.3))
    ax = fig.subplots()
    ja = np.where(np.isfinite(sweep.j_alpha), sweep.j_alpha, np.nan)
    for a in range(ja.shape[1] if count is None else min(count, ja.shape[1])):
        if np.isfinite(ja[:, a]).any():
            ax.plot(x, ja[:, a], label=f"J_{a + 1}")
    ax.set_xscale("log" if logx else "linear")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("J_alpha (eq. 33)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _bound_item(key: str, title: str, claim: str, bound: float, largest: float, figure: str) -> Item:
    ok = largest < bound
    return Item(PAPER, key, title, "matches" if ok else "differs",
                rows=(row(f"largest J_alpha ({claim})", f"< {bound:g}", largest),),
                reason=f"the text: {claim}, J_alpha < {bound:g}" + ("" if ok else "; not here"),
                docs="linear.md", figures=(figure,))


def figure2(out_dir) -> Item:
    from flexarm import linear as fl

    ratios = np.geomspace(0.1, 1e3, POINTS)
    sweep = fl.jalpha_sweep(fl.damaren_arm(10.0), "mass_ratio", ratios)
    name = save_figure_in(out_dir, "damaren_fig2.png", jalpha_figure(
        sweep, ratios, "m_t / m_l", "Damaren Fig. 2: J_alpha vs m_t/m_l (theta2 = 90 deg)"))
    return _bound_item("Fig. 2", "J_alpha vs tip mass ratio", "m_t/m_l >= 10", 0.01,
                       float(sweep.j_alpha[ratios >= 10].max()), name)


def figure3(out_dir) -> Item:
    from flexarm import linear as fl

    theta2 = np.linspace(1.0, 179.0, POINTS)
    sweep = fl.jalpha_sweep(fl.damaren_arm(10.0), "theta2", np.radians(theta2))
    name = save_figure_in(out_dir, "damaren_fig3.png", jalpha_figure(
        sweep, theta2, "theta2 [deg]", "Damaren Fig. 3: J_alpha vs theta2 (m_t/m_l = 10)", logx=False))
    return _bound_item("Fig. 3", "J_alpha vs configuration", "every theta2, m_t/m_l = 10", 0.03,
                       float(sweep.j_alpha.max()), name)


def figure4(out_dir) -> Item:
    from flexarm import linear as fl

    ratios = np.geomspace(1e-4, 1.0, 4 * POINTS)
    sweep = fl.jalpha_sweep(fl.damaren_arm(10.0), "tip_inertia_ratio", ratios)
    name = save_figure_in(out_dir, "damaren_fig4.png", jalpha_figure(
        sweep, ratios, "J_t / (m_t l^2)", "Damaren Fig. 4: J_alpha vs tip inertia (m_t/m_l = 10)"))
    dips = sweep.j_alpha.min(axis=0) / sweep.j_alpha[0]
    interior = [0 < k < ratios.size - 1 for k in np.argmin(sweep.j_alpha, axis=0)]
    ok = interior[0] and dips[0] < 1e-2
    rows = tuple(row(f"J_{a + 1}: deepest dip / value at J_t = 0, at J_t/(m_t l^2) = "
                     f"{ratios[np.argmin(sweep.j_alpha[:, a])]:.4g}", "0 (a critical J_t)", float(dips[a]))
                 for a in range(dips.size))
    return Item(PAPER, "Fig. 4", "J_alpha vs tip inertia", "matches" if ok else "differs", rows=rows,
                reason="the text: critical tip inertias force J_alpha = 0 (a dip of mode 1 by more "
                       "than 100x inside the range)", docs="linear.md", figures=(name,))


def figure5(out_dir) -> Item:
    from flexarm import linear as fl

    ratios = np.concatenate([[0.0, 1e-7], np.geomspace(1e-4, 1.0, POINTS)])
    sweep = fl.jalpha_sweep(fl.damaren_arm(10.0), "rotor_inertia_ratio", ratios)
    name = save_figure_in(out_dir, "damaren_fig5.png", jalpha_figure(
        _tail(sweep, 2), ratios[2:], "J_r / (m_t l^2)", "Damaren Fig. 5: J_alpha vs rotor inertia (m_t/m_l = 10)"))
    first_order = float(np.abs(sweep.j_alpha[1] / sweep.j_alpha[0] - 1).max())
    growth = sweep.j_alpha[-1] / sweep.j_alpha[-101]
    ok = first_order < 1e-3 and np.all(growth[[0, 1, 3]] > 5)
    return Item(PAPER, "Fig. 5", "J_alpha vs rotor inertia", "matches" if ok else "differs",
                rows=(row("relative change of J_alpha from J_r = 0 to 1e-7 m_t l^2 (first-order effect)", 0.0, first_order),
                      row("growth of J_1, J_2, J_4 from J_r = 0.1 to 1 m_t l^2", "large (balance destroyed)",
                          tuple(float(g) for g in growth[[0, 1, 3]]))),
                reason="the text: the first-order effect is zero, large rotors destroy the balance",
                docs="linear.md", figures=(name,))


def figure2_spatial(out_dir) -> Item:
    """Fig. 2 through the spatial engine: Damaren's arm read as a spatial arm (the planar
    numbers), and the bundled spatial_waist (Theorem 1's J_alpha = O(m_l/m_t) for its bending
    modes)."""
    from dataclasses import replace

    from flexarm import linear as fl
    from flexarm.arm.examples import load_example

    ratios = np.geomspace(0.1, 1e3, POINTS)
    arm = fl.damaren_arm(10.0)
    planar = fl.jalpha_sweep(arm, "mass_ratio", ratios)
    spatial = fl.jalpha_sweep(replace(arm, space="spatial", gravity=(0.0, 0.0, 0.0)), "mass_ratio", ratios)
    waist = fl.jalpha_sweep(load_example("spatial_waist"), "mass_ratio", ratios, theta=(0.0, 0.5, 1.0))
    name = save_figure_in(out_dir, "damaren_fig2_spatial.png", jalpha_figure(
        waist, ratios, "m_t / m_l (every link)", "Fig. 2 on spatial_waist (shoulder 0.5, elbow 1.0 rad)", count=6))
    difference = float(np.abs(spatial.j_alpha - planar.j_alpha).max())
    at_100 = int(np.argmin(np.abs(np.log(ratios / 100.0))))
    slopes = np.log(waist.j_alpha[-1, 1:4] / waist.j_alpha[at_100, 1:4]) / np.log(ratios[-1] / ratios[at_100])
    ok = difference < 1e-8 and bool(np.all(np.abs(slopes + 1.0) < 0.2))
    return Item(PAPER, "Fig. 2, spatial", "J_alpha vs tip mass ratio on spatial arms", "matches" if ok else "differs",
                rows=(row("largest J_alpha difference, the arm read as spatial vs planar", 0.0, difference),
                      row("spatial_waist modes 2-4: slope of log J_alpha vs log m_t/m_l, 100 to 1000",
                          "-1 (Theorem 1)", tuple(float(s) for s in slopes)),
                      row("spatial_waist mode 1 J_alpha at m_t/m_l = 1000", "O(m_l/m_t)", float(waist.j_alpha[-1, 0]))),
                reason="the bending modes follow Theorem 1; the lowest mode becomes link 2's twist "
                       "swinging the bent link 3 out of the plane, which no joint balances", docs="spatial.md",
                figures=(name,))


def _tail(sweep, start: int):
    """The sweep from its point ``start`` on (the J_r = 0 points have no place on a log axis)."""
    from dataclasses import replace

    return replace(sweep, j_alpha=sweep.j_alpha[start:], values=sweep.values[start:])


def figure6(out_dir) -> Item:
    from flexarm import linear as fl
    from flexarm.engine.model import build_model

    result = fl.modes(build_model(fl.damaren_arm(10.0, modes=10)), (0.0, np.pi / 2), n_points=61)
    fig = fl.plot_mode_shapes(result, count=4, title="Damaren Fig. 6: unconstrained mode shapes "
                              "(m_t/m_l = 10, J_t = J_r = 0, theta2 = 90 deg, 10 modes per link)")
    name = save_figure_in(out_dir, "damaren_fig6.png", fig)
    paper = (14.05, 14.05, 56.20, 56.20)
    f = result.frequencies_hz[:4]
    ok = np.all(np.abs(f / paper - 1) < 0.05)
    return Item(PAPER, "Fig. 6", "unconstrained mode shapes", "matches" if ok else "differs",
                rows=tuple(row(f"mode {a + 1} frequency (Hz) vs the pinned-pinned link", p, float(v))
                           for a, (p, v) in enumerate(zip(paper, f))),
                reason="the text: 'agree quite well' with the pinned-pinned beam (tip mass 10 x "
                       "the link's, not infinite: a few per cent above)", docs="linear.md",
                figures=(name,))


def tracking(out_dir) -> Item:
    """Figs. 7-8: the Table 1 arm, 0 -> (90, 90) deg in 5 s, 10 s, rigid inverse dynamics alone
    and with mu-tip PD (mu = 0.96)."""
    from flexarm.arm.examples import load_example
    from flexarm.control import end_effector_errors, make_controller
    from flexarm.engine.model import build_model
    from flexarm.sim.plot import _pyplot
    from flexarm.sim.simulate import simulate
    from flexarm.sim.trajectory import JointTrajectory

    model = build_model(load_example("damaren1998"))
    move = JointTrajectory("cycloidal", np.zeros(2), np.radians([90.0, 90.0]), 5.0)
    fig = _pyplot().figure(figsize=(10, 4))
    axes = fig.subplots(1, 2, sharey=True)
    finals = {}
    for ax, kind, label in zip(axes, ("feedforward", "mu-tip"), ("Fig. 7: rigid inverse dynamics",
                                                                   "Fig. 8: + mu-tip PD, mu = 0.96")):
        law = make_controller(model, move, kind, mu=0.96)
        run = simulate(model, move, law, t_end=10.0, dt_out=0.01)
        error = end_effector_errors(model, move, run)
        finals[kind] = float(np.linalg.norm(error[-1]))
        ax.plot(run.t, 1e3 * error[:, 0], label="x error")
        ax.plot(run.t, 1e3 * error[:, 1], label="y error")
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("end-effector error [mm]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    name = save_figure_in(out_dir, "damaren_fig7_8.png", fig)
    ok = finals["mu-tip"] < 1e-3 * finals["feedforward"]
    return Item(PAPER, "Figs. 7-8", "tracking: rigid inverse dynamics, then mu-tip PD",
                "matches" if ok else "differs",
                rows=(row("final end-effector error, inverse dynamics alone (m)", "grows (a rate offset)", finals["feedforward"]),
                      row("final end-effector error, with mu-tip PD (m)", "much improved", finals["mu-tip"])),
                reason="qualitative, as the paper's figures: open loop drifts and rings, mu-tip PD "
                       "removes the steady error and the vibration", docs="control.md",
                figures=(name,))


ENTRIES = (
    Entry(PAPER, "Fig. 2", "J_alpha vs tip mass ratio", True, figure2),
    Entry(PAPER, "Fig. 3", "J_alpha vs configuration", True, figure3),
    Entry(PAPER, "Fig. 4", "J_alpha vs tip inertia", True, figure4),
    Entry(PAPER, "Fig. 5", "J_alpha vs rotor inertia", True, figure5),
    Entry(PAPER, "Fig. 2, spatial", "J_alpha vs tip mass ratio on spatial arms", False, figure2_spatial),
    Entry(PAPER, "Fig. 6", "unconstrained mode shapes", True, figure6),
    Entry(PAPER, "Figs. 7-8", "tracking: rigid inverse dynamics, then mu-tip PD", False, tracking),
)
