"""Export of a :class:`~flexarm.linear.LinearModel`: python-control ``StateSpace``, ``.npz`` and
MATLAB ``.mat`` (written atomically)."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from flexarm.files import atomic_write
from flexarm.errors import FlexarmError

if TYPE_CHECKING:
    from flexarm.linear.state_space import LinearModel


class MissingDependencyError(FlexarmError, ImportError):
    """An optional package (python-control) is needed for this call but is not installed."""


def to_control(lin: LinearModel):
    """The model as a python-control ``StateSpace`` with state/input/output names.

    Raises
    ------
    MissingDependencyError
        python-control is not installed (``pip install control``; optional dependency).
    """
    try:
        import control
    except ImportError:
        raise MissingDependencyError("python-control is not installed: `pip install control` "
                                     "(needed only for to_control; use save_npz/save_mat otherwise)") from None
    return control.ss(lin.A, lin.B, lin.C, lin.D, states=list(lin.state_names),
                      inputs=list(lin.input_names), outputs=list(lin.output_names))


_ARRAYS = ("A", "B", "C", "D", "M", "K", "damping", "K_gravity", "input_matrix", "C_q", "C_v",
           "q_bar", "theta_rad", "tau_bar", "y_bar", "residual")
_NAMES = ("state_names", "input_names", "output_names", "outputs", "q_names")


def _export_dict(lin: LinearModel) -> dict:
    out = {k: np.asarray(getattr(lin, k), dtype=float) for k in _ARRAYS}
    for k in _NAMES:
        out[k] = np.array(list(getattr(lin, k)), dtype=str)
    out["equilibrium"] = np.array(lin.equilibrium)
    out["mu"] = np.array(float(lin.mu))
    return out


def save_npz(lin: LinearModel, path) -> None:
    """Write A, B, C, D, the names (string arrays) and the operating point to ``.npz``, atomically."""
    payload = _export_dict(lin)

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **payload)

    atomic_write(path, write, "path", (".npz",))


def load_npz(path) -> LinearModel:
    """Read a :func:`save_npz` file back into a LinearModel."""
    from flexarm.linear.state_space import LinearModel  # deferred: state_space imports this module

    with np.load(os.fspath(path), allow_pickle=False) as f:
        kw = {k: np.array(f[k]) for k in _ARRAYS}
        kw.update({k: tuple(str(s) for s in f[k]) for k in _NAMES})
        kw["equilibrium"] = str(f["equilibrium"])
        kw["mu"] = float(f["mu"])
    return LinearModel(**kw)


def save_mat(lin: LinearModel, path) -> None:
    """Write a MATLAB ``.mat`` (scipy.io.savemat) with A, B, C, D, the names as cell arrays of
    strings (state_names, input_names, output_names, ...) and the operating point, atomically."""
    import scipy.io

    payload = {k: np.asarray(getattr(lin, k), dtype=float) for k in _ARRAYS}
    for k in _NAMES:
        cell = np.empty((len(getattr(lin, k)), 1), dtype=object)
        for i, s in enumerate(getattr(lin, k)):
            cell[i, 0] = s
        payload[k] = cell
    payload["equilibrium"] = lin.equilibrium
    payload["mu"] = float(lin.mu)

    def write(tmp):
        with open(tmp, "wb") as fh:
            scipy.io.savemat(fh, payload, oned_as="column")

    atomic_write(path, write, "path", (".mat",))
