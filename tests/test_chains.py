"""General planar chains (Bascetta et al. section 2, issue 11): prismatic joints with joint angles
and lead-screw motors, root bodies, a flexible base. The engine is held to the independent
Lagrangian reference (reference.lagrange: point masses on Gauss nodes, jets), which builds the
kinematics of these chains by itself from their definition (docs/dynamics.md section 12)."""

from __future__ import annotations

import numpy as np
import pytest

from reference.lagrange import LagrangianArm
from test_crosscheck import assert_frames_agree
from flexarm.arm.spec import ArmSpec, Link, Motor, TipBody, dump_arm, loads_arm
from flexarm.errors import ArmFileError
from flexarm.engine import dynamics, kinematics
from flexarm.engine.layout import BASE_ANGLE, BASE_STATE
from flexarm.engine.model import build_model, make_data
from flexarm.engine.positions import position_pass
from flexarm.engine.tips import (end_effector_from_positions, link_tips, rigid_jacobian,
                                 rigid_tip_and_jacobian)

TOL = 1e-10   # relative to the norm of the quantity: both sides are exact to round-off (the
              # reference's Gauss rules integrate the mode products to ~1e-14, docs/dynamics.md 10)
N_CONFIGS = 16


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def random_link(rng, modes: int, joint: str, base: bool = False) -> Link:
    with_motor = not base and rng.integers(0, 3) > 0
    return Link(float(rng.uniform(0.3, 1.2)), float(rng.uniform(1.0, 50.0)), float(rng.uniform(0.2, 3.0)),
                modes=modes, mode_kind=str(rng.choice(["clamped-free", "clamped-tip"])),
                damping_ratio=float(rng.uniform(0.0, 0.05)), joint=joint,
                joint_angle=float(rng.uniform(-1.5, 1.5)) if rng.integers(0, 3) else 0.0,
                tip=TipBody(float(rng.uniform(0, 0.5)), float(rng.uniform(0, 0.01))) if rng.integers(0, 2) else None,
                motor=(Motor(float(rng.uniform(1e-5, 1e-3)), float(rng.uniform(1.0, 60.0)),
                             float(rng.uniform(0, 0.5)), float(rng.uniform(0, 0.005))) if with_motor else None),
                root=(TipBody(float(rng.uniform(0, 2.0)), float(rng.uniform(0, 0.02)))
                      if not base and rng.integers(0, 3) else None))


def make_config(seed: int):
    """(spec, stiffening, motor model): 1-4 links, 0-6 modes, joint kinds mixed (seed 0: a lone
    prismatic link; 1: a gantry, prismatic + revolute; 2: prismatic-prismatic), a flexible base
    on every third seed."""
    rng = np.random.default_rng(5000 + seed)
    fixed = {0: ["prismatic"], 1: ["prismatic", "revolute"], 2: ["prismatic", "prismatic"]}
    n = len(fixed[seed]) if seed in fixed else int(rng.integers(1, 5))
    kinds = fixed.get(seed) or [str(rng.choice(["revolute", "prismatic"])) for _ in range(n)]
    if seed >= 3 and "prismatic" not in kinds:
        kinds[int(rng.integers(0, n))] = "prismatic"
    links = tuple(random_link(rng, int(rng.integers(0, 7)), k) for k in kinds)
    base = random_link(rng, int(rng.integers(0, 7)), "revolute", base=True) if seed % 3 == 2 else None
    gravity = (float(rng.uniform(-3, 3)), -9.81) if rng.integers(0, 3) else (0.0, 0.0)
    spec = ArmSpec(links=links, gravity=gravity, base=base)
    return spec, bool(rng.integers(0, 4)), "complete" if rng.integers(0, 2) else "approximate"


def random_state(rng, spec: ArmSpec):
    n, nq = spec.n_links, spec.nq
    q = np.concatenate([rng.uniform(-1.5, 1.5, n), 0.05 * rng.normal(size=nq - n)])
    v = np.concatenate([rng.normal(size=n), 0.5 * rng.normal(size=nq - n)])
    return q, v, rng.normal(size=nq)


