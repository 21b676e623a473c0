"""Prescribed base motion (docs/dynamics.md section 13): the base frame's pose, rates and
accelerations in the world at time t, from an arm file's ``[base.motion]``.

The recursions read the base state from the head of their workspace (``BASE_*`` slots of
:mod:`flexarm.engine.layout`), where gravity enters: the base angle starts the chain of link
angles, its rate and acceleration start the angular recursion, its linear acceleration adds to
the root acceleration ``-g``. A zero block is a fixed base.

    evaluate_base(shapes, knots, splines, counts, t, out)   -> None   (compiled)
    base_to_world(base, tips)                               -> None   (compiled, in place)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flexarm.arm.spec import BaseMotion, MotionChannel
from flexarm.errors import ModelError
from flexarm.engine.layout import (BASE_ANGLE, BASE_AX, BASE_STATE, BASE_STATE_SIZE, BASE_VX,
                                   BASE_VY, BASE_W, BASE_X, BASE_Y)
from flexarm.engine.tables import interval_of
from flexarm.jit import njit

__all__ = ["BaseState", "BaseMotionArgs", "pack_base_motion", "base_state", "evaluate_base",
           "write_base_state", "base_to_world", "FIXED_BASE"]

CHANNELS = ("x", "y", "angle")       # in the order of the BASE_X, BASE_Y, BASE_ANGLE slots


class BaseState(NamedTuple):
    """The base frame at one instant (world): ``position = (x, y, angle)`` (m, m, rad), its rate
    ``velocity`` and its ``acceleration``, each (3,)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def packed(self) -> np.ndarray:
        """The (BASE_STATE_SIZE,) block the kernels read."""
        return np.concatenate([np.asarray(part, float).reshape(3) for part in self])


FIXED_BASE = BaseState(np.zeros(3), np.zeros(3), np.zeros(3))


class BaseMotionArgs(NamedTuple):
    """A BaseMotion packed for :func:`evaluate_base` (per channel x, y, angle)."""

    shapes: np.ndarray    # (3, 6) start, velocity, acceleration, amplitude, omega (rad/s), phase
    knots: np.ndarray     # (3, K) table times, padded
    splines: np.ndarray   # (3, K, 4) cubic on [knots[i], knots[i+1]], powers 3..0 of t - knots[i]
    counts: np.ndarray    # (3,) int64 knots of each table (0: the channel has none)
    moving: bool          # False: a fixed base (every coefficient zero)


def _pack_channel(channel: MotionChannel):
    """(shape coefficients (6,), knots, spline coefficients (k - 1, 4)) of one channel."""
    omega = 2.0 * np.pi * channel.frequency
    shape = np.array([channel.start, channel.velocity, channel.acceleration, channel.amplitude,
                      omega, channel.phase])
    if channel.times is None:
        return shape, np.zeros(0), np.zeros((0, 4))
    from scipy.interpolate import CubicSpline
    spline = CubicSpline(channel.times, channel.values, bc_type="clamped")
    return shape, np.asarray(channel.times, float), spline.c.T.copy()


def pack_base_motion(motion: BaseMotion | None) -> BaseMotionArgs:
    """The packed profile of ``motion`` (None: a fixed base)."""
    if motion is not None and not isinstance(motion, BaseMotion):
        raise ModelError(f"base_motion {motion!r}: expected a flexarm.arm.spec.BaseMotion or None")
    channels = [MotionChannel()] * 3 if motion is None else [getattr(motion, c) for c in CHANNELS]
    parts = [_pack_channel(c) for c in channels]
    k = max(1, max(p[1].size for p in parts))
    shapes = np.array([p[0] for p in parts])
    knots = np.zeros((3, k))
    splines = np.zeros((3, k, 4))
    counts = np.zeros(3, dtype=np.int64)
    for c, (_, times, coefficients) in enumerate(parts):
        counts[c] = times.size
        knots[c, :times.size] = times
        splines[c, :coefficients.shape[0]] = coefficients
    moving = bool(np.any(shapes) or np.any(counts))
    return BaseMotionArgs(shapes, knots, splines, counts, moving)


