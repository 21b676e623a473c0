"""Forward dynamics ``a = M^-1 ([tau; 0] - bias(q, v))`` (docs/dynamics.md section 7), by one of
two routes chosen per model size: the articulated-body recursion (O(bodies), section 7b) or the
mass matrix and its Cholesky factorisation in the head of ``work`` (O(nq^3), the reference; faster
for small arms).

    forward_dynamics_kernel(ilink, flink, modal, glob, work, q, v, tau, out)   -> int status
    forward_dynamics_at_positions(...)   (same, with the position pass at q already in work)
    mass_matrix_route(...), articulated_route(...)                             (same arguments)
    mass_matrix_at_positions(...), articulated_at_positions(...)   (one route, position pass done)
"""

from __future__ import annotations

from flexarm.engine.articulated import articulated_pass
from flexarm.engine.cholesky import PIVOT_RTOL, cholesky_solve
from flexarm.engine.mass_matrix import mass_pass
from flexarm.engine.positions import position_pass
from flexarm.engine.rnea import rnea_forward, rnea_pass, root_acceleration

from flexarm.jit import njit
from flexarm.engine.layout import MASS_MATRIX_HEAD

__all__ = ["PIVOT_RTOL", "ARTICULATED_FROM_NQ", "cholesky_solve", "forward_dynamics_kernel",
           "forward_dynamics_at_positions", "mass_matrix_route", "articulated_route",
           "mass_matrix_at_positions", "articulated_at_positions", "articulated_inlined",
           "mass_matrix_inlined"]

ARTICULATED_FROM_NQ = 6
"""Arms with at least this many coordinates take the articulated-body route; smaller ones the
mass matrix (the crossover measured by benchmarks/bench_growth.py, docs/dynamics.md section 11)."""


@njit(cache=True)
def mass_matrix_route(ilink, flink, modal, glob, work, q, v, tau, out):
    """Forward dynamics by the mass matrix: the position pass, the bias pass,
    ``rhs = [tau; 0] - bias``, the mass pass, an in-place Cholesky factorisation and two
    triangular solves."""
    position_pass(ilink, flink, modal, glob, q, work)
    return mass_matrix_at_positions(ilink, flink, modal, glob, work, q, v, tau, out)


@njit(cache=True)
def mass_matrix_at_positions(ilink, flink, modal, glob, work, q, v, tau, out):
    """:func:`mass_matrix_route` with the position pass at q already in work."""
    nq = q.size
    a0x, a0y = root_acceleration(glob, work, True)   # the base state at the head of work
    rnea_pass(ilink, flink, modal, glob, work, q, v, v, False, a0x, a0y, True, out)
    for i in range(nq):
        out[i] = -out[i]
    for i in range(min(tau.size, nq)):
        out[i] += tau[i]
    mass_pass(ilink, flink, modal, glob, work, work, MASS_MATRIX_HEAD, nq)
    return cholesky_solve(work[MASS_MATRIX_HEAD:], nq, out)


@njit(cache=True)
def articulated_route(ilink, flink, modal, glob, work, q, v, tau, out):
    """Forward dynamics by the articulated-body recursion: the position pass, the bias
    accelerations and loads of the forward Newton-Euler sweep (a = 0, the base state at the head
    of work), then one backward and one forward sweep (the base's motion is all in the bias
    accelerations)."""
    position_pass(ilink, flink, modal, glob, q, work)
    return articulated_at_positions(ilink, flink, modal, glob, work, q, v, tau, out)


@njit(cache=True)
def articulated_at_positions(ilink, flink, modal, glob, work, q, v, tau, out):
    """:func:`articulated_route` with the position pass at q already in work."""
    a0x, a0y = root_acceleration(glob, work, True)
    rnea_forward(ilink, flink, modal, glob, work, q, v, v, False, a0x, a0y, True, out)
    return articulated_pass(ilink, flink, modal, glob, work, tau, out)


articulated_inlined = njit(inline="always")(getattr(articulated_at_positions, "py_func",
                                                        articulated_at_positions))
mass_matrix_inlined = njit(inline="always")(getattr(mass_matrix_at_positions, "py_func",
                                                        mass_matrix_at_positions))
"""The two routes for a compiled caller to inline (the closed loop: a compiled unit less on a
first run); unlike the dispatchers they cannot be called with ``*args``."""


@njit(cache=True)
def forward_dynamics_at_positions(ilink, flink, modal, glob, work, q, v, tau, out):
    """:func:`forward_dynamics_kernel` with the position pass at q already in work (the closed
    loop shares it with its tip kinematics)."""
    if q.size >= ARTICULATED_FROM_NQ:
        return articulated_at_positions(ilink, flink, modal, glob, work, q, v, tau, out)
    return mass_matrix_at_positions(ilink, flink, modal, glob, work, q, v, tau, out)


@njit(cache=True, native=True)
def forward_dynamics_kernel(ilink, flink, modal, glob, work, q, v, tau, out):
    """out = M^{-1} ([tau; 0] - bias(q, v)) with gravity, stiffness and damping.

    ``tau`` is (n_links,) joint torques, or (nq,) a full generalised force (then the elastic
    entries act on the elastic coordinates: ``forward_dynamics(rnea(a)) = a``).

    Returns 0 on success, else 1 + the index of a coordinate whose pivot failed (M not positive
    definite; which one depends on the route: ``mass_matrix_route`` names the first in q order,
    as :func:`flexarm.engine.dynamics.forward_dynamics` reports it); ``out`` is then undefined.
    """
    position_pass(ilink, flink, modal, glob, q, work)
    return forward_dynamics_at_positions(ilink, flink, modal, glob, work, q, v, tau, out)
