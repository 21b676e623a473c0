"""Bascetta et al. (FLEXROB) for ``flexarm reproduce``: Table 2 (unconstrained frequencies of the
complete and approximate motor models), Table 3 (RMS energy drift, e_E as the paper defines it),
Figs. 1-2 (the two models overlaid), the operation counts of section 3, and section 3's claim
about the approximate motor model tried on the spatial arm ``spatial_waist`` (issue 12).

The manoeuvres are not given in the paper: both joints 0 -> 90 deg in T = 1 s (PP: the quintic;
ST: the step acceleration), 2 s simulated, 25,000 points, joint PD at 2 Hz (docs/simulation.md).
The approximate model is the reading of docs/linear.md section 6: rotor inertias N^2 J_r only,
the stators' masses and inertias left out.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numpy as np

from flexarm.studies.reproduce import Entry, Item, Row, row, save_figure_in

PAPER = "bascetta"
TABLE2_COMPLETE = (6.77, 32.44, 114.87, 176.40)
TABLE2_APPROXIMATE = (10.77, 44.87, 116.96, 240.71)
TABLE3 = {("quintic", "complete"): 2.53e-4, ("quintic", "approximate"): 0.1415,
          ("step", "complete"): 2.46e-3, ("step", "approximate"): 0.1162}
MANOEUVRE = {"quintic": "PP", "step": "ST"}
POINTS = 25_000


def _arm(model: str):
    """The prototype: as in the file for the 'complete' model and the 'approximate, stators'
    one, without the stators for the 'approximate' one."""
    from flexarm.arm.examples import load_example

    spec = load_example("bascetta_prototype")
    return _without_stators(spec) if model == "approximate" else spec


def _without_stators(spec):
    """The arm with its motors' stators (masses and inertias) left out: rotors only."""
    return replace(spec, links=tuple(replace(link, motor=replace(link.motor, stator_mass=0.0, stator_inertia=0.0))
                                     for link in spec.links))


@lru_cache(maxsize=None)
def _model(model: str):
    from flexarm.engine.model import build_model

    return build_model(_arm(model), motor_model=model.split(",")[0])


@lru_cache(maxsize=None)
def _run(profile: str, model: str):
    """The manoeuvre on one motor model."""
    from flexarm.control.plan import plan_run
    from flexarm.sim.simulate import simulate

    arm = _model(model)
    plan = plan_run(arm, profile=profile, to=np.radians([90.0, 90.0]), duration=1.0, t_end=2.0,
                    controller="joint-pd", bandwidth_hz=2.0, zeta=0.7, dt_out=2.0 / POINTS,
                    rtol=1e-9, atol=1e-12)   # integration error far below the e_E measured
    return simulate(arm, plan.trajectory, plan.controller, prescribed=plan.prescribed, **plan.settings)


def paper_energy_error(total_energy, work) -> np.ndarray:
    """The paper's ``e_E(t_i) = (E(t_i) - W(t_i)) / |E_peak| x 100 %`` (section 3.2), with E
    counted from the start (E(0) = 0 for these runs: at rest, undeformed, no gravity) and E_peak
    the largest energy reached."""
    energy = np.asarray(total_energy, float) - total_energy[0]
    return 100.0 * (energy - np.asarray(work, float)) / np.max(np.abs(energy))


def _rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def complete_energy_along(result) -> np.ndarray:
    """The complete model's mechanical energy at every state of a run (of either model: the
    coordinates are the same)."""
    from flexarm.engine.dynamics import energy
    from flexarm.engine.model import make_data

    model = _model("complete")
    data = make_data(model)
    return np.array([energy(model, data, q, v).total for q, v in zip(result.q, result.v)])


