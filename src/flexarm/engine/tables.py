"""Compiled look-up in a sorted table, shared by the base motion's splines, the joint references'
sampled tables and the feedforward table.

    interval_of(times, count, t)   -> int i with times[i] < t <= times[i + 1]

A bisection written out: NumPy's ``searchsorted`` compiles its NaN-aware comparisons, and a
specialisation for each caller, on a fresh install's first run; and a cached kernel that calls it
makes every later process import Numba's array-math module, with all of scipy.linalg (about
0.1 s of CPU at each start-up).
"""

from __future__ import annotations

from flexarm.jit import njit

__all__ = ["interval_of"]


@njit(cache=True)
def interval_of(times, count, t):
    """The interval of t among the increasing ``times[:count]``: the i with times[i] < t <=
    times[i + 1], for times[0] < t <= times[count - 1] (NumPy's
    ``searchsorted(times[:count], t) - 1``)."""
    lo = 0
    hi = count
    while lo < hi:
        mid = (lo + hi) // 2
        if times[mid] < t:
            lo = mid + 1
        else:
            hi = mid
    return lo - 1
