"""The fast recursive engine (model / rnea / dynamics) held to account by the independent
Lagrangian reference (reference.lagrange), which shares only docs/conventions.md and the mode
shapes with it.

A seeded, representative set of arms (1..5 links, 0..10 modes per link, mixed mode kinds, with
and without tip bodies, motors of both models, payload, gravity, geometric stiffening) is
compared at seeded random states: mass matrix, bias forces, inverse dynamics (with and without
gravity), forward dynamics, energies, and the kinematics (end effector, points along the links).
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from reference.lagrange import LagrangianArm
from flexarm.arm.spec import ArmSpec, Link, Motor, Payload, TipBody

model_mod = pytest.importorskip("flexarm.engine.model")
dynamics = pytest.importorskip("flexarm.engine.dynamics")

TOL = 1e-10          # relative to the norm of the quantity
N_CONFIGS = 22       # 0..19: clamped-free / clamped-tip; 20, 21: also pinned-free and linear


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


# ------------------------------------------------------------------------------------------
# The configurations
# ------------------------------------------------------------------------------------------
def make_config(seed: int):
    """(spec, geometric_stiffening, motor_model) for one seed; the first seeds pin down the
    corners (rigid, 1 link, 5 links x 10 modes), the rest are random."""
    rng = np.random.default_rng(1000 + seed)
    fixed = {
        0: dict(n=1, modes=[0]),
        1: dict(n=1, modes=[10]),
        2: dict(n=2, modes=[0, 0]),
        3: dict(n=5, modes=[10, 10, 10, 10, 10]),
        4: dict(n=3, modes=[1, 0, 2]),
        # the other two bases of flexarm.link.beam, mixed with the cantilever ones
        20: dict(n=4, modes=[3, 1, 4, 1], kinds=["pinned-free", "linear", "clamped-tip"]),
        21: dict(n=3, modes=[1, 5, 2], kinds=["linear", "pinned-free", "clamped-free"]),
    }
    cfg = fixed.get(seed, {})
    n = cfg.get("n", int(rng.integers(1, 6)))
    modes = cfg.get("modes", [int(rng.integers(0, 11 if n <= 3 else 6)) for _ in range(n)])
    with_tips = bool(rng.integers(0, 2)) if seed not in (3,) else True
    with_motors = bool(rng.integers(0, 2)) if seed not in (3,) else True
    kinds = cfg.get("kinds", ["clamped-free", "clamped-tip"])
    links = []
    for i in range(n):
        kind = kinds[i % len(kinds)] if "kinds" in cfg else str(rng.choice(kinds))
        if kind == "linear":
            modes[i] = min(modes[i], 1)
        length = float(rng.uniform(0.3, 1.2))
        mass = float(rng.uniform(0.2, 3.0))
        EI = float(rng.uniform(0.5, 50.0))
        tip = TipBody(float(rng.uniform(0.0, 0.5)), float(rng.uniform(0.0, 0.01))) if with_tips else None
        motor = (Motor(float(rng.uniform(1e-5, 1e-3)), float(rng.uniform(1.0, 60.0)),
                       float(rng.uniform(0.0, 0.5)), float(rng.uniform(0.0, 0.005)))
                 if with_motors else None)
        links.append(Link(length, EI, mass, modes=modes[i], mode_kind=kind,
                          damping_ratio=float(rng.uniform(0.0, 0.05)), tip=tip, motor=motor))
    gravity = (0.0, -9.81) if rng.integers(0, 3) else (0.0, 0.0)
    if seed % 7 == 5:
        gravity = (3.0, -8.0)
    payload = Payload(float(rng.uniform(0, 0.5)), float(rng.uniform(0, 0.005))) if rng.integers(0, 2) \
        else Payload()
    spec = ArmSpec(links=tuple(links), gravity=gravity, payload=payload)
    stiffening = bool(rng.integers(0, 4))          # mostly on
    motor_model = "complete" if rng.integers(0, 2) else "approximate"
    if seed == 3:
        stiffening, motor_model = True, "complete"
    return spec, stiffening, motor_model


def random_state(rng, spec: ArmSpec):
    n, nq = spec.n_links, spec.nq
    q = np.concatenate([rng.uniform(-np.pi, np.pi, n), 0.05 * rng.normal(size=nq - n)])
    v = np.concatenate([rng.normal(size=n), 0.5 * rng.normal(size=nq - n)])
    a = rng.normal(size=nq)
    return q, v, a


# ------------------------------------------------------------------------------------------
# Adapter to the engine (written against its actual signatures)
# ------------------------------------------------------------------------------------------
def _kwargs_for(fn, stiffening: bool, motor_model: str) -> dict:
    params = inspect.signature(fn).parameters
    kw = {}
    for name in ("geometric_stiffening", "stiffening"):
        if name in params:
            kw[name] = stiffening
    for name in ("motor_model", "motors"):
        if name in params:
            kw[name] = motor_model
    return kw


class Engine:
    def __init__(self, spec, stiffening, motor_model):
        self.model = model_mod.build_model(spec, **_kwargs_for(model_mod.build_model, stiffening,
                                                                motor_model))
        self.data = model_mod.make_data(self.model)

    def M(self, q):
        return np.array(dynamics.mass_matrix(self.model, self.data, q), dtype=float, copy=True)

    def h(self, q, v):
        return np.array(dynamics.bias_forces(self.model, self.data, q, v), dtype=float, copy=True)

    def id(self, q, v, a, gravity=True):
        return np.array(dynamics.rnea(self.model, self.data, q, v, a, gravity=gravity), dtype=float,
                        copy=True)

    def fd(self, q, v, tau):
        return np.array(dynamics.forward_dynamics(self.model, self.data, q, v, tau), dtype=float,
                        copy=True)

    def energy(self, q, v):
        return dynamics.energy(self.model, self.data, q, v)


CONFIGS = [make_config(s) for s in range(N_CONFIGS)]


def _id(i):
    spec, st, mm = CONFIGS[i]
    kinds = "".join(link.mode_kind[0] + link.mode_kind[-1] for link in spec.links)
    return (f"c{i}-n{spec.n_links}-m{'.'.join(map(str, spec.n_modes))}-{kinds}-"
            f"{'GS' if st else 'noGS'}-{mm[:4]}")


@pytest.fixture(scope="module", params=range(N_CONFIGS), ids=_id)
def pair(request):
    spec, st, mm = CONFIGS[request.param]
    return spec, LagrangianArm(spec, geometric_stiffening=st, motor_model=mm), Engine(spec, st, mm)


# ------------------------------------------------------------------------------------------
# The comparisons
# ------------------------------------------------------------------------------------------
def test_mass_matrix_bias_and_inverse_dynamics_agree(pair):
    spec, ref, eng = pair
    rng = np.random.default_rng(spec.nq)
    for _ in range(3):
        q, v, a = random_state(rng, spec)
        M_ref = ref.mass_matrix(q)
        assert rel(eng.M(q), M_ref) < TOL, "mass matrix"
        h_ref = ref.bias_forces(q, v)
        assert rel(eng.h(q, v), h_ref) < TOL, "bias forces"
        assert rel(eng.id(q, v, a), M_ref @ a + h_ref) < TOL, "inverse dynamics"
        h_nograv = h_ref + ref.gravity_forces(q)
        assert rel(eng.id(q, v, a, gravity=False), M_ref @ a + h_nograv) < TOL, "ID without gravity"
        g_ref = ref.gravity_forces(q)          # sum m J^T g; the engine returns dV_g/dq = -that
        if np.any(g_ref):
            g_eng = dynamics.gravity_forces(eng.model, eng.data, q)
            # the engine forms it as rnea(q, 0, 0) - K q: allow for that cancellation
            assert np.linalg.norm(g_eng + g_ref) < TOL * (np.linalg.norm(g_ref) + np.linalg.norm(ref.K @ q))
    assert rel(eng.model.K, ref.K) < TOL if ref.K.any() else not eng.model.K.any()
    assert rel(eng.model.D, ref.D) < TOL if ref.D.any() else not eng.model.D.any()


def test_forward_dynamics_agrees(pair):
    spec, ref, eng = pair
    rng = np.random.default_rng(spec.nq + 1)
    q, v, _ = random_state(rng, spec)
    tau = rng.normal(size=spec.n_links)
    assert rel(eng.fd(q, v, tau), ref.forward_dynamics(q, v, tau)) < 1e-8


def test_energies_agree(pair):
    spec, ref, eng = pair
    rng = np.random.default_rng(spec.nq + 2)
    q, v, _ = random_state(rng, spec)
    e_ref = ref.energy(q, v)
    e = eng.energy(q, v)
    parts = _energy_parts(e)
    scale = abs(e_ref.kinetic) + abs(e_ref.elastic) + abs(e_ref.gravitational)
    assert parts["kinetic"] == pytest.approx(e_ref.kinetic, abs=TOL * scale)
    assert parts["elastic"] == pytest.approx(e_ref.elastic, abs=TOL * scale)
    assert parts["gravitational"] == pytest.approx(e_ref.gravitational, abs=TOL * scale)


def _energy_parts(e) -> dict:
    names = {"kinetic": ("kinetic", "T"), "elastic": ("elastic", "V_e", "strain"),
             "gravitational": ("gravitational", "gravity", "V_g", "potential_gravity")}
    out = {}
    for key, options in names.items():
        for name in options:
            if isinstance(e, dict) and name in e:
                out[key] = float(e[name])
                break
            if hasattr(e, name):
                out[key] = float(getattr(e, name))
                break
    if len(out) < 3:
        arr = np.asarray(e, dtype=float).ravel()
        out = dict(kinetic=arr[0], elastic=arr[1], gravitational=arr[2])
    return out


# ------------------------------------------------------------------------------------------
# Kinematics (flexarm.engine.kinematics against the reference's own chain of frames)
# ------------------------------------------------------------------------------------------
def assert_frames_agree(frames, ref_frames, scale: float) -> None:
    """The engine's link frames against the reference's (origin, phi, tip, tip angle) per link,
    to 1e-12 (positions relative to the arm's size ``scale``)."""
    for i, (origin, phi, tip, tip_angle) in enumerate(ref_frames):
        np.testing.assert_allclose(frames.origins[i], origin, atol=1e-12 * scale)
        np.testing.assert_allclose(frames.tips[i], tip, atol=1e-12 * scale)
        assert frames.angles[i] == pytest.approx(phi, abs=1e-12)
        assert frames.tip_angles[i] == pytest.approx(tip_angle, abs=1e-12)


def test_kinematics_agree(pair):
    kin = pytest.importorskip("flexarm.engine.kinematics")
    spec, ref, eng = pair
    model = eng.model
    rng = np.random.default_rng(spec.nq + 3)
    scale = sum(link.length for link in spec.links)
    for _ in range(2):
        q, v, _ = random_state(rng, spec)
        np.testing.assert_allclose(kin.end_effector(model, q), ref.end_effector(q), atol=1e-12 * scale)
        assert kin.end_effector_angle(model, q) == pytest.approx(ref.end_effector_angle(q), abs=1e-12)
        assert_frames_agree(kin.link_frames(model, q), ref.joint_frames(q), scale)
        np.testing.assert_allclose(kin.tip_positions(model, q), [f[2] for f in ref.joint_frames(q)],
                                   atol=1e-12 * scale)
        for link in range(spec.n_links):
            x = np.linspace(0.0, spec.links[link].length, 6)
            np.testing.assert_allclose(kin.point_position(model, q, link, x),
                                       ref.point_position(q, link, x), atol=1e-12 * scale)
            np.testing.assert_allclose(kin.point_angle(model, q, link, x), ref.point_angle(q, link, x),
                                       atol=1e-13)
            J_ref = ref.jacobian(q, link, x, angle=True)
            J_eng = kin.point_jacobian(model, q, link, x, angle=True)
            assert rel(J_eng, J_ref) < 1e-12, f"point Jacobian of link {link}"
            np.testing.assert_allclose(kin.point_velocity(model, q, v, link, x), J_ref[:, :2] @ v,
                                       atol=1e-12 * np.linalg.norm(J_ref) * np.linalg.norm(v))
        Jt, Je = kin.end_effector_jacobians(model, q)
        J = ref.jacobian(q)
        assert rel(np.hstack([Jt, Je]), J) < 1e-12


def test_the_comparison_has_teeth():
    """The states used above do exercise foreshortening and the rotor model: the reference with
    the other option differs from the engine by far more than the tolerance (config 3: 5 links x
    10 modes with tip bodies, motors, gravity)."""
    spec, st, mm = CONFIGS[3]
    eng = Engine(spec, st, mm)
    other_gs = LagrangianArm(spec, geometric_stiffening=not st, motor_model=mm)
    other_mm = LagrangianArm(spec, geometric_stiffening=st,
                             motor_model="approximate" if mm == "complete" else "complete")
    q, v, _ = random_state(np.random.default_rng(spec.nq), spec)
    assert rel(eng.h(q, v), other_gs.bias_forces(q, v)) > 1e3 * TOL
    assert rel(eng.M(q), other_gs.mass_matrix(q)) > 1e3 * TOL
    assert rel(eng.M(q), other_mm.mass_matrix(q)) > 1e3 * TOL
