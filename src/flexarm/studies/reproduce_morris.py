"""Morris & Madani (1995) for ``flexarm reproduce``: the rigid closed form (eq. 31-38), the
workspace (eq. 39-42, Fig. 3), the impulse responses (Figs. 4, 6), the double impulses (Figs. 5,
7), the +30/-30 deg superposition manoeuvre (Figs. 9-16); docs/morris.md. And the large
deflections that eq. 5-8 correct, computed with links cut into welded segments against the
exact elastica (issue 17, docs/large-deflection.md)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from flexarm.studies.reproduce import Entry, Item, row, save_figure_in

PAPER = "morris1995"
MOVE = np.radians([30.0, -30.0])


def _arm():
    from flexarm.arm.examples import load_example

    return load_example("morris_madani")


def _paper_fit():
    """The bundled arm with l = 0.974 m, EI = 7.41 N m^2: what the paper's lumped model needs for
    its own (0.9, -0.34) m start (docs/statics.md section 5)."""
    spec = _arm()
    return replace(spec, links=tuple(replace(link, length=0.974, EI=7.41) for link in spec.links))


def rigid_dynamics(out_dir) -> Item:
    from flexarm.engine.dynamics import bias_forces, mass_matrix
    from flexarm.engine.model import build_model, make_data
    from flexarm.studies.morris import MorrisArm, rigid_spec, rigid_terms

    spec = _arm()
    arm = MorrisArm.from_spec(spec)
    model = build_model(rigid_spec(spec))
    data = make_data(model)
    worst = 0.0
    for theta in ((0.0, 0.0), (0.4, -1.1), (2.0, 2.5)):
        terms = rigid_terms(arm, theta, [0.7, -1.3])
        D = mass_matrix(model, data, theta)
        h = bias_forces(model, data, theta, [0.7, -1.3])
        worst = max(worst, float(np.abs(terms.D - D).max() / np.abs(D).max()),
                    float(np.abs(terms.h + terms.c - h).max() / np.abs(h).max()))
    return Item(PAPER, "Eq. 31-38", "rigid two-link dynamics", "differs",
                rows=(row("largest relative difference, corrected closed form vs the engine", 0.0, worst),),
                reason="the printed D11 and c2 are garbled (inconsistent with the print's own h); "
                       "the corrected form equals flexarm's recursive engine to round-off",
                docs="morris.md")


def workspace(out_dir) -> Item:
    from flexarm.studies.workspace import plot_workspace, reachable_sets

    sets = reachable_sets(_arm(), 6)
    name = save_figure_in(out_dir, "morris_fig3.png", plot_workspace(sets))
    rows = tuple(row(f"R = L1 + L2, {model} (m)", None, float(radius))
                 for model, radius in sets.radii.radius.items())
    return Item(PAPER, "Fig. 3", "workspace radius under gravity (eq. 39-42)", "matches", rows=rows,
                reason="the paper draws the circles without numbers; eq. 41 needs the corrected "
                       "tip (the linear one makes a chord longer than the link)",
                docs="morris.md", figures=(name,))


def impulse_responses(out_dir) -> Item:
    from flexarm.sim.plot import _pyplot
    from flexarm.studies.morris import corrected_tip_history, link_state_space

    fig = _pyplot().figure(figsize=(10, 4))
    axes = fig.subplots(1, 2)
    t = np.linspace(0.0, 3.0, 601)
    rows, reduced, worst = [], True, 0.0
    for link, ax in zip((1, 2), axes):
        system = link_state_space(_arm(), link, damping_ratio=0.01)
        states = system.impulse_response(t, 1.0)
        raw = system.tip_deflection(states)
        corrected = corrected_tip_history(system, states, 6).tip[:, 1]
        reduced &= bool(np.abs(corrected).max() < np.abs(raw).max())
        excess = np.abs(corrected) - np.abs(raw)
        worst = max(worst, float(excess.max()))
        ax.plot(t, raw, label="uncorrected (eq. 45)")
        ax.plot(t, corrected, label="corrected, n = 6 (eq. 5-8)")
        ax.set_title(f"link {link}: 1 N m s impulse", fontsize=10)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("tip deflection [m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        rows.append(row(f"link {link}: most negative tip deflection, uncorrected / corrected (m)",
                        "corrected smaller", (float(raw.min()), float(corrected.min()))))
        rows.append(row(f"link {link}: samples (of {t.size}) where |corrected| > |uncorrected|, "
                        "largest excess (m)", 0, (int(np.sum(excess > 1e-12)), float(max(excess.max(), 0.0)))))
    fig.tight_layout()
    name = save_figure_in(out_dir, "morris_fig4_6.png", fig)
    return Item(PAPER, "Figs. 4, 6", "impulse responses, corrected and uncorrected",
                "matches" if reduced else "differs", rows=tuple(rows),
                reason="the paper's claim: the correction reduces the deflection; it does at the "
                       "peaks of both links, but not at every sample: the corrected curve exceeds "
                       f"the uncorrected one by up to {1e3 * worst:.2g} mm near zero crossings",
                docs="morris.md", figures=(name,))


def double_impulses(out_dir) -> Item:
    from flexarm.studies.morris import double_impulse_sets, link_state_space

    link1 = link_state_space(_arm(), 1, damping_ratio=0.01)
    link2 = link_state_space(_arm(), 2, damping_ratio=0.01)
    sets1 = double_impulse_sets(link1)
    sets2 = double_impulse_sets(link2, spacing=sets1.period / 10)
    r = sets2.residual
    minima = [k + 1 for k in range(1, r.size - 1) if r[k] < min(r[k - 1], r[k + 1])]
    ok = sets1.best == 5 and 9 in minima
    return Item(PAPER, "Figs. 5, 7", "double-impulse torque sets", "matches" if ok else "differs",
                rows=(row("link 1: the set that cancels mode 1", 5, int(sets1.best)),
                      row("link 2 under link 1's sets: the cancelling windows", "#9", tuple(minima))),
                reason="link 2's half periods fall at sets 2.9 and 8.7; the paper picks the second "
                       "window, #9 (by the mode-1 residual #3 is better)", docs="morris.md")


def superposition(out_dir) -> Item:
    from flexarm.studies.superposition import plot_tip_coordinates, superpose

    result = superpose(_paper_fit(), MOVE, duration=1.0, t_end=5.0, dt=5e-3)
    name = save_figure_in(out_dir, "morris_fig11.png", plot_tip_coordinates(result, "link1"))
    start, end = result.link1_tip_xy[0], result.quasi_static_link1_tip_xy[-1]
    turned = math.degrees(math.atan2(end[1], end[0]) - math.atan2(start[1], start[0]))
    rows = (row("link 1's tip at 0 s, x (m)", 0.9, float(start[0])),
            row("link 1's tip at 0 s, y (m)", -0.34, float(start[1])),
            row("link 1's tip once the vibration is gone, x (m)", 0.97, float(end[0])),
            row("link 1's tip once the vibration is gone, y (m)", 0.16, float(end[1])),
            row("link 1's rotation (deg)", 30.062, turned),
            row("holding torque tau1 (N m)", 4.8, float(result.holding[0, 0])))
    return Item(PAPER, "Figs. 9-16", "superposition, +30/-30 deg manoeuvre", "differs", rows=rows,
                reason="with the paper's own lumped fit (l 0.974 m, EI 7.41) the start matches; "
                       "a fixed static offset turns rigidly, so the end is 30 deg round (the "
                       "paper's 30.062 is its rounding); no reading gives a 4.8 N m holding torque",
                docs="morris.md", figures=(name,))


ELASTICA_LOADS = {"tip load": (1.2044, 0.0), "own weight": (0.0, 3.1120)}
"""(P l^2 / EI, q l^3 / EI): each bends a 1 m cantilever of EI = 1 N m^2 to a tip deflection of
35 % of its length (docs/large-deflection.md section 5)."""
SEGMENTS = (1, 2, 4, 8)
GRAVITY = 9.81


def _cantilever(segments: int, tip_load: float, weight: float):
    """The horizontal 1 m cantilever under gravity, loaded by a tip mass (on a nearly massless
    link) or by its own weight; ``segments`` welded pieces of 3 clamped-tip modes each."""
    from flexarm.arm.spec import ArmSpec, Link, TipBody

    link = Link(length=1.0, EI=1.0, mass=weight / GRAVITY if weight else 1e-9, modes=3, segments=segments,
                tip=TipBody(tip_load / GRAVITY) if tip_load else None)
    return ArmSpec(links=(link,), gravity=(0.0, -GRAVITY))


def _segmented_sag(segments: int, tip_load: float, weight: float) -> float:
    """The static tip sag (m, positive down) of the cut cantilever."""
    from flexarm.engine.kinematics import tip_positions
    from flexarm.engine.model import build_model
    from flexarm.linear import static_equilibrium

    model = build_model(_cantilever(segments, tip_load, weight))
    return float(-tip_positions(model, static_equilibrium(model, [0.0]))[0][1])


def large_deflection(out_dir) -> Item:
    """Issue 17: links cut into ``segments = N`` welded pieces against the exact elastica at 35 %
    deflection, beside the linear theory (eq. 3) and Morris's correction (eq. 5-8)."""
    from flexarm.link.statics import corrected_deflection, elastica_deflection, linear_deflection
    from flexarm.sim.plot import _pyplot

    fig = _pyplot().figure(figsize=(6.4, 4.4))
    ax = fig.subplots()
    rows, worst = [], 0.0
    for (label, (P, q)), marker in zip(ELASTICA_LOADS.items(), "os"):
        exact = elastica_deflection(1.0, 1.0, P=P, q=q).tip_deflection
        rows.append(row(f"{label}: linear theory (eq. 3), tip sag (m)", exact,
                        linear_deflection(1.0, 1.0, P=P, q=q).tip_deflection))
        rows.append(row(f"{label}: Morris's correction (eq. 5-8, 6 sections), tip sag (m)", exact,
                        corrected_deflection(1.0, 1.0, sections=6, P=P, q=q).tip_deflection))
        errors = []
        for n in SEGMENTS:
            rows.append(row(f"{label}: flexarm, {n} segment{'s' * (n > 1)}, tip sag (m)", exact,
                            _segmented_sag(n, P, q)))
            errors.append(abs(rows[-1].difference))
        worst = max(worst, errors[-1])
        ax.loglog(SEGMENTS, errors, marker + "-", label=label)
    ax.loglog(SEGMENTS, 0.2 * np.array(SEGMENTS, float) ** -3, "k--", lw=0.8, label="N^-3")
    ax.axhline(1e-3, color="r", lw=0.8, ls=":", label="0.1 % (issue 17)")
    ax.set(xlabel="segments N", ylabel="|sag / elastica - 1|",
           title="cantilever at 35 % deflection against the exact elastica")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    name = save_figure_in(out_dir, "large_deflection_convergence.png", fig)
    return Item(PAPER, "Eq. 5-8, large deflection", "segmented links against the exact elastica at 35 % deflection",
                "matches" if worst < 1e-3 else "differs", rows=tuple(rows),
                reason=f"the 'paper' column is the exact elastica (the paper's correction, eq. 5-8, tends "
                       f"to the arc length of the linear curve, not to it); {SEGMENTS[-1]} welded segments "
                       f"meet it to {100 * worst:.2g} % at most (issue 17: 0.1 %), the error falling like N^-3",
                docs="large-deflection.md", figures=(name,))


ENTRIES = (
    Entry(PAPER, "Eq. 31-38", "rigid two-link dynamics", True, rigid_dynamics),
    Entry(PAPER, "Fig. 3", "workspace radius under gravity (eq. 39-42)", True, workspace),
    Entry(PAPER, "Figs. 4, 6", "impulse responses, corrected and uncorrected", True, impulse_responses),
    Entry(PAPER, "Figs. 5, 7", "double-impulse torque sets", True, double_impulses),
    Entry(PAPER, "Figs. 9-16", "superposition, +30/-30 deg manoeuvre", False, superposition),
    Entry(PAPER, "Eq. 5-8, large deflection", "segmented links against the exact elastica at 35 % deflection",
          True, large_deflection),
)