CONFIGS = [make_config(s) for s in range(N_CONFIGS)]


def _id(i):
    spec, st, mm = CONFIGS[i]
    joints = "".join(link.joint[0] for link in spec.links)
    base = f"b{spec.base.modes}-" if spec.base is not None else ""
    return f"c{i}-{base}{joints}-m{'.'.join(map(str, spec.n_modes))}-{'GS' if st else 'noGS'}-{mm[:4]}"


@pytest.fixture(scope="module", params=range(N_CONFIGS), ids=_id)
def pair(request):
    spec, st, mm = CONFIGS[request.param]
    model = build_model(spec, geometric_stiffening=st, motor_model=mm)
    return spec, LagrangianArm(spec, geometric_stiffening=st, motor_model=mm), model, make_data(model)


def test_mass_matrix_bias_inverse_and_forward_dynamics_agree(pair):
    spec, ref, model, data = pair
    rng = np.random.default_rng(spec.nq)
    for _ in range(2):
        q, v, a = random_state(rng, spec)
        M_ref = ref.mass_matrix(q)
        h_ref = ref.bias_forces(q, v)
        assert rel(dynamics.mass_matrix(model, data, q), M_ref) < TOL, "mass matrix"
        assert rel(dynamics.bias_forces(model, data, q, v), h_ref) < TOL, "bias"
        assert rel(dynamics.rnea(model, data, q, v, a), M_ref @ a + h_ref) < TOL, "inverse dynamics"
        tau = rng.normal(size=spec.n_links)
        # forward dynamics: the solve amplifies the ~1e-14 differences of M and h by kappa(M)
        # (measured at most 4e-13 over these chains), inside TOL
        assert rel(dynamics.forward_dynamics(model, data, q, v, tau),
                   ref.forward_dynamics(q, v, tau)) < TOL, "forward dynamics"
    assert rel(model.K, ref.K) < TOL if ref.K.any() else not model.K.any()


def test_energies_agree(pair):
    spec, ref, model, data = pair
    q, v, _ = random_state(np.random.default_rng(spec.nq + 2), spec)
    e, e_ref = dynamics.energy(model, data, q, v), ref.energy(q, v)
    scale = abs(e_ref.kinetic) + abs(e_ref.elastic) + abs(e_ref.gravitational)
    for part in ("kinetic", "elastic", "gravitational"):
        assert getattr(e, part) == pytest.approx(getattr(e_ref, part), abs=TOL * scale), part


def test_kinematics_agree(pair):
    spec, ref, model, _ = pair
    q, v, _ = random_state(np.random.default_rng(spec.nq + 3), spec)
    scale = sum(link.length for link in spec.links) + np.abs(q[:spec.n_links]).sum()
    assert_frames_agree(kinematics.link_frames(model, q), ref.joint_frames(q), scale)
    for link in range(spec.n_links):
        x = np.linspace(0.0, spec.links[link].length, 4)
        np.testing.assert_allclose(kinematics.point_position(model, q, link, x), ref.point_position(q, link, x),
                                   atol=1e-12 * scale)
        J_ref = ref.jacobian(q, link, x, angle=True)
        assert rel(kinematics.point_jacobian(model, q, link, x, angle=True), J_ref) < 1e-12
    # the compiled tips of the closed loop: deflected tips and velocities, and the rigid Jacobian
    tips = np.zeros((spec.n_links, 4))
    link_tips(*model.kernel_args[:3], q, v, True, tips)
    np.testing.assert_allclose(tips[:, :2], [f[2] for f in ref.joint_frames(q)], atol=1e-12 * scale)
    J_end = ref.jacobian(q)
    np.testing.assert_allclose(tips[-1, 2:], J_end @ v, atol=1e-12 * np.linalg.norm(J_end) * np.linalg.norm(v))
    q0 = q.copy()
    q0[spec.n_links:] = 0.0
    J_rigid = np.zeros((2, spec.n_links))
    rigid_jacobian(model.ilink, model.flink, q[:spec.n_links].copy(), J_rigid)
    assert rel(J_rigid, ref.jacobian(q0)[:, :spec.n_links]) < 1e-12


