"""Downstream analyses of spatial arms (issue 12, docs/spatial.md section 11): J_alpha sweeps
(Damaren Figs. 2-5), `flexarm modes --equilibrium gravity`, `--modes-per-link` on spatial links
and `flexarm sweep`. Checked against the planar engine (a planar arm written as a spatial file,
and spatial_waist's planar twin), symmetry, closed-form beams and a finite-difference
linearisation of the forward dynamics."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.optimize

from flexarm import linear as fl
from flexarm.arm.examples import load_example
from flexarm.arm.spec import ArmSpec, Link, SpatialLink, TipBody, dump_arm, load_arm
from flexarm.cli.main import main
from flexarm.engine.dynamics import forward_dynamics, rnea
from flexarm.engine.model import build_model, make_data
from flexarm.engine.spatial_model import build_spatial_model
from flexarm.errors import OptionError
from flexarm.linear.spatial_modes import spatial_modal
from flexarm.studies.sweep import design_points, evaluate_points, make_sweep

PI_BETA_L = (1.8751040687119611, 4.6940911329741745)   # clamped-free beam: cos(bl) cosh(bl) = -1


def _json(capsys, *argv) -> dict:
    capsys.readouterr()
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def _as_spatial_file(spec: ArmSpec, tmp_path, name: str) -> ArmSpec:
    """The planar arm written as a `space = "spatial"` file and read back."""
    spatial = replace(spec, space="spatial", gravity=(spec.gravity[0], spec.gravity[1], 0.0))
    path = tmp_path / f"{name}.toml"
    path.write_text(dump_arm(spatial))
    return load_arm(path)


def _planar_twin(spec: ArmSpec, gravity=(0.0, 0.0)) -> ArmSpec:
    """spatial_waist's shoulder and elbow links as a planar arm. The waist column is fixed in
    their vertical plane and the arm is symmetric about it, so at rest the in-plane coordinates
    (shoulder, elbow, in-plane bending) decouple from the out-of-plane ones (waist, out-of-plane
    bending, torsion): the in-plane modes are this arm's. The plane's axes are world (x, -z), so
    world gravity (0, 0, -g) is (0, +g) here."""
    links = tuple(replace(link, spatial=None) for link in spec.links[1:])
    return ArmSpec(links=links, gravity=tuple(gravity), name="planar twin")


def _nearest(values: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Index into values of the nearest entry to each target."""
    return np.argmin(np.abs(values[:, None] - targets[None, :]), axis=0)


# --------------------------------------------------------------------------------------------
# 1. J_alpha sweeps
# --------------------------------------------------------------------------------------------
SWEEPS = [("mass_ratio", np.geomspace(0.1, 1e3, 60)), ("theta2", np.radians(np.linspace(1.0, 179.0, 60))),
          ("tip_inertia_ratio", np.geomspace(1e-4, 1.0, 60)), ("rotor_inertia_ratio", np.geomspace(1e-4, 1.0, 60))]


@pytest.mark.parametrize("parameter, values", SWEEPS, ids=[s[0] for s in SWEEPS])
def test_damarens_sweeps_of_his_arm_written_as_a_spatial_file_are_the_planar_ones(parameter, values, tmp_path):
    """Damaren Figs. 2-5 through both engines. The mass matrices agree to ~1e-14
    (tests/test_spatial.py); J_alpha is a ratio of tip motions down to 1e-4 of the rigid one, so
    its error is taken absolute (observed up to 7e-10 on the rotor sweep, where large rotors make
    M ill-conditioned); 1e-8 is the issue's bound."""
    planar_arm = fl.damaren_arm(10.0)
    spatial_arm = _as_spatial_file(planar_arm, tmp_path, "damaren")
    assert spatial_arm.space == "spatial"
    planar = fl.jalpha_sweep(planar_arm, parameter, values)
    spatial = fl.jalpha_sweep(spatial_arm, parameter, values)
    assert spatial.method == planar.method
    assert np.max(np.abs(spatial.frequencies_hz / planar.frequencies_hz - 1)) < 1e-8
    assert np.max(np.abs(spatial.j_alpha - planar.j_alpha)) < 1e-8


