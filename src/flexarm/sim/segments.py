"""A run in segments, and batches of segments per compiled call.

The integrator restarts where the reference jumps (its breakpoints), at a digital controller's
ticks and at 39 progress points (t_end k / 40, always there, so that a run does not depend on
who watches it). :func:`plan_segments` lays every segment's integration grid end to end in one
array; a compiled integrator (:func:`over_segments`, inlined into each) runs a batch of segments
in one call, restarting exactly as a call per segment would, and :func:`run_segments` is the
Python driver over the batches: the progress, the wall-clock budget and the divergence check
between them, and the digital controller at its ticks (a batch is one segment then).

A batch ends after the segment in which it has spent ``soft_steps`` steps: the first batch is
one segment (:data:`FIRST_BATCH_STEPS`), later ones take the steps the run took in about
:data:`BATCH_S` seconds, so that a long run reports its progress and meets its wall-clock budget
a few times a second, and a short one costs two or three calls.
"""

from __future__ import annotations

import time
from typing import Callable, NamedTuple

import numpy as np

from flexarm.jit import njit
from flexarm.sim.dopri5 import STATUS_OK

__all__ = ["Segments", "plan_segments", "over_segments", "one_segment_at_a_time",
           "run_segments", "progress_points", "STATUS_DIVERGED", "STATUS_WALL"]

STATUS_DIVERGED = 10      # a link's deflection left the model's range (checked on the rows)
STATUS_WALL = 11          # the wall-clock budget is spent (checked between batches)

PROGRESS_CHUNKS = 40
FIRST_BATCH_STEPS = 1     # the first batch: one segment
BATCH_S = 0.25


class Segments(NamedTuple):
    """Every segment's integration grid, end to end (:func:`plan_segments`): segment s
    integrates over grids[offsets[s]:offsets[s + 1] + 1], so that its start is the grid point
    and the row of the segment before's end."""
    grids: np.ndarray     # (total,)
    offsets: np.ndarray   # (count + 1,) int64; offsets[count] = total - 1
    output: np.ndarray    # (total,) bool: the points that are output times (all but the
    #                       segment ends that fall between them)


def progress_points(t_end: float) -> tuple:
    """The restart points between which progress is reported: t_end k / 40, k = 1..39."""
    return tuple(np.linspace(0.0, t_end, PROGRESS_CHUNKS + 1)[1:-1].tolist())


def plan_segments(t_out: np.ndarray, breakpoints) -> Segments:
    """Split the output grid ``t_out`` at ``breakpoints`` (each segment restarts there).

    Cuts closer than 1e-12 (relative) to one another or to the ends are merged, so that no
    segment is a rounding error long. A segment's grid is its start, the output times inside
    and its end (an output time or not)."""
    t0, t1 = float(t_out[0]), float(t_out[-1])
    cuts = []
    for b in sorted(map(float, breakpoints)):
        close = 1e-12 * max(1.0, abs(b))
        if t0 + close < b < t1 - close and (not cuts or b - cuts[-1] > close):
            cuts.append(b)
    edges = np.array([t0, *cuts, t1])
    # the output times inside segment s: t_out[first[s]:stop[s]]; its end one of them, or
    # ("between") a point of its own, inserted into the grid after them
    first = np.searchsorted(t_out, edges[:-1], "right")
    stop = np.searchsorted(t_out, edges[1:], "right")
    between = ~((stop > first) & (t_out[np.maximum(stop - 1, 0)] == edges[1:]))
    offsets = np.concatenate([[0], stop - 1 + np.cumsum(between)]).astype(np.int64)
    inserted_at = stop[between]
    grids = np.insert(t_out, inserted_at, edges[1:][between])
    output = np.ones(grids.size, dtype=np.bool_)
    output[inserted_at + np.arange(inserted_at.size)] = False
    return Segments(grids, offsets, output)


def _over_segments(integrate_one, args, x0, grids, offsets, first, last, rtol, atol, max_steps,
                   soft_steps, rows, work, counts):
    """Run segments first..last - 1 of a plan (:class:`Segments`) from x0, each by
    ``integrate_one(args, x0, grid, rtol, atol, max_steps, x_out, work)`` (a driver loop's
    arguments and returns) with the state the one before ended on, as a call per segment would.

    ``rows`` (total, nx): the state at every grid point, written (a segment's first row is the
    one before's last, written again with the same state); ``counts`` (count, 2) int64:
    each segment's rows written and steps (accepted + rejected). Stops after a segment whose
    status is not STATUS_OK, or after the one in which the batch has spent ``soft_steps`` steps.
    Returns (status, the last segment run, the time its integration reached)."""
    x = x0
    spent = 0
    reached = grids[offsets[first]]
    for s in range(first, last):
        a, b = offsets[s], offsets[s + 1] + 1
        status, written, accepted, rejected, reached = integrate_one(
            args, x, grids[a:b], rtol, atol, max_steps - spent, rows[a:b], work)
        counts[s, 0] = written
        counts[s, 1] = accepted + rejected
        spent += accepted + rejected
        if status != STATUS_OK or spent >= soft_steps:
            return status, s, reached
        x = rows[b - 1]
    return STATUS_OK, last - 1, reached


over_segments = njit(inline="always")(_over_segments)


