"""Spatial test arms built in code (random but physical) for tests/test_spatial*.py, and their
compiled free motion."""

from __future__ import annotations

import time

import numpy as np

from flexarm.arm.spec import ArmSpec, Link, Motor, Payload, SpatialLink, TipBody
from flexarm.engine.spatial_dynamics import make_spatial_data, spatial_energy
from flexarm.engine.spatial_forward_dynamics import spatial_forward_dynamics_kernel
from flexarm.jit import njit
from flexarm.sim.dopri5 import dopri5_loop


def random_inertia(rng, scale: float) -> tuple[float, ...]:
    """A symmetric positive definite 3x3 inertia (row-major) with products of inertia."""
    A = rng.normal(size=(3, 3))
    I = scale * (A @ A.T + np.eye(3))
    return tuple(float(x) for x in I.ravel())


def random_spatial_arm(n_links: int, modes, seed: int = 0, motors: bool = True,
                       damping: float = 0.0, mode_kind: str = "clamped-tip",
                       stiffness: float = 1.0, prismatic=(), base=None) -> ArmSpec:
    """A spatial arm of ``n_links`` links, ``modes = (in-plane, out-of-plane, torsion)`` per link
    (one triple for all links, or one per link), random axes, mounts, 3x3 tip and root bodies,
    geared motors and a 3-D gravity; ``stiffness`` scales EI, EI_y and GJ. ``prismatic``: the
    (0-based) links whose joints slide along their random axis; ``base``: the modes triple of a
    flexible base (None: a rigid one)."""
    rng = np.random.default_rng(seed)
    per_link = [modes] * n_links if np.ndim(modes[0]) == 0 else list(modes)
    links = []
    for i, (ny, nz, nt) in enumerate(per_link):
        length, mass = rng.uniform(0.5, 1.2), rng.uniform(1.0, 3.0)
        EI = stiffness * rng.uniform(50.0, 500.0)
        axis = rng.normal(size=3)
        motor = (Motor(rotor_inertia=rng.uniform(1e-5, 1e-4), gear_ratio=rng.uniform(10.0, 60.0),
                       stator_mass=rng.uniform(0.2, 1.0), stator_inertia=rng.uniform(1e-4, 1e-3))
                 if motors else None)
        spatial = SpatialLink(axis=tuple(axis / np.linalg.norm(axis)),
                              mount_rpy=tuple(rng.uniform(-0.6, 0.6, size=3)),
                              EI_y=EI * rng.uniform(0.5, 3.0), GJ=EI * rng.uniform(0.3, 1.0),
                              polar_mass=mass / length * rng.uniform(2e-3, 2e-2),
                              modes_out_of_plane=nz, torsion_modes=nt)
        links.append(Link(length=length, EI=EI, mass=mass, modes=ny, mode_kind=mode_kind,
                          damping_ratio=damping, motor=motor, spatial=spatial,
                          joint="prismatic" if i in prismatic else "revolute",
                          tip=TipBody(mass=rng.uniform(0.1, 0.5), inertia_matrix=random_inertia(rng, 2e-3)),
                          root=TipBody(mass=rng.uniform(0.0, 0.3), inertia_matrix=random_inertia(rng, 1e-3))))
    payload = Payload(mass=0.3, inertia_matrix=random_inertia(rng, 1e-3))
    gravity = tuple(float(g) for g in rng.normal(size=3) * 4.0)
    return ArmSpec(links=tuple(links), gravity=gravity, payload=payload, space="spatial",
                   base=None if base is None else random_base(rng, base, mode_kind, damping, stiffness))