def test_closed_loop_end_effector_agrees(pair):
    """The mu-tip loop's end-effector kernels against the reference: the deflected end effector
    read off a position pass already in work (also from a pass started in a base frame turned by
    0.7 rad, which the kernel turns back), and the rigid chain's end effector, its velocity
    J theta' and its Jacobian in one pass. Both sides are exact: round-off tolerances as in
    test_kinematics_agree."""
    spec, ref, model, _ = pair
    q, v, _ = random_state(np.random.default_rng(spec.nq + 5), spec)
    n = spec.n_links
    scale = sum(link.length for link in spec.links) + np.abs(q[:n]).sum()
    J_end = ref.jacobian(q)
    out = np.zeros(4)
    for base_angle in (0.0, 0.7):
        work = make_data(model).work
        work[BASE_STATE + BASE_ANGLE] = base_angle
        position_pass(*model.kernel_args, q, work)
        end_effector_from_positions(*model.kernel_args[:3], work, v, out)
        np.testing.assert_allclose(out[:2], ref.joint_frames(q)[-1][2], atol=1e-12 * scale)
        np.testing.assert_allclose(out[2:], J_end @ v,
                                   atol=1e-12 * np.linalg.norm(J_end) * np.linalg.norm(v))
    q0 = q.copy()
    q0[n:] = 0.0
    J = np.zeros((2, n))
    rigid_tip_and_jacobian(model.ilink, model.flink, q, v, J, out)
    J_rigid = ref.jacobian(q0)[:, :n]
    assert rel(J, J_rigid) < 1e-12
    np.testing.assert_allclose(out[:2], ref.joint_frames(q0)[-1][2], atol=1e-12 * scale)
    np.testing.assert_allclose(out[2:], J_rigid @ v[:n],
                               atol=1e-12 * np.linalg.norm(J_rigid) * np.linalg.norm(v[:n]))


def test_the_comparison_has_teeth():
    """Each new ingredient matters far beyond the tolerance at these states: a prismatic joint
    made revolute, the root bodies removed, the base 10 % longer (its joint angle alone would
    not do: without gravity it turns the whole chain, and M, h are invariant to that)."""
    spec, st, mm = CONFIGS[5]
    assert spec.base is not None and any(link.root for link in spec.links)
    model = build_model(spec, geometric_stiffening=st, motor_model=mm)
    data = make_data(model)
    q, v, _ = random_state(np.random.default_rng(1), spec)
    M, h = dynamics.mass_matrix(model, data, q), dynamics.bias_forces(model, data, q, v)
    swapped = tuple(Link(**{**link.__dict__, "joint": "revolute"}) for link in spec.links)
    no_root = tuple(Link(**{**link.__dict__, "root": None}) for link in spec.links)
    longer = Link(**{**spec.base.__dict__, "length": 1.1 * spec.base.length})
    for other in (ArmSpec(links=swapped, gravity=spec.gravity, base=spec.base),
                  ArmSpec(links=no_root, gravity=spec.gravity, base=spec.base),
                  ArmSpec(links=spec.links, gravity=spec.gravity, base=longer)):
        ref = LagrangianArm(other, geometric_stiffening=st, motor_model=mm)
        assert rel(M, ref.mass_matrix(q)) + rel(h, ref.bias_forces(q, v)) > 1e4 * TOL


def test_prismatic_rigid_carriage_is_a_point_mass_on_a_slide():
    """A rigid link on a slide along x (joint_angle pi/2: the link hangs along y): M = m_total
    for the slide, the link's rotary inertia does not enter; a lead screw adds N^2 J_r (rad/m),
    gravity along the slide gives the force m_total g."""
    m, mr, Jr, N = 2.0, 3.0, 1e-4, 2 * np.pi / 0.01     # a 10 mm lead: N = 628 rad/m
    spec = ArmSpec(links=(Link(0.5, 1.0, m, modes=0, joint="prismatic", joint_angle=np.pi / 2,
                               root=TipBody(mr, 0.1), motor=Motor(Jr, N)),), gravity=(-9.81, 0.0))
    model = build_model(spec)
    data = make_data(model)
    M = dynamics.mass_matrix(model, data, [0.2])
    assert M[0, 0] == pytest.approx(m + mr + N**2 * Jr, rel=1e-14)
    assert dynamics.gravity_forces(model, data, [0.2])[0] == pytest.approx((m + mr) * 9.81, rel=1e-14)


