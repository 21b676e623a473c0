"""The one check of every vector a user hands the engine: coordinates, rates, torques, joint
angles. Each is returned as a C-contiguous float64 array of the right size with finite entries,
or refused with an :class:`InputError` that names the parameter, the entry and what was expected.
"""

from __future__ import annotations

import math

import numpy as np

from flexarm.engine.model import Model
from flexarm.errors import ModelError, OptionError

__all__ = ["InputError", "vector", "joint_angles"]


class InputError(OptionError, ModelError):
    """A bad array argument (a ValueError; also a ModelError, as the engine raised before)."""


SHORT = 24
"""Vectors up to this size are checked entry by entry in Python (0.2-0.4 us at the engine's
sizes, against 1 us for NumPy's isfinite; no compiled kernel, so that a first run compiles one
function less)."""


def _first_nonfinite(x: np.ndarray) -> int:
    """Index of the first nan/inf entry of the vector x, -1 if all are finite."""
    if x.size <= SHORT:
        for i, value in enumerate(x.tolist()):
            if not math.isfinite(value):
                return i
        return -1
    bad = np.flatnonzero(~np.isfinite(x))
    return int(bad[0]) if bad.size else -1


def vector(model: Model, x, name: str, size: int | None = None) -> np.ndarray:
    """``x`` as a finite float64 vector of ``size`` entries (default ``model.nq``: then entry k
    is coordinate ``model.q_names[k]``; with ``size = n_links``, joint k + 1)."""
    size = model.nq if size is None else size
    try:
        arr = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(name, type(x).__name__, f"expected {size} numbers") from None
    if arr.ndim != 1 or arr.size != size:
        raise InputError(name, f"of shape {arr.shape}", f"expected shape ({size},)")
    k = _first_nonfinite(arr)
    if k >= 0:
        label = model.q_names[k] if size == model.nq else f"theta{k + 1}"
        raise InputError(f"{name}[{k}] ({label!r})", f"= {float(arr[k])!r}", "expected a finite number")
    return arr


def joint_angles(model: Model, theta, name: str = "theta") -> np.ndarray:
    """Joint angles (n_links,) in rad; None means the arm file's ``initial_theta`` (or zero)."""
    if theta is None:
        initial = model.spec.initial_theta
        return np.zeros(model.n_links) if initial is None else np.array(initial, dtype=float)
    try:
        flat = np.ravel(np.asarray(theta, dtype=float))
    except (TypeError, ValueError):
        raise InputError(name, type(theta).__name__, f"expected {model.n_links} joint angles (rad)") from None
    return vector(model, flat, name, model.n_links).copy()