def one_segment_at_a_time(integrate_one):
    """A batched integrator (the compiled ones' arguments and returns) over a Python one that
    integrates a segment (SciPy's BDF), by the same loop as :func:`over_segments`."""
    def integrate(args, x0, grids, offsets, first, last, rtol, atol, max_steps, soft_steps, rows,
                  work, counts):
        return _over_segments(integrate_one, args, x0, grids, offsets, first, last, rtol, atol,
                              max_steps, soft_steps, rows, work, counts)
    return integrate


class Outcome(NamedTuple):
    """What :func:`run_segments` returns."""
    rows: np.ndarray          # (nt, nx) the state at the output times t_out[:nt]
    torques: list             # the digital controller's runs: the torques' blocks, in order
    steps: int                # accepted + rejected
    status: int
    reached: float            # where the integration stopped (the end, on status OK)
    beyond: tuple | None      # (time, link, ratio, row) of the first row past the deflection limit
    wall_s: float             # the run's wall and CPU seconds, less a compile during it
    cpu_s: float
    jit_s: float              # that compile's wall seconds (Radau, first needed mid-run)


def run_segments(integrate, args, x0: np.ndarray, t_out: np.ndarray, breakpoints, rtol, atol,
                 max_steps: int, work, first_beyond: Callable, progress=None,
                 max_wall_s: float = np.inf, ticks=(), hold=None, torques_at=None) -> Outcome:
    """Integrate from x0 at t_out[0] to t_out[-1] in segments cut at ``breakpoints``, the
    progress points and ``ticks``, in batches (see the module docstring).

    ``integrate``: a batched integrator (:func:`over_segments`' arguments) and ``work`` its
    carry or workspace; ``first_beyond(times, rows)``: the first row past the deflection limit,
    or None; ``progress(fraction)``: called between batches; ``hold(t, x)``: the digital
    controller, called at t_out[0] and at each tick, and ``torques_at(times, rows)`` its torques
    at a segment's rows (each batch is one segment when ``hold`` is given)."""
    started, started_cpu = time.perf_counter(), time.process_time()
    if progress is not None:
        progress(0.0)
    t_end = float(t_out[-1])
    plan = plan_segments(t_out, tuple(breakpoints) + progress_points(t_end) + tuple(ticks))
    count = plan.offsets.size - 1
    rows = np.empty((plan.grids.size, x0.size))
    counts = np.zeros((count, 2), dtype=np.int64)
    torques = []
    steps, status, reached, beyond, end = 0, STATUS_OK, float(t_out[0]), None, 1
    soft_steps, next_tick, x, first = FIRST_BATCH_STEPS, 0, x0, 0
    while first < count:
        start = plan.grids[plan.offsets[first]]
        if hold is not None and (next_tick == 0 or (next_tick <= len(ticks) and abs(
                start - ticks[next_tick - 1]) <= 1e-9)):
            hold(start, x)              # at t = 0 and at each tick
            next_tick += 1
            if not torques:             # at t = 0, under the controller's first output
                torques.append(torques_at(np.array([start]), x[None, :]))
        last = first + 1 if hold is not None else count
        status, stopped, reached = integrate(args, x, plan.grids, plan.offsets, first, last, rtol,
                                             atol, max_steps - steps, soft_steps, rows, work,
                                             counts)
        # the batch's new rows: [end, stop) (row 0, x0 at t_out[0], is not checked)
        stop = plan.offsets[stopped] + counts[stopped, 0]
        times, new_rows = _output_rows(plan, rows, end, stop)
        beyond = first_beyond(times, new_rows)
        if beyond is not None:          # keep the rows up to the first one beyond the limit
            stop = end + int(np.flatnonzero(plan.output[end:stop])[beyond[3]]) + 1
            stopped = int(np.searchsorted(plan.offsets, stop - 1, "left")) - 1
            status, times, new_rows = STATUS_DIVERGED, times[: beyond[3] + 1], new_rows[: beyond[3] + 1]
        steps += int(counts[first: stopped + 1, 1].sum())
        end = stop
        if hold is not None:            # torques now, while the held value is this segment's
            torques.append(torques_at(times, new_rows))
        if status != STATUS_OK:
            break
        first = stopped + 1
        x = rows[plan.offsets[first]]
        elapsed = time.perf_counter() - started
        if progress is not None:
            progress(plan.grids[plan.offsets[first]] / t_end)
        if elapsed > max_wall_s and first < count:
            status, reached = STATUS_WALL, float(plan.grids[plan.offsets[first]])
            break
        soft_steps = max(FIRST_BATCH_STEPS, int(steps * BATCH_S / max(elapsed, 1e-9)))
    jit_s = getattr(integrate, "jit_s", 0.0)
    wall = time.perf_counter() - started - jit_s
    cpu = time.process_time() - started_cpu - getattr(integrate, "jit_cpu_s", 0.0)
    return Outcome(_output_rows(plan, rows, 0, end)[1], torques, steps, status, reached, beyond,
                   wall, cpu, jit_s)


def _output_rows(plan: Segments, rows: np.ndarray, begin: int, end: int) -> tuple:
    """(times, states) of the output rows among the grid points [begin, end): views where every
    one is an output time (the segment ends are on the output grid), else copies."""
    output = plan.output[begin:end]
    if output.all():
        return plan.grids[begin:end], rows[begin:end]
    return plan.grids[begin:end][output], rows[begin:end][output]


