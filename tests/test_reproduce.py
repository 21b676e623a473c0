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