def test_the_elbow_sweep_of_spatial_waist_carries_its_planar_twins_modes():
    """Every mode of the planar twin (shoulder and elbow in their plane, planar engine) is a mode
    of the spatial arm at the same frequency and J_alpha (the 3-D position task of a mode in the
    plane is the planar (x, y) task); the rest are out of the plane."""
    spec = load_example("spatial_waist")
    elbow = np.radians(np.linspace(-170.0, 170.0, 35))
    spatial = fl.jalpha_sweep(spec, "theta3", elbow, theta=(0.3, 0.5, 0.0))
    planar = fl.jalpha_sweep(_planar_twin(spec), "theta2", elbow, theta=(0.5, 0.0))
    assert spatial.frequencies_hz.shape[1] == 2 * (2 + 1 + 1) and planar.frequencies_hz.shape[1] == 4
    for b in range(elbow.size):
        match = _nearest(spatial.frequencies_hz[b], planar.frequencies_hz[b])
        # M agrees to ~1e-14 between the engines, and the modes here are well separated
        assert np.max(np.abs(spatial.frequencies_hz[b, match] / planar.frequencies_hz[b] - 1)) < 1e-9
        assert np.max(np.abs(spatial.j_alpha[b, match] - planar.j_alpha[b])) < 1e-8
    # the elbow angle matters: J_alpha of the first mode changes by more than a factor 2
    assert np.ptp(np.log(spatial.j_alpha[:, 0])) > math.log(2.0)


def test_jalpha_of_spatial_waist_does_not_depend_on_the_waist_angle():
    """Turning the whole arm about the fixed vertical waist axis is a symmetry (the measure has
    no gravity, and spatial_waist's gravity lies along that axis anyway): the mass matrix in joint
    coordinates is unchanged and the task Jacobian turns rigidly, so the frequencies and every
    finite J_alpha are constant. Observed spread 1e-14 relative; 1e-10 leaves round-off room."""
    spec = load_example("spatial_waist")
    waist = np.linspace(0.0, 2 * np.pi, 25)
    sweep = fl.jalpha_sweep(spec, "theta1", waist, theta=(0.0, 0.5, 1.0))
    assert np.max(np.abs(sweep.frequencies_hz / sweep.frequencies_hz[0] - 1)) < 1e-10
    finite = np.isfinite(sweep.j_alpha[0])
    assert finite.sum() >= 6 and np.all(np.isfinite(sweep.j_alpha[:, finite]))
    assert np.max(np.abs(sweep.j_alpha[:, finite] / sweep.j_alpha[0, finite] - 1)) < 1e-10


def test_a_spatial_sweep_agrees_with_spatial_modal_point_by_point_still_modes_included():
    """The batched sweep (affine M, batched Cholesky) against one `spatial_modal` per point with
    gravity off (its own eigen-solver), at the straight arm, where the torsion modes are not moved
    by any joint: both report them as J_alpha = inf; and a 'clamped-tip' arm, whose sweep rebuilds
    the model per value."""
    spec = replace(load_example("spatial_waist"), gravity=(0.0, 0.0, 0.0))
    clamped_tip = replace(spec, links=tuple(replace(link, mode_kind="clamped-tip") for link in spec.links))
    for arm, method in ((spec, "affine"), (clamped_tip, "rebuild")):
        ratios = np.array([0.5, 2.0, 8.0])
        sweep = fl.jalpha_sweep(arm, "mass_ratio", ratios, theta=(0.0, 0.0, 0.0))
        assert sweep.method == method
        for b, ratio in enumerate(ratios):
            links = tuple(replace(link, tip=replace(link.tip or TipBody(), mass=ratio * link.mass))
                          for link in arm.links)
            one = spatial_modal(build_spatial_model(replace(arm, links=links)), (0.0, 0.0, 0.0))
            assert np.max(np.abs(sweep.frequencies_hz[b] / one.frequencies_hz - 1)) < 1e-9
            assert np.array_equal(np.isinf(sweep.j_alpha[b]), np.isinf(one.j_alpha))
            finite = np.isfinite(one.j_alpha)
            assert np.max(np.abs(sweep.j_alpha[b, finite] / one.j_alpha[finite] - 1)) < 1e-8
        assert np.isinf(sweep.j_alpha).sum() >= 2 * ratios.size     # the two torsion modes