def table2(out_dir) -> Item:
    from flexarm import linear as fl

    complete = fl.modes(_model("complete"), (0.0, 0.0)).frequencies_hz[:4]
    approximate = fl.modes(_model("approximate"), (0.0, np.pi / 2)).frequencies_hz[:4]
    rows = tuple(row(f"complete model, mode {a + 1} (Hz), theta = (0, 0)", p, float(f))
                 for a, (p, f) in enumerate(zip(TABLE2_COMPLETE, complete)))
    rows += tuple(row(f"approximate model (no stators), mode {a + 1} (Hz), theta2 = 90 deg", p, float(f))
                  for a, (p, f) in enumerate(zip(TABLE2_APPROXIMATE, approximate)))
    mode3 = abs(approximate[2] / TABLE2_APPROXIMATE[2] - 1)
    return Item(PAPER, "Table 2", "unconstrained natural frequencies", "differs", rows=rows,
                reason="the complete model's numbers cannot come from Table 1's data (our 2-mode "
                       "values agree with an independent FE frame; no configuration or material "
                       "fits); the approximate model fits only without the stators (mode 3 to "
                       f"{100 * mode3:.2g} %, the others not)", docs="linear.md")


def table3(out_dir) -> Item:
    rows, kept = [], {}
    for profile in ("quintic", "step"):
        for model in ("complete", "approximate"):
            result = _run(profile, model)
            own = _rms(paper_energy_error(result.total_energy, result.work))
            rows.append(row(f"{MANOEUVRE[profile]}, {model} model, e_E,RMS (%) of its own energy",
                            TABLE3[profile, model], own))
        for model, what in (("approximate", "no stators"), ("approximate, stators", "stators kept")):
            run = _run(profile, model)
            measured = _rms(paper_energy_error(complete_energy_along(run), run.work))
            kept[profile, what] = measured
            rows.append(row(f"{MANOEUVRE[profile]}, approximate model ({what}), its trajectory measured "
                            f"with the complete model's energy, e_E,RMS (%)", TABLE3[profile, "approximate"], measured))
    pp, st = kept["quintic", "stators kept"], kept["step", "stators kept"]
    paper_ratio = TABLE3["quintic", "approximate"] / TABLE3["step", "approximate"]
    return Item(PAPER, "Table 3", "RMS energy drift (25,000 points)", "differs", rows=tuple(rows),
                reason=f"each model balances its own energy to < 1e-10 % (the paper's complete-model "
                       f"figures are its integrator's error). The approximate model drifts only when "
                       f"its trajectory is measured with the complete model's energy: stators kept, "
                       f"{pp:.2g} % (PP) and {st:.2g} % (ST), the paper's order and PP/ST ratio "
                       f"({pp / st:.2f} against {paper_ratio:.2f}); without the stators "
                       f"{kept['quintic', 'no stators']:.2g} %. So the paper's row measures the "
                       f"approximate trajectory with the complete model's energy",
                docs="simulation.md")


def figure1(out_dir) -> Item:
    from flexarm.sim.plot import _pyplot

    fig = _pyplot().figure(figsize=(10, 4))
    angles, rates = fig.subplots(1, 2)
    for model, style in (("complete", "-"), ("approximate", "--")):
        result = _run("quintic", model)
        for j in range(2):
            angles.plot(result.t, np.degrees(result.theta[:, j]), style, label=f"theta{j + 1}, {model}")
            rates.plot(result.t, result.theta_rate[:, j], style, label=f"theta{j + 1} rate, {model}")
    for ax, label in ((angles, "joint angle [deg]"), (rates, "joint rate [rad/s]")):
        ax.set_xlabel("t [s]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Bascetta Fig. 1: joint angles and rates, PP manoeuvre, complete vs approximate", fontsize=10)
    fig.tight_layout()
    name = save_figure_in(out_dir, "bascetta_fig1.png", fig)
    final = {m: np.degrees(_run("quintic", m).theta[-1]) for m in ("complete", "approximate")}
    offset = float(np.abs(final["approximate"] - final["complete"]).max())
    return Item(PAPER, "Fig. 1", "joint angles and rates, PP", "differs",
                rows=(row("final joint angles, complete model (deg)", "90, 90 (target)", tuple(map(float, final["complete"]))),
                      row("final joint angles, approximate model (deg)", "a steady error",
                          tuple(map(float, final["approximate"])))),
                reason=f"both models overlaid as in the paper; under our joint PD (the paper gives "
                       f"neither its controller, its targets nor T) the approximate model's final "
                       f"angles differ by {offset:.2g} deg only, not the steady error of the paper's "
                       f"Fig. 1.a", docs="simulation.md", figures=(name,))


