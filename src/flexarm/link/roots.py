"""A bracketed scalar root finder for the beams' characteristic equations.

SciPy's ``brentq`` would do, but importing ``scipy.optimize`` costs about 0.33 s, most of a
process's start-up budget (issue 14: 0.4 s before integrating), and every model build needs the
mode roots. The equations here are smooth with a simple root in each bracket, so the Illinois
variant of regula falsi (superlinear, order about 1.44), with a bisection step whenever it stalls,
reaches the 1e-14 tolerance in a few tens of evaluations.
"""

from __future__ import annotations

import math
from typing import Callable

from flexarm.errors import ModelError

__all__ = ["bracketed_root"]

MAX_ITERATIONS = 200
"""Bisection alone halves a bracket of width pi to 1e-14 in 49 steps; 200 is never reached."""


def bracketed_root(f: Callable[[float], float], a: float, b: float, xtol: float = 1e-14) -> float:
    """A root of ``f`` in ``[a, b]``, where ``f(a)`` and ``f(b)`` differ in sign.

    Each step takes the false-position point of the bracket, halving the value at an end that is
    kept (Illinois), or the midpoint when the bracket did not at least halve over the last two
    steps. Stops when the bracket is narrower than
    ``xtol + 4 eps |x|`` or ``f`` is exactly zero.
    """
    fa, fb = float(f(a)), float(f(b))
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    if fa * fb > 0.0 or not (math.isfinite(fa) and math.isfinite(fb)):
        raise ModelError(f"no sign change of the characteristic function in [{a:g}, {b:g}]")
    width_two_ago = width = abs(b - a)
    for _ in range(MAX_ITERATIONS):
        if abs(b - a) <= xtol + 4.0 * 2.2e-16 * max(abs(a), abs(b)):
            break
        x = b - fb * (b - a) / (fb - fa)
        if not (min(a, b) < x < max(a, b)) or abs(b - a) > 0.5 * width_two_ago:
            x = 0.5 * (a + b)     # safeguard: bisect when false position stalls
        fx = float(f(x))
        if fx == 0.0:
            return x
        if fx * fb < 0.0:         # the root lies between b and x: b becomes the other end
            a, fa = b, fb
        else:                     # between a and x: a is kept, its weight halved (Illinois)
            fa *= 0.5
        b, fb = x, fx
        width_two_ago, width = width, abs(b - a)
    return b if abs(fb) <= abs(fa) else a
