"""flexarm reproduce: the report lists every registered item with a status, and the measures it
uses hold against independent computations."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest

from flexarm.cli.main import main
from flexarm.errors import OptionError
from flexarm.studies import reproduce as rp


def cli(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def test_every_item_is_registered_once_per_paper():
    keys = [(e.paper, e.key) for e in rp.ITEMS()]
    assert len(keys) == len(set(keys))
    assert {paper for paper, _ in keys} == {"morris1995", "damaren1998", "bascetta"}
    with pytest.raises(OptionError, match="expected one of morris1995"):
        rp.items_for("smith2020")


def test_quick_damaren_report_lists_every_item_with_a_status(tmp_path):
    rc, out, err = cli("reproduce", "damaren1998", "--out", str(tmp_path / "r"), "--quick")
    assert rc == 0, err
    entries = rp.items_for("damaren1998")
    progress = [line for line in err.splitlines() if line.startswith("flexarm: reproduce [")]
    assert len(progress) == len(entries)                      # a line per item
    markdown = (tmp_path / "r" / "report.md").read_text()
    html = (tmp_path / "r" / "report.html").read_text()
    for entry in entries:
        assert f"{entry.key}: {entry.title}" in markdown and entry.title in html
    assert "Figs. 7-8" in out and "not run (quick)" in out
    # Fig. 2's bound (J_alpha < 0.01 for m_t/m_l >= 10) is met, and its figure is beside the page
    assert "| Fig. 2: J_alpha vs tip mass ratio | matches |" in markdown
    assert (tmp_path / "r" / "damaren_fig2.png").stat().st_size > 10_000
    assert "damaren_fig2.png" in html


def test_a_missing_dependency_makes_an_item_not_yet_reproducible(tmp_path, monkeypatch):
    def needs_a_package(out_dir):
        raise ImportError("No module named 'symengine'")

    entry = rp.Entry("bascetta", "Section 3", "operation counts", True, needs_a_package)
    monkeypatch.setattr(rp, "ITEMS", lambda: (entry,))
    items = rp.reproduce("all", tmp_path)
    assert items[0].status == "not yet reproducible" and "symengine" in items[0].reason


def test_complete_energy_along_a_complete_run_is_the_run_s_own_energy():
    from flexarm.studies import reproduce_bascetta as b

    run = b._run("quintic", "complete")
    # the energy kernel at each stored state against the integrator's recorded energy
    np.testing.assert_allclose(b.complete_energy_along(run), run.total_energy, rtol=1e-12, atol=1e-14)
    # the paper's e_E of an exact balance is the round-off: below 1e-10 %
    assert np.abs(b.paper_energy_error(run.total_energy, run.work)).max() < 1e-10


def test_large_deflection_item_meets_the_elastica_with_eight_segments(tmp_path):
    from flexarm.studies import reproduce_morris as m

    item = m.large_deflection(tmp_path)
    errors = {r.quantity: abs(r.difference) for r in item.rows}
    for load in m.ELASTICA_LOADS:
        # the exact elastica (shooting on the beam ODE) against the engine's static equilibrium:
        # one floating frame over-predicts the 35 % sag by > 10 % (quadratic foreshortening),
        # 8 welded segments meet issue 17's 0.1 %, and each doubling gains > 6x (third order)
        one, four, eight = (errors[f"{load}: flexarm, {n} segment{'s' * (n > 1)}, tip sag (m)"] for n in (1, 4, 8))
        assert one > 0.1 and eight < 1e-3 and four / eight > 6.0
        # linear theory is exactly one frame's small-angle answer without foreshortening: > 10 % off
        assert errors[f"{load}: linear theory (eq. 3), tip sag (m)"] > 0.1
    assert item.status == "matches" and (tmp_path / item.figures[0]).stat().st_size > 10_000


def test_spatial_motor_model_item_separates_gyroscopic_from_mass_effects(tmp_path):
    from flexarm.studies import reproduce_bascetta as b

    item = b.spatial_motor_models(tmp_path)
    rows = {r.quantity: r.flexarm for r in item.rows}
    waist, shoulder, elbow = rows["quintic: largest torque difference, waist / shoulder / elbow (N m)"]
    # joint 1's rotor turns on the fixed base: both models give it the same energy, so the waist
    # torques agree to round-off; the shoulder's and elbow's rotors ride on the turning waist, so
    # the complete model's coupling terms do change their torques
    assert abs(waist) < 1e-12 and shoulder > 1e-6 and elbow > 1e-6
    kept = rows["largest free-frequency difference, approximate vs complete, stators kept (%)"]
    dropped = rows["the same, approximate model without the stators (%)"]
    # the status follows the numbers: below the paper's smallest difference (2 %) with the
    # stators kept -> 'differs', and the stators' masses account for the paper's size of effect
    assert item.status == ("matches" if kept >= 2.0 else "differs")
    assert dropped > 10 * max(kept, 0.1)
    assert f"{dropped:.0f} %" in item.reason