def test_jalpha_sweep_task_and_angle_belong_to_their_engines():
    with pytest.raises(OptionError, match="^task 'pose': None for a planar arm"):
        fl.jalpha_sweep(fl.damaren_arm(), "theta2", [1.0], task="pose")
    with pytest.raises(OptionError, match="^angle True: None for a spatial arm"):
        fl.jalpha_sweep(load_example("spatial_waist"), "theta2", [1.0], angle=True)
    with pytest.raises(OptionError, match="^task 'top'"):
        fl.jalpha_sweep(load_example("spatial_waist"), "theta2", [1.0], task="top")
    with pytest.raises(OptionError, match="^parameter 'theta4': expected theta1..theta3"):
        fl.jalpha_sweep(load_example("spatial_waist"), "theta4", [1.0])
    pose = fl.jalpha_sweep(load_example("spatial_waist"), "theta3", [0.5, 1.0], task="pose")
    position = fl.jalpha_sweep(load_example("spatial_waist"), "theta3", [0.5, 1.0])
    assert not np.allclose(pose.j_alpha[:, 0], position.j_alpha[:, 0])


# --------------------------------------------------------------------------------------------
# 2. flexarm modes --equilibrium gravity
# --------------------------------------------------------------------------------------------
def test_modes_about_the_sag_under_gravity_match_a_finite_difference_linearisation(capsys, tmp_path):
    """Planar: Bascetta's prototype standing in a vertical plane. Independently of the command's
    Newton iteration and gravity-stiffness differences, the sag is found by scipy's root finder
    on the elastic rows of the inverse dynamics, and the stiffness by central differences of the
    forward dynamics at rest under the holding torques: d qdd / dq = -M^-1 K_t, whose
    eigenvalues are -omega^2 (rigid modes: -sign omega^2). Step 1e-6 of each coordinate's scale:
    truncation ~1e-12, round-off ~1e-10 relative; the bound is 1e-6."""
    spec = replace(load_example("bascetta_prototype"), gravity=(0.0, -9.81), initial_theta=(0.4, 0.9))
    path = tmp_path / "standing.toml"
    path.write_text(dump_arm(spec))
    sagged = _json(capsys, "modes", str(path), "--equilibrium", "gravity", "--json")
    straight = _json(capsys, "modes", str(path), "--json")
    assert sagged["equilibrium"] == "gravity" and straight["equilibrium"] == "undeformed"

    model = build_model(spec)
    data = make_data(model)
    n, zero = model.n_links, np.zeros(model.nq)
    theta = np.array(spec.initial_theta)
    sag = scipy.optimize.root(lambda qe: rnea(model, data, np.r_[theta, qe], zero, zero)[n:] / 9.81,
                              np.zeros(model.nq - n), tol=1e-14).x
    q0 = np.r_[theta, sag]
    hold = rnea(model, data, q0, zero, zero)[:n]
    A21 = np.zeros((model.nq, model.nq))
    for j in range(model.nq):
        h = 1e-6 * (1.0 if j < n else 0.4)
        e = np.zeros(model.nq)
        e[j] = h
        A21[:, j] = (forward_dynamics(model, data, q0 + e, zero, hold)
                     - forward_dynamics(model, data, q0 - e, zero, hold)) / (2 * h)
    w2 = np.sort(np.linalg.eigvals(-A21).real)
    signed = np.r_[np.sign(sagged["rigid_frequencies_hz"]) * np.square(sagged["rigid_frequencies_hz"]),
                   np.square(sagged["frequencies_hz"])] * (2 * np.pi) ** 2
    assert np.max(np.abs(w2 - np.sort(signed)) / np.abs(np.sort(signed))) < 1e-6
    # the sag matters here: about the undeformed arm the frequencies are off by far more
    change = np.abs(np.array(straight["frequencies_hz"]) / sagged["frequencies_hz"] - 1)
    assert change.max() > 1e-4