def random_base(rng, modes, mode_kind: str = "clamped-tip", damping: float = 0.0,
                stiffness: float = 1.0) -> Link:
    """A flexible base (a clamped link: no joint, no motor, no root body) with ``modes = (in-plane,
    out-of-plane, torsion)``, a random mounting and a 3x3 tip body."""
    ny, nz, nt = modes
    length, mass = rng.uniform(0.4, 1.0), rng.uniform(1.0, 4.0)
    EI = stiffness * rng.uniform(200.0, 1000.0)
    spatial = SpatialLink(mount_rpy=tuple(rng.uniform(-0.6, 0.6, size=3)),
                          EI_y=EI * rng.uniform(0.5, 3.0), GJ=EI * rng.uniform(0.3, 1.0),
                          polar_mass=mass / length * rng.uniform(2e-3, 2e-2),
                          modes_out_of_plane=nz, torsion_modes=nt)
    return Link(length=length, EI=EI, mass=mass, modes=ny, mode_kind=mode_kind, damping_ratio=damping,
                spatial=spatial, joint_angle=float(rng.uniform(-1.0, 1.0)),
                tip=TipBody(mass=rng.uniform(0.1, 0.5), inertia_matrix=random_inertia(rng, 2e-3)))


def random_state(nq: int, seed: int, scale: float = 0.3):
    """Coordinates, rates and accelerations of moderate size."""
    rng = np.random.default_rng(1000 + seed)
    return rng.normal(size=nq) * scale, rng.normal(size=nq), rng.normal(size=nq)


@njit(cache=True)
def _free_rhs(_t, x, args, out):
    """``x' = (v, a)`` of a spatial arm under no torque (args: arrays, work, q, v, tau, a)."""
    arrays, work, q, v, tau, acc = args
    n = q.size
    q[:] = x[:n]
    v[:] = x[n:]
    spatial_forward_dynamics_kernel(arrays, work, q, v, tau, acc)
    out[:n] = v
    out[n:] = acc


@njit(cache=True)
def _free_loop(args, x0, t_out, rtol, atol, max_steps, x_out):
    return dopri5_loop(_free_rhs, args, x0, t_out, rtol, atol, max_steps, np.inf, x_out, np.zeros(1))


def free_motion(model, q0, v0, t_out, rtol: float = 1e-12, atol: float = 1e-14,
                max_steps: int = 100_000_000):
    """Free motion (no torque) of a spatial model from (q0, v0), integrated in machine code by
    flexarm's Dormand-Prince driver over the spatial forward-dynamics kernel; returns the
    states (len(t_out), 2 nq) and the (status, written, accepted, rejected, t) tuple."""
    nq = model.nq
    data = make_spatial_data(model)
    args = (model.arrays, data.work, np.zeros(nq), np.zeros(nq), np.zeros(model.n_links), np.zeros(nq))
    t_out = np.asarray(t_out, dtype=float)
    x_out = np.zeros((t_out.size, 2 * nq))
    info = _free_loop(args, np.concatenate([q0, v0]), t_out, rtol, atol, max_steps, x_out)
    return x_out, info


def free_energy_drift(model, q0, v0, t_end: float, rtol: float, atol: float,
                      outputs: int = 1001) -> dict:
    """Free motion over ``t_end`` s: the largest change of the total energy relative to the peak
    kinetic energy and to the initial total, the step counts and the CPU seconds."""
    t = np.linspace(0.0, t_end, outputs)
    cpu = time.process_time()
    x, (status, written, accepted, rejected, _) = free_motion(model, q0, v0, t, rtol, atol)
    cpu = time.process_time() - cpu
    data, n = make_spatial_data(model), model.nq
    energies = [spatial_energy(model, data, row[:n], row[n:]) for row in x[:written]]
    total = np.array([e.total for e in energies])
    kinetic = max(e.kinetic for e in energies)
    return {"status": int(status), "t_end": t_end, "rtol": rtol, "atol": atol,
            "accepted": int(accepted), "rejected": int(rejected), "cpu_s": cpu,
            "peak_kinetic_J": kinetic, "initial_total_J": float(total[0]),
            "drift_over_peak_kinetic": float(np.max(np.abs(total - total[0])) / kinetic),
            "drift_over_initial_total": float(np.max(np.abs(total - total[0])) / abs(total[0]))}


def released_start(model, seed: int = 11):
    """Joint angles and rates at random (about 0.3 rad and 0.5 rad/s), the links undeformed and
    at rest relative to their frames: released, they swing and vibrate about their sag under
    gravity and the joints' motion."""
    q0, v0, _ = random_state(model.nq, seed)
    q0[model.n_links:] = 0.0
    v0[model.n_links:] = 0.0
    v0[:model.n_links] *= 0.5
    return q0, v0