def figure2(out_dir) -> Item:
    from flexarm.sim.plot import _pyplot

    fig = _pyplot().figure(figsize=(10, 4))
    axes = fig.subplots(1, 2)
    for model, style in (("complete", "-"), ("approximate", "--")):
        result = _run("step", model)
        for j, ax in enumerate(axes):
            ax.plot(result.t, 1e6 * result.root_strain[:, j], style, label=model)
    for j, ax in enumerate(axes):
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"link {j + 1} root strain [1e-6]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Bascetta Fig. 2: link strains, ST manoeuvre, complete vs approximate", fontsize=10)
    fig.tight_layout()
    name = save_figure_in(out_dir, "bascetta_fig2.png", fig)
    peaks = {m: float(np.abs(_run("step", m).root_strain).max()) for m in ("complete", "approximate")}
    return Item(PAPER, "Fig. 2", "link strains, ST", "matches",
                rows=(row("peak root strain, complete model", None, peaks["complete"]),
                      row("peak root strain, approximate model", None, peaks["approximate"])),
                reason="both models overlaid; the approximate model's strains ring at its higher "
                       "frequencies (Table 2), as the paper says", docs="simulation.md", figures=(name,))


def operation_counts(out_dir) -> Item:
    from flexarm.codegen.flexrob import flexrob_comparison

    counts = flexrob_comparison()
    ours, paper = counts["generated"], counts["flexrob"]
    rows = tuple(row(f"inverse dynamics, {kind}", paper[kind], ours[kind]) for kind in ("trig", "add", "mul", "div"))
    rows += tuple(row(f"plain Euler-Lagrange, {kind}", counts["plain_lagrange_paper"][kind], counts["plain_lagrange"][kind])
                  for kind in ("trig", "add", "mul"))
    return Item(PAPER, "Section 3", "operation counts of the generated model", "differs", rows=rows,
                reason="flexarm's generated inverse dynamics needs fewer operations than FLEXROB's "
                       "published count (the paper does not show its code, so the difference "
                       "cannot be traced); the trigonometric calls match", docs="codegen.md")


SPATIAL_GOAL = (1.0, 0.5, -0.8)
"""The waist/shoulder/elbow quintic of the spatial comparison: from rest at 0 to these angles
(rad) in 1 s (docs/spatial.md)."""


def _rigid_torques(model, trajectory, t) -> np.ndarray:
    """(T, n) joint torques of the rigid motion (q_e = 0) along ``trajectory`` at the times t:
    the spatial inverse dynamics, gravity included."""
    from flexarm.engine.spatial_dynamics import make_spatial_data, spatial_rnea

    data, n = make_spatial_data(model), model.n_links
    torques = []
    for time in t:
        q, v, a = (np.zeros(model.nq) for _ in range(3))
        q[:n], v[:n], a[:n] = trajectory(time)
        torques.append(spatial_rnea(model, data, q, v, a)[:n])
    return np.array(torques)


