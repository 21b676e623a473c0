"""The run in segments (flexarm.sim.segments): the planner's grids against a plain per-segment
construction, and batches of segments that change nothing but the number of compiled calls."""

import numpy as np
import pytest

from flexarm.arm.examples import load_example
from flexarm.arm.spec import loads_arm
from flexarm.control.plan import plan_run
from flexarm.engine.model import build_model
from flexarm.sim import segments
from flexarm.sim.segments import plan_segments, progress_points
from flexarm.sim.simulate import output_times, simulate
from flexarm.sim.trajectory import JointTrajectory


def grids_one_by_one(t_out, cuts):
    """Each segment's grid built on its own: its start, the output times strictly inside, its
    end (the definition the planner lays end to end)."""
    edges = [t_out[0], *cuts, t_out[-1]]
    return [np.array([a, *t_out[(t_out > a) & (t_out < b)], b]) for a, b in zip(edges, edges[1:])]


@pytest.mark.parametrize("t_end, dt_out, cuts", [
    (1.0, 0.1, [0.25, 0.5, 0.75]),            # cuts on and off the output grid
    (1.0, 0.1, [0.3]),                        # a cut on an output time
    (0.95, 0.1, []),                          # t_end off the grid: the last row is t_end itself
    (2.0, 0.5, [0.1, 0.2, 0.3, 1.75]),        # several segments between two output times
])
def test_the_planned_grids_are_the_segments_laid_end_to_end(t_end, dt_out, cuts):
    t_out = output_times(t_end, dt_out)
    plan = plan_segments(t_out, cuts)
    expected = grids_one_by_one(t_out, cuts)
    assert plan.offsets.size == len(expected) + 1
    for s, grid in enumerate(expected):
        np.testing.assert_array_equal(plan.grids[plan.offsets[s]: plan.offsets[s + 1] + 1], grid)
    # the output points are exactly the output times, once each, in order
    np.testing.assert_array_equal(plan.grids[plan.output], t_out)


def test_cuts_a_rounding_error_apart_or_at_the_ends_are_merged():
    t_out = output_times(1.0, 0.25)
    plan = plan_segments(t_out, [0.5, 0.5 + 1e-15, 1e-16, 1.0 - 1e-15])
    assert plan.offsets.size == 3                    # one cut: 0.5
    np.testing.assert_array_equal(plan.grids, [0.0, 0.25, 0.5, 0.75, 1.0])


def test_progress_points_are_the_fortieths_of_the_run():
    points = progress_points(2.0)
    assert len(points) == 39 and points[0] == pytest.approx(0.05) and points[-1] == pytest.approx(1.95)


@pytest.fixture(scope="module")
def damaren():
    return build_model(load_example("damaren1998"))


@pytest.mark.parametrize("kind, method", [("joint-pd", "auto"), ("mu-tip", "auto"),
                                          ("joint-pd", "dopri5"), ("mu-tip", "radau")])
def test_batches_of_segments_change_nothing_but_the_calls(damaren, monkeypatch, kind, method):
    # one segment per compiled call (a batch budget of one step) against the whole run in a
    # few calls: the same restarts, so the same rows to the last bit and the same step count
    plan = plan_run(damaren, profile="cycloidal", to=np.radians([45.0, 45.0]), duration=1.0,
                    t_end=2.0, controller=kind)
    settings = dict(plan.settings, method=method)
    batched = simulate(damaren, plan.trajectory, plan.controller, **settings)
    monkeypatch.setattr(segments, "FIRST_BATCH_STEPS", 1)
    monkeypatch.setattr(segments, "BATCH_S", 0.0)
    single = simulate(damaren, plan.trajectory, plan.controller, **settings)
    for name in ("q", "v", "tau", "work", "dissipated", "tip_xy"):
        assert np.array_equal(getattr(batched, name), getattr(single, name)), name
    assert batched.meta["steps"] == single.meta["steps"]
    assert batched.meta["method_changes"] == single.meta["method_changes"]


def test_a_divergence_inside_a_batch_stops_where_segment_by_segment_would(monkeypatch):
    # the spin-up beam without geometric stiffening passes twice its length near t = 9.5 s
    # (Kane, Ryan & Banerjee 1987); a batch that runs past it keeps the rows up to the first
    # beyond and counts the steps of the segments up to it, as one segment per call does
    model = build_model(loads_arm("[[link]]\nlength = 10.0\nEI = 1.4e4\nmass = 12.0\nmodes = 3\n"),
                        geometric_stiffening=False)
    spin = JointTrajectory("spinup", np.zeros(1), np.array([6.0]), 15.0)
    batched = simulate(model, spin, t_end=20.0, dt_out=0.05, prescribed=[0])
    monkeypatch.setattr(segments, "FIRST_BATCH_STEPS", 1)
    monkeypatch.setattr(segments, "BATCH_S", 0.0)
    single = simulate(model, spin, t_end=20.0, dt_out=0.05, prescribed=[0])
    assert batched.status.startswith("diverged at t = 9.")
    assert batched.status == single.status and batched.meta["steps"] == single.meta["steps"]
    assert np.array_equal(batched.q, single.q) and batched.t[-1] == single.t[-1]