def test_spatial_waist_about_its_sag_has_its_planar_twins_sagged_modes(capsys):
    """Spatial: the command's modes of spatial_waist about its sag under gravity contain the
    planar twin's (planar engine, its own Newton sag and gravity stiffness), free and locked
    joints. Both take the gravity stiffness by fourth-order differences (~1e-12) of
    independently computed gravity forces; bound 1e-8."""
    spec = load_example("spatial_waist")
    twin = build_model(_planar_twin(spec, gravity=(0.0, 9.81)))
    for joints in ("free", "locked"):
        data = _json(capsys, "modes", "spatial_waist", "--theta", "0.7,0.3,0.8", "--equilibrium", "gravity",
                     "--joints", joints, "--json")
        planar = fl.modes(twin, (0.3, 0.8), joints=joints, equilibrium="gravity")
        spatial = np.array(data["frequencies_hz"])
        match = _nearest(spatial, planar.frequencies_hz)
        assert np.max(np.abs(spatial[match] / planar.frequencies_hz - 1)) < 1e-8
        if joints == "free":    # the sag changes them: the undeformed linearisation differs
            undeformed = fl.modes(twin, (0.3, 0.8))
            assert np.max(np.abs(undeformed.frequencies_hz / planar.frequencies_hz - 1)) > 1e-4
            rigid = np.array(data["rigid_frequencies_hz"])
            assert np.max(np.abs(rigid[_nearest(rigid, planar.rigid_frequencies_hz)]
                                 / planar.rigid_frequencies_hz - 1)) < 1e-8


def test_the_export_about_the_sag_has_the_printed_modes_as_poles(capsys, tmp_path):
    """`--export` linearises about the same point as the table: the undamped poles of the saved
    A are +-j omega of the printed vibration modes (the bundled arm is undamped)."""
    path = tmp_path / "sag.npz"
    data = _json(capsys, "modes", "spatial_waist", "--theta", "0,0.3,0.8", "--equilibrium", "gravity",
                 "--json", "--export", str(path))
    lin = fl.load_npz(path)
    assert str(lin.equilibrium) == "gravity"
    poles = np.sort(np.abs(np.linalg.eigvals(lin.A).imag))[::2] / (2 * np.pi)   # conjugate pairs
    top = poles[-len(data["frequencies_hz"]):]
    # A's norm is ~1e9 s^-2 (kHz torsion): eigenvalues to ~1e-12 relative of the largest
    assert np.max(np.abs(top / np.array(data["frequencies_hz"]) - 1)) < 1e-7


# --------------------------------------------------------------------------------------------
# 3. --modes-per-link on spatial arms
# --------------------------------------------------------------------------------------------
def _one_spatial_link(path, modes=2, GJ=200.0) -> None:
    """A uniform spatial link on a joint about z (in-plane bending with the joint: a pinned-free
    beam), no hub, tip or motor: out of the plane it is clamped-free, and twisting, a shaft. The
    three families are far apart (pinned-free 7.7, 24.8 Hz; clamped-free from 55 Hz; torsion
    140 Hz), so each closed-form value is matched to the nearest computed frequency."""
    link = Link(length=0.8, EI=3.0, mass=0.6, modes=modes, mode_kind="clamped-free",
                spatial=SpatialLink(EI_y=3000.0, GJ=GJ, polar_mass=1e-3 if GJ else 0.0, modes_out_of_plane=modes,
                                    torsion_modes=1 if GJ else 0))
    path.write_text(dump_arm(ArmSpec(links=(link,), space="spatial", gravity=(0.0, 0.0, 0.0))))