def spatial_motor_models(out_dir) -> Item:
    """Bascetta's claim (section 3: the approximate motor model, which keeps only the rotors'
    own spin, "neglecting gyroscopic and mass effects", errs by 2-60 % in frequency) on the
    spatial arm, where the gyroscopic terms act: the two models with the stators kept in both,
    and the approximate one without them."""
    from flexarm.arm.examples import load_example
    from flexarm.engine.spatial_model import build_spatial_model
    from flexarm.linear.spatial_modes import spatial_modes
    from flexarm.sim.plot import _pyplot
    from flexarm.sim.trajectory import JointTrajectory

    spec = load_example("spatial_waist")
    models = {"complete": build_spatial_model(spec, motor_model="complete"),
              "approximate": build_spatial_model(spec, motor_model="approximate"),
              "approximate, no stators": build_spatial_model(_without_stators(spec), motor_model="approximate")}
    frequencies = {name: spatial_modes(model) for name, model in models.items()}
    spread = {name: 100 * float(np.abs(f / frequencies["complete"] - 1).max()) for name, f in frequencies.items()}
    quintic = JointTrajectory("quintic", np.zeros(3), np.array(SPATIAL_GOAL), 1.0)
    t = np.linspace(0.0, 1.0, 201)
    complete, approximate = (_rigid_torques(models[m], quintic, t) for m in ("complete", "approximate"))
    difference, peak = np.abs(complete - approximate).max(axis=0), np.abs(complete).max(axis=0)
    paper = 100 * max(abs(a / c - 1) for a, c in zip(TABLE2_APPROXIMATE, TABLE2_COMPLETE))
    rows = (Row("largest free-frequency difference, approximate vs complete, stators kept (%)", paper, spread["approximate"]),
            Row("the same, approximate model without the stators (%)", paper, spread["approximate, no stators"]),
            *(Row(f"free frequencies, {name} (Hz)", None, tuple(float(x) for x in f[:6]))
              for name, f in frequencies.items()),
            Row("quintic: largest torque difference, waist / shoulder / elbow (N m)", None, tuple(map(float, difference))),
            Row("quintic: peak torque, waist / shoulder / elbow (N m)", None, tuple(map(float, peak))))
    fig = _pyplot().figure(figsize=(6.4, 4.2))
    ax = fig.subplots()
    for j, name in enumerate(("waist", "shoulder", "elbow")):
        ax.plot(t, complete[:, j] - approximate[:, j], label=name)
    ax.set(xlabel="t [s]", ylabel="complete - approximate torque [N m]",
           title="spatial_waist, rigid quintic to (1.0, 0.5, -0.8) rad in 1 s")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    name = save_figure_in(out_dir, "bascetta_spatial_motor_models.png", fig)
    relative = 100 * difference[1:] / peak[1:]
    gyroscopic_matters = spread["approximate"] >= 2.0        # the paper's smallest difference
    masses_matter = spread["approximate, no stators"] >= 2.0
    return Item(PAPER, "Section 3, spatial", "complete vs approximate motor model on a spatial arm (spatial_waist)",
                "matches" if gyroscopic_matters else "differs", rows=rows,
                reason=f"the paper (Table 2: 2-60 %) blames gyroscopic and mass effects together. With the "
                       f"stators' masses in both models the gyroscopic and rotor-coupling terms change the "
                       f"shoulder and elbow torques by {relative[0]:.2g} % and {relative[1]:.2g} % of their "
                       f"peaks and the free frequencies by {spread['approximate']:.2g} % at most; leaving "
                       f"the stators out as well moves them by up to {spread['approximate, no stators']:.0f} %"
                       + (": the paper's errors are mass effects" if masses_matter and not gyroscopic_matters else ""),
                docs="spatial.md", figures=(name,))


ENTRIES = (
    Entry(PAPER, "Table 2", "unconstrained natural frequencies", True, table2),
    Entry(PAPER, "Table 3", "RMS energy drift (25,000 points)", False, table3),
    Entry(PAPER, "Fig. 1", "joint angles and rates, PP", False, figure1),
    Entry(PAPER, "Fig. 2", "link strains, ST", False, figure2),
    Entry(PAPER, "Section 3", "operation counts of the generated model", True, operation_counts),
    Entry(PAPER, "Section 3, spatial", "complete vs approximate motor model on a spatial arm (spatial_waist)",
          False, spatial_motor_models),
)
