"""Forward dynamics by the articulated-body recursion (docs/dynamics.md section 7b) against the
mass-matrix route and the independent Lagrangian reference, and the factorised stiffening
contractions (section 3) against the direct O(n^4) sums over the packed G3, G4."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reference.lagrange import LagrangianArm
from test_chains import random_link, random_state, rel
from flexarm.arm.examples import load_example
from flexarm.arm.spec import ArmSpec
from flexarm.engine import layout as L
from flexarm.engine.forward_dynamics import articulated_route, mass_matrix_route
from flexarm.engine.model import build_model, make_data
from flexarm.engine.positions import position_pass
from flexarm.engine.rnea import rnea_kernel
from flexarm.link.beam import make_basis, modal_integrals, stiffening_factors

TOL = 1e-10   # relative (vector norms): both routes are exact to round-off; what differs is the
              # order of the operations, amplified by kappa(M) (measured <= 1e-12 below)
N_CHAINS = 24


def make_chain(seed: int):
    """(spec, stiffening, motor model): 1-8 links, 0-6 modes each, revolute and prismatic joints,
    motors, root and tip bodies; a flexible base on every third seed."""
    rng = np.random.default_rng(9100 + seed)
    n = 1 + seed % 8
    kinds = [str(rng.choice(["revolute", "revolute", "prismatic"])) for _ in range(n)]
    links = tuple(random_link(rng, int(rng.integers(0, 7)), k) for k in kinds)
    base = random_link(rng, int(rng.integers(0, 7)), "revolute", base=True) if seed % 3 == 2 else None
    gravity = (float(rng.uniform(-3, 3)), -9.81) if rng.integers(0, 3) else (0.0, 0.0)
    return (ArmSpec(links=links, gravity=gravity, base=base), bool(rng.integers(0, 4)),
            "complete" if seed % 2 else "approximate")


CHAINS = [make_chain(s) for s in range(N_CHAINS)]


def both_routes(model, data, q, v, tau):
    a_mm, a_ab = np.zeros(model.nq), np.zeros(model.nq)
    s_mm = mass_matrix_route(*model.kernel_args, data.work, q, v, tau, a_mm)
    s_ab = articulated_route(*model.kernel_args, data.work, q, v, tau, a_ab)
    assert s_mm == 0 and s_ab == 0
    return a_mm, a_ab


@pytest.mark.parametrize("seed", range(N_CHAINS))
def test_articulated_body_agrees_with_the_mass_matrix(seed):
    spec, stiffening, motor_model = CHAINS[seed]
    model = build_model(spec, geometric_stiffening=stiffening, motor_model=motor_model)
    data = make_data(model)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        q, v, f = random_state(rng, spec)
        for tau in (rng.normal(size=spec.n_links), f):      # joint torques; a full force
            a_mm, a_ab = both_routes(model, data, q, v, tau)
            assert rel(a_ab, a_mm) < TOL


@pytest.mark.parametrize("seed", [0, 2, 3, 5, 10, 11])
def test_articulated_body_agrees_with_the_lagrangian_reference(seed):
    spec, stiffening, motor_model = CHAINS[seed]
    model = build_model(spec, geometric_stiffening=stiffening, motor_model=motor_model)
    ref = LagrangianArm(spec, geometric_stiffening=stiffening, motor_model=motor_model)
    q, v, _ = random_state(np.random.default_rng(seed), spec)
    tau = np.linspace(-1.0, 1.0, spec.n_links)
    _, a_ab = both_routes(model, make_data(model), q, v, tau)
    assert rel(a_ab, ref.forward_dynamics(q, v, tau)) < TOL


def test_the_damaren_arm_with_motors_and_a_singular_end():
    model = build_model(load_example("damaren1998"))
    data = make_data(model)
    q, v = np.full(model.nq, 0.1), np.full(model.nq, -0.2)
    a_mm, a_ab = both_routes(model, data, q, v, np.array([1.0, -0.5]))
    assert rel(a_ab, a_mm) < 1e-13      # nq = 6, kappa(M) ~ 1e3: round-off only
    # a massless free end: the articulated recursion reports the coordinate whose pivot failed
    first = load_example("damaren1998").links[0]
    spec = ArmSpec(links=(first, dataclasses.replace(first, mass=0.0, modes=0, tip=None, motor=None)))
    model = build_model(spec)
    out = np.zeros(model.nq)
    status = articulated_route(*model.kernel_args, make_data(model).work, np.zeros(model.nq),
                               np.zeros(model.nq), np.zeros(2), out)
    assert status == 1 + model.q_names.index("theta2")


@pytest.mark.parametrize("kind,n", [("clamped-free", 2), ("clamped-free", 7), ("pinned-free", 10),
                                    ("clamped-free", 16)])
def test_stiffening_factors_reproduce_g3_and_g4(kind, n):
    basis = make_basis(kind, n, 0.8)
    mi = modal_integrals(basis, 2.5, 3.0)
    U, B = stiffening_factors(basis, 2.5)
    # the factors come from the SVD of the same Gauss samples, truncated at 1e-15 sigma_max:
    # G3, G4 agree to round-off relative to their largest entries
    assert np.abs(np.einsum("rjk,rlm->jklm", U, U) - mi.G4).max() < 1e-13 * np.abs(mi.G4).max()
    assert np.abs(np.einsum("rjk,rm->jkm", U, B) - mi.G3).max() < 1e-13 * np.abs(mi.G3).max()
    assert U.shape[0] <= min(n * (n + 1) // 2, 3 * n + 4)   # the rank stays ~2.7 n (the cost claim)


def test_factorised_contractions_equal_the_direct_sums():
    """Hq, Jg, Meff, J of the position pass and the elastic velocity terms of the recursion,
    against the direct sums over the packed G3, G4 (the O(n^4) form this replaces)."""
    model = build_model(load_example("damaren1998"))
    spec = model.spec
    spec = ArmSpec(links=tuple(dataclasses.replace(link, modes=6) for link in spec.links),
                   gravity=spec.gravity)
    model = build_model(spec)
    data = make_data(model)
    rng = np.random.default_rng(3)
    q, v = rng.normal(size=model.nq) * 0.2, rng.normal(size=model.nq)
    position_pass(*model.kernel_args, q, data.work)
    w, mod = data.work, model.modal
    for i in range(model.ilink.shape[0]):
        row = model.ilink[i]
        n, qo = row[L.N_MODES], row[L.Q0]
        qe, ve = q[qo:qo + n], v[qo:qo + n]
        G3 = mod[row[L.OFF_G3]:row[L.OFF_G3] + n**3].reshape(n, n, n)
        G4 = mod[row[L.OFF_G4]:row[L.OFF_G4] + n**4].reshape(n, n, n, n)
        Mee = mod[row[L.OFF_MEE]:row[L.OFF_MEE] + n * n].reshape(n, n)
        G2 = mod[row[L.OFF_G2]:row[L.OFF_G2] + n * n].reshape(n, n)
        E = np.einsum("klm,k->lm", G3, qe)
        G3q = np.einsum("jkm,m->jk", G3, qe)
        W = np.einsum("jklm,k,l->jm", G4, qe, qe)
        H = mod[row[L.OFF_H]:row[L.OFF_H] + n]
        block = lambda off, size: w[row[off]:row[off] + size]  # noqa: E731
        assert rel(block(L.OFF_HQ, n), H - 0.5 * E.T @ qe + G3q @ qe) < 1e-13
        assert rel(block(L.OFF_MEFF, n * n), (Mee + W).ravel()) < 1e-13
        assert rel(block(L.OFF_JG, n), Mee @ qe - G2 @ qe + 0.5 * W @ qe) < 1e-13
        # the recursion's gyroscopic and G4 velocity rows (section 5), via rnea's scratch
        rnea_kernel(*model.kernel_args, w, q, v, np.zeros(model.nq), False, np.zeros(model.nq))
        wd = w[row[L.OFF_WORK] + L.W_WD]
        direct = 2 * wd * (E - E.T) @ ve + np.einsum("jklm,k,l,m->j", G4, qe, ve, ve)
        assert rel(block(L.OFF_QG, n), direct) < 1e-13