def _pinned_free_beta_l(count: int) -> np.ndarray:
    """tan(beta l) = tanh(beta l): 3.9266, 7.0686, ..."""
    return np.array([scipy.optimize.brentq(lambda b: math.tan(b) - math.tanh(b), (k + 1.25) * math.pi - 0.3,
                                           (k + 1.25) * math.pi + 0.1) for k in range(count)])


def test_more_modes_per_link_converge_to_the_closed_form_beams_of_a_spatial_link(capsys, tmp_path):
    """`--modes-per-link N` gives N bending modes in each plane and keeps the file's torsion.
    In the plane, the free joint makes a pinned-free beam: the clamped-free modes converge to it
    from above (Rayleigh-Ritz), about as N^-5 (docs/spatial.md section 11). Out of the plane and
    in torsion the basis is exact at every N (1e-9: the Gauss integrals)."""
    path = tmp_path / "link.toml"
    _one_spatial_link(path)
    l, rho = 0.8, 0.6 / 0.8
    scale = 1.0 / (2 * math.pi * l**2)
    pinned = _pinned_free_beta_l(2) ** 2 * scale * math.sqrt(3.0 / rho)
    clamped = np.square(PI_BETA_L) * scale * math.sqrt(3000.0 / rho)
    torsion = (math.pi / (2 * l)) * math.sqrt(200.0 / 1e-3) / (2 * math.pi)
    errors = []
    for n in (2, 4, 8, 12):
        data = _json(capsys, "modes", str(path), "--modes-per-link", str(n), "--json")
        f = np.array(data["frequencies_hz"])
        assert f.size == 2 * n + 1 and len(data["q_names"]) == 1 + 2 * n + 1
        assert np.max(np.abs(f[_nearest(f, clamped)] / clamped - 1)) < 1e-9
        assert abs(f[_nearest(f, np.array([torsion]))[0]] / torsion - 1) < 1e-9
        error = f[_nearest(f, pinned)] / pinned - 1
        assert np.all(error > -1e-12)        # from above
        errors.append(error)
    errors = np.array(errors)
    assert np.all(np.diff(errors, axis=0) < 0)          # falling with every step
    assert errors[-1].max() < 1e-5 and errors[0].max() > 1e-3
    three = _json(capsys, "modes", str(path), "--modes-per-link", "6,3,2", "--json")
    assert three["q_names"] == ["theta1"] + [f"q1.y{k}" for k in range(1, 7)] + ["q1.z1", "q1.z2", "q1.z3",
                                                                                   "q1.t1", "q1.t2"]
    f = np.array(three["frequencies_hz"])
    assert abs(f[_nearest(f, np.array([3 * torsion]))[0]] / (3 * torsion) - 1) < 1e-9   # mu_2 = 3 mu_1


def test_more_modes_per_link_lower_every_frequency_of_spatial_waist(capsys):
    """The clamped-free bases of N modes nest in those of N + 1, so by Rayleigh-Ritz each
    eigenvalue can only fall as modes are added (interlacing); `2,1,1` is the file itself (the
    rigid waist column stays rigid)."""
    file = _json(capsys, "modes", "spatial_waist", "--theta", "0,30deg,60deg", "--json")
    same = _json(capsys, "modes", "spatial_waist", "--theta", "0,30deg,60deg", "--json", "--modes-per-link", "2,1,1")
    assert same["frequencies_hz"] == file["frequencies_hz"]
    first = [np.array(_json(capsys, "modes", "spatial_waist", "--theta", "0,30deg,60deg", "--json",
                            "--modes-per-link", f"{n},{n},1")["frequencies_hz"][:4]) for n in (1, 2, 4, 8)]
    for coarse, fine in zip(first, first[1:]):
        assert np.all(fine <= coarse * (1 + 1e-12))
    assert first[-2][1] / first[-1][1] - 1 < 0.01          # mode 2 settled to 1 % at 4 -> 8 modes


