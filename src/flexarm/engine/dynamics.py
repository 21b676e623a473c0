"""Public dynamics algorithms (thin Python wrappers over the compiled kernels of flexarm.engine.rnea).

Every function validates its inputs (shape, finiteness) and raises :class:`ModelError` with a
one-line message; the arithmetic happens in ``@njit(cache=True)`` kernels on ``model.kernel_args``
and the workspace ``data`` (see docs/dynamics.md for the equations and the kernel signatures).

The equation of motion, ``q = (theta, q_e)``::

    M(q) a + c(q, v) + K q + D v - Q_g(q) = [tau; 0]

``rnea`` returns the left-hand side (with the gravity term when ``gravity=True``).

On a moving base (``base``: a :class:`flexarm.engine.base_motion.BaseState`, the base frame's
pose, rates and accelerations at the instant; None: fixed) q stays relative to the base frame,
gravity stays in the world, and the base's motion adds its inertial terms (docs/dynamics.md
section 13); the energy is then the absolute (world) one and :func:`ground_power` the power the
base delivers to the arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm.errors import ModelError
from flexarm.engine.inputs import vector
from flexarm.engine.model import Data, Model
from flexarm.engine.base_motion import BaseState, write_base_state
from flexarm.engine.energy import energy_pass
from flexarm.engine.layout import (BASE_STATE, BASE_STATE_SIZE, BASE_VX, BASE_VY, BASE_W,
                                   ROOT_FX, ROOT_FY, ROOT_NZ)
from flexarm.engine.forward_dynamics import (ARTICULATED_FROM_NQ, forward_dynamics_kernel,
                                             mass_matrix_route)
from flexarm.engine.mass_matrix import mass_pass
from flexarm.engine.positions import position_pass
from flexarm.engine.rnea import bias_kernel, rnea_kernel

__all__ = [
    "rnea",
    "inverse_dynamics",
    "mass_matrix",
    "bias_forces",
    "gravity_forces",
    "forward_dynamics",
    "energy",
    "Energy",
    "joint_power",
    "damping_power",
    "ground_power",
    "BaseState",
    "ILL_CONDITIONED",
]

ILL_CONDITIONED = 1e12
"""Condition number of M past which its Cholesky factor keeps only ~1e12 x 2.2e-16 = 2e-4 of
relative accuracy, and round-off can make it fail: the masses and inertias of the arm span too
many orders of magnitude for double precision."""


@dataclass(frozen=True)
class Energy:
    """Mechanical energy (J): kinetic, elastic (1/2 q^T K q), gravitational (-sum m g . p_cm)."""

    kinetic: float
    elastic: float
    gravitational: float

    @property
    def total(self) -> float:
        return self.kinetic + self.elastic + self.gravitational

    @property
    def potential(self) -> float:
        return self.elastic + self.gravitational


def _check_data(model: Model, data: Data) -> None:
    if (not isinstance(data, Data) or data.work.size != model.work_size
            or data.M.shape != (model.nq, model.nq)):
        raise ModelError("data does not belong to this model (use make_data(model))")


def _finite(out: np.ndarray, function: str) -> np.ndarray:
    """``out``, or a ModelError when finite but enormous inputs overflowed the arithmetic."""
    if not np.all(np.isfinite(out)):
        raise ModelError(f"{function}: the result is not finite (the inputs overflow double "
                         f"precision): expected q, v, a and tau of a physical size (deflections "
                         f"within a few link lengths)")
    return out


def rnea(model: Model, data: Data, q, v, a, gravity: bool = True,
         base: BaseState | None = None) -> np.ndarray:
    """Inverse dynamics (recursive Newton-Euler): the generalised forces that produce ``a``
    (on the base frame ``base``, None: fixed).

    Returns
    -------
    ndarray (nq,)
        ``M a + c(q, v) + K q + D v [- Q_g]``: the first n_links entries are the joint torques,
        the elastic entries are 0 for a physically possible motion. A new array.
    """
    _check_data(model, data)
    q, v, a = vector(model, q, "q"), vector(model, v, "v"), vector(model, a, "a")
    out = np.empty(model.nq)
    write_base_state(data.work, base)
    rnea_kernel(*model.kernel_args, data.work, q, v, a, bool(gravity), out)
    return _finite(out, "rnea")


inverse_dynamics = rnea


def mass_matrix(model: Model, data: Data, q) -> np.ndarray:
    """The symmetric mass matrix M(q), shape (nq, nq) (a new array; ``data.M`` holds a copy)."""
    _check_data(model, data)
    q = vector(model, q, "q")
    write_base_state(data.work, None)   # M does not depend on the base's motion
    # mass_matrix_kernel's two passes, called one by one: no compiled wrapper of its own to
    # compile on a first run (the loop compiles the position pass anyway)
    position_pass(*model.kernel_args, q, data.work)
    mass_pass(*model.kernel_args, data.work, data.M.reshape(-1), 0, model.nq)
    return _finite(data.M.copy(), "mass_matrix")


def bias_forces(model: Model, data: Data, q, v, base: BaseState | None = None) -> np.ndarray:
    """``rnea(q, v, 0)``: Coriolis/centrifugal + K q + D v + gravity [+ the base's inertial
    terms], shape (nq,)."""
    _check_data(model, data)
    q, v = vector(model, q, "q"), vector(model, v, "v")
    out = np.empty(model.nq)
    write_base_state(data.work, base)
    bias_kernel(*model.kernel_args, data.work, q, v, out)
    return _finite(out, "bias_forces")


def gravity_forces(model: Model, data: Data, q) -> np.ndarray:
    """The gravity term ``g(q) = dV_g/dq = rnea(q, 0, 0, gravity=True) - K q``, shape (nq,)
    (the generalised force the actuators and the elasticity must balance at rest)."""
    _check_data(model, data)
    q = vector(model, q, "q")
    out = np.empty(model.nq)
    write_base_state(data.work, None)
    rnea_kernel(*model.kernel_args, data.work, q, data.zeros, data.zeros, True, out)
    return _finite(out - model.K @ q, "gravity_forces")


def forward_dynamics(model: Model, data: Data, q, v, tau,
                     base: BaseState | None = None) -> np.ndarray:
    """Accelerations ``a = M^{-1}([tau; 0] - bias(q, v))`` (Cholesky), shape (nq,), on the base
    frame ``base`` (None: fixed).

    ``tau`` is the (n_links,) joint torques, or an (nq,) full generalised force (so that
    ``forward_dynamics(q, v, rnea(q, v, a)) == a``).

    Raises
    ------
    ModelError
        Non-finite input, or M not positive definite (naming the coordinate and link).
    """
    _check_data(model, data)
    q, v = vector(model, q, "q"), vector(model, v, "v")
    tau_size = np.size(tau)
    tau = vector(model, tau, "tau", model.nq if tau_size == model.nq and model.nq != model.n_links
                  else model.n_links)
    out = np.empty(model.nq)
    write_base_state(data.work, base)
    status = forward_dynamics_kernel(*model.kernel_args, data.work, q, v, tau, out)
    if model.nq >= ARTICULATED_FROM_NQ:
        # the Cholesky pivots of M define "not positive definite" and refuse an M too
        # ill-conditioned to factor (the articulated route never forms M): check them too
        status = mass_matrix_route(*model.kernel_args, data.work, q, v, tau, np.empty(model.nq)) or status
    if status:
        raise singular_mass_error(model, status - 1, mass_matrix(model, data, q))
    return _finite(out, "forward_dynamics")


def singular_mass_error(model: Model, index: int, mass=None) -> ModelError:
    """The ModelError for a Cholesky failure at coordinate ``index`` (of the matrix ``mass``)."""
    condition = np.linalg.cond(mass) if mass is not None and np.all(np.isfinite(mass)) else 0.0
    if ILL_CONDITIONED < condition < 1.0 / np.finfo(float).eps:   # past 1/eps: singular
        return ModelError(f"mass matrix cannot be factored: its condition number is "
                          f"{condition:.1e} (above {ILL_CONDITIONED:.0e}); the arm's masses and "
                          f"inertias span too many orders of magnitude for double precision "
                          f"(bring them closer, e.g. the heaviest link's mass)")
    name = model.q_names[index]
    link = model.link_of(index)
    if index >= model.n_links:
        what = ("the elastic coordinates of link {0} have no modal mass" if link
                else "the elastic coordinates of the flexible base have no modal mass")
    elif model.joint_kinds[index] == "prismatic":
        what = "link {0} and everything outboard of joint {0} have no mass to slide"
    else:
        what = "link {0} and everything outboard of joint {0} have no rotary inertia"
    return ModelError(f"mass matrix is not positive definite at coordinate {name!r} (link {link}): "
                      + what.format(link) + " (a massless free end?)")


def energy(model: Model, data: Data, q, v, base: BaseState | None = None) -> Energy:
    """Kinetic, elastic and gravitational energy at (q, v), computed from the point velocities
    (independently of the mass-matrix recursion); on a moving ``base``, the absolute (world)
    kinetic energy and the gravitational energy of the world positions."""
    _check_data(model, data)
    q, v = vector(model, q, "q"), vector(model, v, "v")
    write_base_state(data.work, base)
    energy_pass(*model.kernel_args, data.work[BASE_STATE:BASE_STATE + BASE_STATE_SIZE], q, v,
                data.energy)
    _finite(data.energy, "energy")
    return Energy(float(data.energy[0]), float(data.energy[1]), float(data.energy[2]))


def joint_power(tau, v) -> float:
    """Power delivered by the joint torques: ``tau . theta_dot`` (v is the full velocity)."""
    tau = np.asarray(tau, dtype=float).reshape(-1)
    v = np.asarray(v, dtype=float).reshape(-1)
    return float(tau @ v[: tau.size])


def ground_power(model: Model, data: Data, q, v, a, base: BaseState | None = None) -> float:
    """Power the base delivers to the arm moving with acceleration ``a``: ``F . V + N w``, the
    wrench of the base on the arm (inverse dynamics with gravity, about the base origin, world)
    times the base's velocity V and rate w (docs/dynamics.md section 13). The energy balance is
    ``dE/dt = tau . theta' - v . D v + ground_power``; 0 on a fixed base."""
    rnea(model, data, q, v, a, True, base)
    w = data.work[BASE_STATE:]
    return float(w[ROOT_FX] * w[BASE_VX] + w[ROOT_FY] * w[BASE_VY] + w[ROOT_NZ] * w[BASE_W])


def damping_power(model: Model, v) -> float:
    """Power dissipated by the modal damping: ``v . D v`` (>= 0)."""
    v = vector(model, v, "v")
    return float(v @ (model.D @ v))