def test_arm_file_keys_round_trip_and_errors():
    text = """
[base]
length = 1.5
EI = 2000.0
mass = 4.0
modes = 2
joint_angle = 1.5707963267948966
[base.tip]
mass = 0.5

[[link]]
length = 0.6
EI = 20.0
mass = 0.8
joint = "prismatic"
joint_angle = -1.0
[link.root]
mass = 1.5
inertia = 0.01
[link.motor]
rotor_inertia = 1e-5
gear_ratio = 628.0
"""
    spec = loads_arm(text)
    assert spec.base.modes == 2 and spec.links[0].joint == "prismatic"
    assert spec.links[0].root.mass == 1.5 and spec.links[0].joint_angle == -1.0
    assert spec.nq == 1 + 2 + 2
    assert loads_arm(dump_arm(spec)) == spec
    assert build_model(spec).q_names == ("theta1", "qb.1", "qb.2", "q1.1", "q1.2")
    for bad, fragment in (('joint = "screw"', 'link[1].joint = "screw": expected one of: "revolute", "prismatic"'),
                          ("joint_angle = 1e9", "link[1].joint_angle = 1000000000.0: expected a finite number within +-100 (rad)")):
        with pytest.raises(ArmFileError, match=None) as err:
            loads_arm(text.replace('joint = "prismatic"', bad) if "screw" in bad
                      else text.replace("joint_angle = -1.0", bad))
        assert fragment in str(err.value)
    with pytest.raises(ArmFileError) as err:
        loads_arm(text.replace("[base.tip]", "[base.motor]"))
    assert "base.motor" in str(err.value) and "unknown key" in str(err.value)


def test_beam_on_a_free_carriage_against_finite_elements():
    """A gantry's hanging beam (prismatic joint, joint_angle -pi/2: the slide is across the beam)
    with a 5 kg carriage as the root body and a tip body, linearised at rest: the flexible
    frequencies of eig(K, M(0)) against the Hermite FE model of the same system (free root
    translation with the carriage's mass, clamped root rotation; reference.fe_frame).

    Ritz with 8 'clamped-tip' modes converges from above; measured 3e-8, 3e-7, 7e-7 relative on
    the first three (FE with 80 elements is converged to 2e-8 there), so 2e-6. The carriage
    matters: the same beam on a fixed root (the cantilever) is 1.5 % to 13 % lower."""
    from reference.fe_frame import carriage_beam_frequencies_hz
    import scipy.linalg

    l, EI, m, m_c, m_t, J_t = 1.2, 150.0, 2.4, 5.0, 0.6, 0.004
    spec = ArmSpec(links=(Link(l, EI, m, modes=8, mode_kind="clamped-tip", joint="prismatic",
                               joint_angle=-np.pi / 2, root=TipBody(m_c, 0.3), tip=TipBody(m_t, J_t)),))
    model = build_model(spec)
    M = dynamics.mass_matrix(model, make_data(model), np.zeros(model.nq))
    omega2 = scipy.linalg.eigh(model.K, M, eigvals_only=True)
    assert abs(omega2[0]) < 1e-9 * omega2[1]                  # the free translation
    engine = np.sqrt(omega2[1:4]) / (2 * np.pi)
    fe = carriage_beam_frequencies_hz(l, EI, m, m_c, m_t, J_t, elements=80)[:3]
    assert np.all(engine >= fe * (1 - 1e-9))
    np.testing.assert_allclose(engine, fe, rtol=2e-6)
    clamped = carriage_beam_frequencies_hz(l, EI, m, 1e12, m_t, J_t, elements=80)[:3]
    assert np.all(np.abs(clamped / fe - 1) > 5e-3)