def test_modes_per_link_reaches_the_spatial_simulation_and_bad_counts_are_one_line_errors(capsys, tmp_path):
    from flexarm.cli.simulate import _arm_model

    spec = load_example("spatial_waist")
    args = argparse.Namespace(modes_per_link="3,2,0", motor_model="complete", no_stiffening=False, snapshots=None)
    model = _arm_model(spec, args)
    assert model.n_modes == ((0, 0, 0), (3, 2, 0), (3, 2, 0)) and model.nq == 3 + 2 * 5
    no_torsion = tmp_path / "no_torsion.toml"
    _one_spatial_link(no_torsion, GJ=0.0)
    for argv, message in ((["modes", "spatial_waist", "--modes-per-link", "2,2"], "--modes-per-link '2,2': expected N"),
                          (["modes", "spatial_waist", "--modes-per-link", "2,x,1"], "--modes-per-link x: expected an integer"),
                          (["modes", "damaren1998", "--modes-per-link", "2,1,1"], "--modes-per-link 2,1,1: expected an integer"),
                          (["modes", str(no_torsion), "--modes-per-link", "2,2,1"], "link 1: GJ")):
        capsys.readouterr()
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err


# --------------------------------------------------------------------------------------------
# 4. flexarm sweep on spatial arms
# --------------------------------------------------------------------------------------------
def test_a_modal_sweep_of_a_planar_arm_written_as_spatial_is_the_planar_sweep(tmp_path):
    """`flexarm sweep`'s modal metrics through both engines: an arm-file key and a joint angle
    swept on Damaren's arm (planar: the compiled batch; spatial: one spatial_modal per point).
    J_alpha absolute (a ratio), passivity margin relative to its largest value; 1e-8."""
    planar_arm = load_example("damaren1998")
    spatial_arm = _as_spatial_file(planar_arm, tmp_path, "damaren_spatial")
    parameters = ["link[*].tip.mass=0.05:0.5:3", "theta2=10:170deg:4"]
    metrics = ["frequencies", "j_alpha", "passivity_margin"]
    tables = []
    for arm in (planar_arm, spatial_arm):
        sweep = make_sweep(arm, parameters, metrics)
        tables.append(evaluate_points(sweep, design_points(sweep)))
    planar, spatial = tables
    assert (spatial["status"] == "ok").all() and len(spatial) == 12
    f_cols = [c for c in planar.columns if c.endswith("_hz")]
    j_cols = [c for c in planar.columns if c.startswith("j_alpha")]
    assert np.max(np.abs(spatial[f_cols].to_numpy() / planar[f_cols].to_numpy() - 1)) < 1e-8
    assert np.max(np.abs(spatial[j_cols].to_numpy() - planar[j_cols].to_numpy())) < 1e-8
    margin = planar["passivity_margin"].to_numpy()
    assert np.max(np.abs(spatial["passivity_margin"].to_numpy() - margin)) < 1e-8 * np.abs(margin).max()


def test_a_modal_sweep_of_spatial_waist_is_invariant_under_the_waist_with_gravity():
    """Under gravity along the waist axis the sag and the gravity stiffness turn with the arm:
    the sweep's frequencies (about the undeformed arm, as `flexarm modes`) do not depend on the
    waist angle, and they do on the elbow's."""
    sweep = make_sweep(load_example("spatial_waist"), ["theta1=0:270deg:4", "theta3=20:80deg:3"], ["frequencies"])
    table = evaluate_points(sweep, design_points(sweep))
    assert (table["status"] == "ok").all()
    f = table[[c for c in table.columns if c.endswith("_hz")]].to_numpy().reshape(4, 3, -1)
    assert np.max(np.abs(f / f[0] - 1)) < 1e-9
    assert np.max(np.abs(f[0, 1:] / f[0, :1] - 1)) > 1e-2


