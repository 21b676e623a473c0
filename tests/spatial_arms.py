"""Spatial test arms built in code (random but physical) for tests/test_spatial*.py."""

from __future__ import annotations

import numpy as np

from flexarm.arm.spec import ArmSpec, Link, Motor, Payload, SpatialLink, TipBody


def random_inertia(rng, scale: float) -> tuple[float, ...]:
    """A symmetric positive definite 3x3 inertia (row-major) with products of inertia."""
    A = rng.normal(size=(3, 3))
    I = scale * (A @ A.T + np.eye(3))
    return tuple(float(x) for x in I.ravel())


def random_spatial_arm(n_links: int, modes, seed: int = 0, motors: bool = True,
                       damping: float = 0.0, mode_kind: str = "clamped-tip",
                       stiffness: float = 1.0) -> ArmSpec:
    """A spatial arm of ``n_links`` links, ``modes = (in-plane, out-of-plane, torsion)`` per link
    (one triple for all links, or one per link), random axes, mounts, 3x3 tip and root bodies,
    geared motors and a 3-D gravity; ``stiffness`` scales EI, EI_y and GJ."""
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
                          tip=TipBody(mass=rng.uniform(0.1, 0.5), inertia_matrix=random_inertia(rng, 2e-3)),
                          root=TipBody(mass=rng.uniform(0.0, 0.3), inertia_matrix=random_inertia(rng, 1e-3))))
    payload = Payload(mass=0.3, inertia_matrix=random_inertia(rng, 1e-3))
    gravity = tuple(float(g) for g in rng.normal(size=3) * 4.0)
    return ArmSpec(links=tuple(links), gravity=gravity, payload=payload, space="spatial")


def random_state(nq: int, seed: int, scale: float = 0.3):
    """Coordinates, rates and accelerations of moderate size."""
    rng = np.random.default_rng(1000 + seed)
    return rng.normal(size=nq) * scale, rng.normal(size=nq), rng.normal(size=nq)
