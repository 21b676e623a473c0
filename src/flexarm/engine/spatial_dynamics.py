"""Python API of the spatial engine (docs/spatial.md section 1): checked wrappers around the
compiled kernels of ``spatial_rnea``, ``spatial_forward_dynamics`` and ``spatial_energy``.

```python
model = build_spatial_model(spec)          # flexarm.engine.spatial_model
data = make_spatial_data(model)
spatial_rnea(model, data, q, v, a)         # M a + h(q, v) (gravity, K, D)
spatial_forward_dynamics(model, data, q, v, tau)
```
"""

from __future__ import annotations

import numpy as np

from flexarm.engine.dynamics import Energy
from flexarm.engine.inputs import vector
from flexarm.engine.spatial_energy import (spatial_energy_kernel, spatial_tip_jacobian_kernel,
                                           spatial_tip_pose_kernel)
from flexarm.engine.spatial_forward_dynamics import spatial_forward_dynamics_kernel
from flexarm.engine.spatial_layout import make_work
from flexarm.engine.spatial_model import SpatialModel
from flexarm.engine.spatial_rnea import spatial_mass_matrix_kernel, spatial_rnea_kernel
from flexarm.errors import ModelError

__all__ = ["SpatialData", "make_spatial_data", "spatial_rnea", "spatial_mass_matrix",
           "spatial_bias_forces", "spatial_forward_dynamics", "spatial_energy", "spatial_tip_pose",
           "spatial_tip_jacobian"]


class SpatialData:
    """Work arrays of one spatial model (one per thread of use): ``work`` (SpatialWork), ``M``
    (nq, nq), ``tau``, ``acc`` (nq,), ``energy`` (3,)."""

    def __init__(self, model: SpatialModel):
        self.work = make_work(model.n_links, max(model.max_elastic, 1))
        self.M = np.zeros((model.nq, model.nq))
        self.tau = np.zeros(model.nq)
        self.acc = np.zeros(model.nq)
        self.energy = np.zeros(3)


def make_spatial_data(model: SpatialModel) -> SpatialData:
    """A fresh workspace for ``model``."""
    return SpatialData(model)


def spatial_rnea(model: SpatialModel, data: SpatialData, q, v, a, gravity: bool = True) -> np.ndarray:
    """``M(q) a + h(q, v)`` (nq,): velocity terms, gravity (optional), ``K q + D v``."""
    q, v, a = vector(model, q, "q"), vector(model, v, "v"), vector(model, a, "a")
    spatial_rnea_kernel(model.arrays, data.work, q, v, a, bool(gravity), data.tau)
    return data.tau.copy()


def spatial_mass_matrix(model: SpatialModel, data: SpatialData, q) -> np.ndarray:
    """``M(q)`` (nq, nq)."""
    spatial_mass_matrix_kernel(model.arrays, data.work, vector(model, q, "q"), data.M)
    return data.M.copy()


def spatial_bias_forces(model: SpatialModel, data: SpatialData, q, v) -> np.ndarray:
    """``h(q, v)`` = inverse dynamics at zero acceleration, gravity on."""
    return spatial_rnea(model, data, q, v, np.zeros(model.nq))


def spatial_forward_dynamics(model: SpatialModel, data: SpatialData, q, v, tau) -> np.ndarray:
    """Accelerations (nq,) under joint torques tau (n_links,) or a generalised force (nq,)."""
    q, v = vector(model, q, "q"), vector(model, v, "v")
    size = model.nq if np.size(tau) == model.nq else model.n_links
    tau = vector(model, tau, "tau", size)
    status = spatial_forward_dynamics_kernel(model.arrays, data.work, q, v, tau, data.acc)
    if status:
        name = model.q_names[status - 1]
        raise ModelError(f"the articulated inertia is singular at coordinate {name!r}: the link and "
                         f"everything outboard of it have no inertia for it (a massless free end?)")
    return data.acc.copy()


def spatial_energy(model: SpatialModel, data: SpatialData, q, v) -> Energy:
    """Kinetic, elastic and gravitational energy (J)."""
    spatial_energy_kernel(model.arrays, data.work, vector(model, q, "q"), vector(model, v, "v"),
                          data.energy)
    return Energy(float(data.energy[0]), float(data.energy[1]), float(data.energy[2]))


def spatial_tip_pose(model: SpatialModel, data: SpatialData, q) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) and rotation (3, 3) of the end effector (the last link's tip frame)."""
    position, rotation = np.zeros(3), np.zeros((3, 3))
    spatial_tip_pose_kernel(model.arrays, data.work, vector(model, q, "q"), position, rotation)
    return position, rotation


def spatial_tip_jacobian(model: SpatialModel, data: SpatialData, q) -> np.ndarray:
    """(6, nq): the end effector's world angular velocity (rows 0-2) and velocity (rows 3-5)."""
    J = np.zeros((6, model.nq))
    spatial_tip_jacobian_kernel(model.arrays, data.work, vector(model, q, "q"), J)
    return J