@njit(cache=True)
def _table(knots, splines, count, t):
    """Value, rate and acceleration of a clamped spline table at t (held outside it)."""
    if t <= knots[0]:
        return splines[0, 3], 0.0, 0.0
    if t >= knots[count - 1]:
        last = splines[count - 2]
        h = knots[count - 1] - knots[count - 2]
        return ((last[0] * h + last[1]) * h + last[2]) * h + last[3], 0.0, 0.0
    i = interval_of(knots, count, t)
    c = splines[i]
    h = t - knots[i]
    return (((c[0] * h + c[1]) * h + c[2]) * h + c[3], (3.0 * c[0] * h + 2.0 * c[1]) * h + c[2],
            6.0 * c[0] * h + 2.0 * c[1])


@njit(cache=True)
def evaluate_base(shapes, knots, splines, counts, t, out):
    """The base state at time t into out (BASE_STATE_SIZE,): for each channel c (x, y, angle),
    ``c(t) = start + v t + a t^2/2 + A sin(omega t + phase)`` plus its table, and their rates
    and accelerations (slots BASE_X + c, BASE_VX + c, BASE_AX + c)."""
    for c in range(3):
        start, v, a, amplitude, omega, phase = shapes[c]
        sine = amplitude * np.sin(omega * t + phase)
        value = start + v * t + 0.5 * a * t * t + sine
        rate = v + a * t + amplitude * omega * np.cos(omega * t + phase)
        accel = a - omega * omega * sine
        if counts[c] > 0:
            tv, tr, ta = _table(knots[c], splines[c], counts[c], t)
            value += tv
            rate += tr
            accel += ta
        out[BASE_X + c] = value
        out[BASE_VX + c] = rate
        out[BASE_AX + c] = accel


def base_state(motion: BaseMotion | None, t: float) -> BaseState:
    """The base frame of ``motion`` at time ``t`` (s); FIXED_BASE for None."""
    packed = pack_base_motion(motion)
    out = np.zeros(BASE_STATE_SIZE)
    evaluate_base(packed.shapes, packed.knots, packed.splines, packed.counts, float(t), out)
    return BaseState(out[BASE_X:BASE_X + 3].copy(), out[BASE_VX:BASE_VX + 3].copy(),
                     out[BASE_AX:BASE_AX + 3].copy())


def write_base_state(work: np.ndarray, base: BaseState | None) -> None:
    """Write ``base`` (None: a fixed base) into the head of a kernel workspace."""
    if base is None:
        block = np.zeros(BASE_STATE_SIZE)
    elif isinstance(base, BaseState):
        block = base.packed()
    else:
        raise ModelError(f"base {base!r}: expected a BaseState (flexarm.engine.base_motion) or None")
    if not np.all(np.isfinite(block)):
        raise ModelError(f"base {block.tolist()!r}: expected finite position, velocity and "
                         f"acceleration")
    work[BASE_STATE:BASE_STATE + BASE_STATE_SIZE] = block


@njit(cache=True)
def base_to_world(base, tips):
    """Tip rows (x, y, x', y') in the base frame -> world, in place, for the base state ``base``
    (BASE_STATE_SIZE,): p = P + R p_b, v = V + R v_b + w k x R p_b."""
    c = np.cos(base[BASE_ANGLE])
    s = np.sin(base[BASE_ANGLE])
    w = base[BASE_W]
    for i in range(tips.shape[0]):
        rx = c * tips[i, 0] - s * tips[i, 1]
        ry = s * tips[i, 0] + c * tips[i, 1]
        vx = c * tips[i, 2] - s * tips[i, 3]
        vy = s * tips[i, 2] + c * tips[i, 3]
        tips[i, 0] = base[BASE_X] + rx
        tips[i, 1] = base[BASE_Y] + ry
        tips[i, 2] = base[BASE_VX] + vx - w * ry
        tips[i, 3] = base[BASE_VY] + vy + w * rx