@pytest.mark.parametrize("name", ["gantry_beam", "mast_arm"])
def test_free_motion_of_the_bundled_chains_conserves_energy(name):
    """10 s of free motion (no torque, no damping; gravity on) from a moving, deflected start:
    the total energy (kinetic + elastic + gravitational, from the independent energy kernel)
    stays within 1e-9 of its start (measured 8e-13 and 6e-14 relative with DP5 at rtol 1e-12:
    the drift is the integrator's, ~ steps x rtol)."""
    from flexarm.arm.examples import load_example
    from flexarm.sim.simulate import simulate

    model = build_model(load_example(name))
    q0 = np.zeros(model.nq)
    q0[model.n_links:] = 0.002
    v0 = np.zeros(model.nq)
    v0[0] = 0.5                      # 0.5 m/s of the carriage; 0.5 rad/s of the shoulder
    run = simulate(model, t_end=10.0, dt_out=0.01, q0=q0, v0=v0, rtol=1e-12, atol=1e-14)
    energy = run.total_energy
    assert run.status == "ok"
    assert np.max(np.abs(run.q[:, 0] - q0[0])) > 0.5        # it did move: 5 m or a swing
    assert np.max(np.abs(energy - energy[0])) < 1e-9 * abs(energy[0])


def test_rigid_model_and_modes_of_the_new_chains():
    """The rigid model of an arm on a flexible mast makes the base rigid too (nq = n_links) and
    its M is the joint block of the flexible M at q_e = 0; modes() without theta linearises at
    the file's initial_theta (a carriage position in m for the gantry)."""
    from dataclasses import replace

    from flexarm.arm.examples import load_example
    from flexarm.control.feedforward import rigid_model
    from flexarm.linear.modal import modes

    spec = load_example("mast_arm")
    flexible, rigid = build_model(spec), rigid_model(spec)
    assert rigid.nq == rigid.n_links == 2
    q = np.zeros(flexible.nq)
    q[:2] = (0.4, -0.7)
    M = dynamics.mass_matrix(flexible, make_data(flexible), q)
    assert rel(dynamics.mass_matrix(rigid, make_data(rigid), q[:2]), M[:2, :2]) < 1e-14
    gantry = build_model(replace(load_example("gantry_beam"), initial_theta=(0.3,)))
    assert modes(gantry).theta_rad.tolist() == [0.3]


def test_mu_tip_rate_of_a_chain_with_a_prismatic_joint():
    """Damaren's mu-tip on a gantry-like chain (slide + revolute wrist, flexible links): the
    consistent mu-tip rate is the time derivative of the mu-tip position (central difference,
    h = 1e-6: truncation ~ h^2 |x'''| ~ 1e-12), and at mu = 0 it is the rigid chain's
    J_theta theta' whose slide column is the rail direction."""
    spec = ArmSpec(links=(Link(0.8, 30.0, 1.0, modes=2, joint="prismatic", joint_angle=-np.pi / 2,
                               root=TipBody(4.0, 0.01)),
                          Link(0.4, 10.0, 0.4, modes=2, tip=TipBody(0.3, 0.001))))
    model = build_model(spec)
    rng = np.random.default_rng(7)
    q, v, _ = random_state(rng, spec)
    h = 1e-6
    for mu in (0.0, 0.6, 1.0):
        numeric = (kinematics.mu_tip_position(model, q + h * v, mu)
                   - kinematics.mu_tip_position(model, q - h * v, mu)) / (2 * h)
        np.testing.assert_allclose(kinematics.mu_tip_rate(model, q, v, mu, consistent=True), numeric,
                                   atol=1e-8 * np.linalg.norm(numeric))
    J = np.zeros((2, 2))
    rigid_jacobian(model.ilink, model.flink, q[:2].copy(), J)
    np.testing.assert_allclose(J[:, 0], [1.0, 0.0], atol=1e-15)