@pytest.mark.parametrize("parameter, message", [
    ("link[2].segments=1,2", "--param link[2].segments: expected a key that a spatial arm uses"),
    # a spatial arm may have a flexible base (section 13); this one has none, as a planar arm
    ("base.mass=1,2", "at base.mass=1: base.length = (missing): expected a finite number")])
def test_a_sweep_of_a_key_a_spatial_arm_does_not_use_is_a_one_line_error(parameter, message,
                                                                          capsys):
    capsys.readouterr()
    assert main(["sweep", "spatial_waist", "--param", parameter, "--metric", "frequencies"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


def test_junk_in_the_spatial_modes_options_exits_cleanly():
    """A seeded fuzz of `flexarm modes spatial_waist` (and a planar arm) over the options this
    file adds: every case exits 0, or 2 with one line on stderr; never a traceback."""
    import random

    from test_cli_fuzz import check_outcome, run

    rng = random.Random(20261216)
    junk = ["", "0", "1", "2", "-1", "1.5", "x", "2,1", "2,1,1", "1,0,0", "0,0,0", "2,,1", "99", "3,3,3,3",
            "nan", "1e3", " 1 , 1 , 1 ", "٣"]
    for _ in range(40):
        arm = rng.choice(["spatial_waist", "spatial_waist", "damaren1998"])
        argv = ["modes", arm, "--json"]
        if rng.random() < 0.8:
            argv += ["--modes-per-link", rng.choice(junk)]
        if rng.random() < 0.5:
            argv += ["--equilibrium", rng.choice(["gravity", "undeformed", "sag", ""])]
        if rng.random() < 0.3:
            argv += ["--theta", rng.choice(["0,30deg,60deg", "0,1", "a,b,c", "0,0,0"])]
        rc, out, err = run(argv)
        check_outcome(rc, out, err, None, f"flexarm {' '.join(argv)} -> {err.strip()!r}")


def test_the_spatial_fig2_item_of_flexarm_reproduce(tmp_path):
    """The reproduce item: Damaren's arm read as spatial gives the planar Fig. 2 (1e-8), and
    spatial_waist's bending modes fall as m_l/m_t (Theorem 1; slopes within 0.2 of -1)."""
    from flexarm.studies.reproduce_damaren import figure2_spatial

    item = figure2_spatial(tmp_path)
    assert item.status == "matches", item.rows
    assert item.rows[0].flexarm < 1e-8
    assert all(abs(s + 1) < 0.2 for s in item.rows[1].flexarm)
    assert (tmp_path / "damaren_fig2_spatial.png").stat().st_size > 10_000


def test_the_run_metrics_of_a_spatial_sweep_hold_the_static_sag():
    """A spatial point's run: spatial_waist started in its static sag and held there by the
    flexible feedforward (the holding torques) stays at rest, so its final end-effector error
    against the rigid arm at the target is the static tip sag, which the fixed-point iteration of
    `rest_deflections` computes without any integration; 1e-6 m covers the run's tolerance."""
    from flexarm.control.plan import rest_deflections

    spec = load_example("spatial_waist")
    run = dict(profile="hold", duration=0.1, t_end=0.1, controller="feedforward")
    sweep = make_sweep(spec, ["theta3=0.3,0.9"], ["final_error", "peak_tip_deflection"], run=run)
    table = evaluate_points(sweep, design_points(sweep))
    assert (table["status"] == "ok").all()
    model = build_spatial_model(spec)
    for k, elbow in enumerate((0.3, 0.9)):
        sag = float(np.linalg.norm(rest_deflections(model, (0.0, 0.0, elbow))[-1]))
        assert sag > 1e-3
        assert abs(table["final_error_m"].iloc[k] - sag) < 1e-6