def test_chain_polylines_draw_the_base_the_slides_and_the_links():
    """What the snapshots and the animation draw: the mast from the origin to joint 1, a
    prismatic joint's travel along its rail, and every link as point_position gives it."""
    from flexarm.arm.examples import load_example

    mast = build_model(load_example("mast_arm"))
    q = np.array([0.3, -0.5, 0.01, 0.02, -0.01])
    lines = kinematics.chain_polylines(mast, q, points=7)
    assert len(lines) == 3
    np.testing.assert_allclose(lines[0][0], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(lines[0][-1], kinematics.link_frames(mast, q).origins[0], atol=1e-14)
    for i in range(2):
        stations = np.linspace(0, mast.spec.links[i].length, 7)
        np.testing.assert_allclose(lines[1 + i], kinematics.point_position(mast, q, i, stations), atol=1e-14)
    gantry = build_model(load_example("gantry_beam"))
    rail, beam = kinematics.chain_polylines(gantry, [0.4, 0.0, 0.0], points=5)
    np.testing.assert_allclose(rail, [[0.0, 0.0], [0.4, 0.0]], atol=1e-15)
    np.testing.assert_allclose(beam[-1], [0.4, -1.2], atol=1e-14)


def test_a_massless_slide_is_named_in_one_line():
    from flexarm.errors import ModelError

    model = build_model(ArmSpec(links=(Link(1.0, 1.0, 0.0, modes=0, joint="prismatic"),)))
    with pytest.raises(ModelError, match="coordinate 'theta1' .link 1.: link 1 and everything outboard of "
                                         "joint 1 have no mass to slide"):
        dynamics.forward_dynamics(model, make_data(model), [0.0], [0.0], [1.0])


def test_mu_tip_closes_the_loop_on_a_slide_with_a_wrist():
    """The compiled rigid Jacobian of mixed chains (slide, revolute, on a flexible base) against
    a central difference of the rigid tip (h = 1e-6: truncation ~ h^2 ~ 1e-12 m), and the mu-tip
    PD with its default mu (0.4 here: 0.96 grows at 4.2 1/s) moving the slide 0.3 m and the
    wrist 30 deg: without gravity a PD has no droop, so the joints settle on the target (the
    slowest linearised pole decays at 3.35 1/s: after 7 s e^-23 of the transient, below the
    integrator's 1e-9 tolerance; measured 5e-12)."""
    from dataclasses import replace

    from flexarm.arm.examples import load_example
    from flexarm.control.plan import plan_run
    from flexarm.sim.simulate import simulate

    slide = ArmSpec(links=(Link(0.8, 30.0, 1.0, modes=2, joint="prismatic", joint_angle=-np.pi / 2,
                                root=TipBody(4.0, 0.01)),
                           Link(0.4, 10.0, 0.4, modes=2, tip=TipBody(0.3, 0.001))))
    on_mast = replace(load_example("mast_arm"), links=(
        replace(load_example("mast_arm").links[0], joint="prismatic"), load_example("mast_arm").links[1]))
    h = 1e-6
    for spec in (slide, on_mast):
        model = build_model(spec)
        theta = np.array([0.3, 0.7])
        J = np.zeros((2, 2))
        rigid_jacobian(model.ilink, model.flink, theta.copy(), J)
        for k in range(2):
            step = np.zeros(model.nq)
            step[k] = h
            q = np.concatenate([theta, np.zeros(model.nq - 2)])
            numeric = (kinematics.tip_positions(model, q + step, deflected=False)[-1]
                       - kinematics.tip_positions(model, q - step, deflected=False)[-1]) / (2 * h)
            np.testing.assert_allclose(J[:, k], numeric, atol=1e-9)
    model = build_model(slide)
    target = np.array([0.3, np.radians(40.0)])
    plan = plan_run(model, start=[0.0, np.radians(10.0)], to=target, controller="mu-tip",
                    duration=1.0, t_end=8.0)
    run = simulate(model, plan.trajectory, plan.controller, **plan.settings)
    assert run.status == "ok"
    assert plan.controller.mu == 0.4
    np.testing.assert_allclose(run.theta[-1], target, atol=1e-8)
