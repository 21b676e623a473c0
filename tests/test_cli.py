"""The flexarm command: check, beam, examples, help texts and the reusable helpers."""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import pytest

from flexarm.cli.main import main
from flexarm.cli.text import dumps_json, format_table, int_option, parse_angles
from flexarm.errors import ModelError, OptionError
from flexarm.arm.examples import example_path


def run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def run_ok(*argv: str) -> str:
    """stdout of a run that must succeed with nothing on stderr but progress lines: a run that
    compiles Radau mid-run on a cold cache can last past the printer's 5 s of quiet and report
    its progress (tests/test_robustness.py tests the printer itself)."""
    rc, out, err = run(*argv)
    err = "".join(line for line in err.splitlines(keepends=True)
                  if not line.startswith("flexarm: simulating: "))
    assert (rc, err) == (0, ""), err
    return out


def run_fail(*argv: str) -> str:
    rc, out, err = run(*argv)
    assert rc == 2 and out == "" and err.count("\n") == 1 and err.startswith("flexarm: "), (rc, out, err)
    assert "Traceback" not in err
    return err.strip()


# ----------------------------------------------------------------------------- help
@pytest.mark.parametrize("argv", [["--help"], ["check", "--help"], ["beam", "--help"], ["examples", "--help"]])
def test_help_exits_0_and_teaches_with_examples(argv):
    out = run_ok(*argv)
    assert "examples:" in out and "flexarm" in out


def test_version():
    assert run_ok("--version").startswith("flexarm ")


# ----------------------------------------------------------------------------- check
def test_check_table():
    out = run_ok("check", "damaren1998")
    for piece in ("Damaren 1998 Table 1: valid arm file", "links", "tip bodies", "motors", "payload:",
                  "gravity: [0, 0] m/s^2", "total mass: 2.2 kg", "reach: 1 m", "nq: 6", "clamped-free",
                  "link 1 tip"):
        assert piece in out, piece
    lines = out.splitlines()
    header = next(i for i, l in enumerate(lines) if l.strip().startswith("link  length [m]"))
    # aligned: the numbers of both links end in the same column as their headers
    assert lines[header + 1].index("0.5") + 3 == lines[header].index("length [m]") + len("length [m]")


def test_check_json_and_path_and_example_flag():
    data = json.loads(run_ok("check", str(example_path("bascetta_prototype")), "--json"))
    assert data["nq"] == 6 and data["n_links"] == 2 and data["reach_m"] == pytest.approx(0.8)
    l1 = data["links"][0]
    assert l1["EI"] == pytest.approx(70e9 * 0.04 * 0.005**3 / 12) and l1["mass"] == pytest.approx(0.216)
    assert l1["section"]["shape"] == "rectangle" and l1["motor"]["gear_ratio"] == 200.0
    # moving mass: 2 links + the elbow motor carried by link 1; the base motor's stator stays
    assert data["moving_mass_kg"] == pytest.approx(2 * 0.216 + 0.94)
    assert data["total_mass_kg"] == pytest.approx(2 * 0.216 + 0.94 + 4.52)
    assert json.loads(run_ok("check", "--example", "bascetta_prototype", "--json")) == \
        {**data, "source": data["source"]}
    assert json.loads(run_ok("check", "bascetta_prototype.toml", "--json"))["nq"] == 6


def test_check_a_chain_with_a_prismatic_joint_and_a_flexible_base():
    text = run_ok("check", "mast_arm")
    for piece in ("joints", "flexible base: length 1.5 m", "base tip", "nq: 5 (2 joint coordinates + 3 modal"):
        assert piece in text, piece
    data = json.loads(run_ok("check", "mast_arm", "--json"))
    assert data["base"]["modes"] == 1 and data["links"][0]["root"]["mass"] == 0.5
    # everything moves on a flexible mast: links, hub, stators, payload, the mast and its plate
    assert data["moving_mass_kg"] == pytest.approx(data["total_mass_kg"])
    assert data["moving_mass_kg"] == pytest.approx(0.27 + 0.1728 + 0.5 + 1.5 + 0.8 + 0.3
                                                   + data["base"]["mass"] + 2.0)
    gantry = json.loads(run_ok("check", "gantry_beam", "--json"))
    assert gantry["links"][0]["joint"] == "prismatic"
    assert gantry["moving_mass_kg"] == pytest.approx(gantry["links"][0]["mass"] + 6.0 + 0.5)


def test_check_a_spatial_arm_reports_its_spatial_keys_and_those_of_its_base():
    # the numbers are the file's own (tests/data/spatial_slider_mast.toml)
    path = str(Path(__file__).parent / "data" / "spatial_slider_mast.toml")
    data = json.loads(run_ok("check", path, "--json"))
    assert data["space"] == "spatial"
    base, arm, slide = data["base"]["spatial"], data["links"][0]["spatial"], data["links"][1]["spatial"]
    assert "axis" not in base and base["mount_rpy"] == pytest.approx([0.0, -math.pi / 2, 0.0])
    assert (base["EI_y"], base["GJ"], base["polar_mass"]) == (4000.0, 3000.0, 0.002)
    assert (base["modes_out_of_plane"], base["torsion_modes"]) == (1, 1)
    assert arm["axis"] == [0.0, 0.0, 1.0] and (arm["EI_y"], arm["GJ"]) == (600.0, 200.0)
    assert slide["axis"] == [1.0, 0.0, 0.0]     # a slide's default: the link's own x axis
    # q: 2 joints + base 1/1/1 + link 1 1/1/1 + link 2 1/1/0
    assert data["nq"] == 2 + 3 + 3 + 2
    text = run_ok("check", path)
    assert "  base  -      0 -1.5708 0              4000        3000           0.002  1/1/1" in text
    assert ("flexible base: length 0.6 m, EI 4000 N m^2, mass 2 kg, clamped-free modes y/z/t 1/1/1, "
            "mounted at 0 rad, mount rpy 0 -1.5708 0 rad, tip body 0.5 kg / 0.002 kg m^2") in text
    assert json.loads(run_ok("check", "damaren1998", "--json"))["links"][0]["spatial"] is None


def test_check_user_file(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text("[[link]]\nlength = 1\nEI = 2\nmass = 3\nmodes = 0\n")
    out = run_ok("check", str(path))
    assert "(unnamed arm)" in out and "nq: 1 (1 joint coordinates + 0 modal coordinates)" in out
    path.write_text("[[link]]\nlength = 1\nEI = 2\nmass = -3\n")
    assert run_fail("check", str(path)) == f"flexarm: {path}: link[1].mass = -3: expected a finite number > 0 (kg)"


def test_unknown_arm_name_suggests_the_bundled_one():
    message = run_fail("check", "damaren")
    assert "no such file" in message and "did you mean 'damaren1998'?" in message
    assert "file not found" in run_fail("check", "no/such/arm.toml")
    assert "not both" in run_fail("check", "damaren1998", "--example", "damaren1998")
    assert "ARM (missing)" in run_fail("check")
    assert "did you mean 'oakley_cannon'?" in run_fail("check", "--example", "oakley")


def test_examples_command():
    out = run_ok("examples")
    assert all(name in out for name in ("damaren1998", "oakley_cannon", "bascetta_prototype", "morris_madani",
                                        "gantry_beam", "mast_arm", "spatial_waist"))
    assert len(json.loads(run_ok("examples", "--json"))) == 7


# ----------------------------------------------------------------------------- beam
BEAM_KEYS = {"frequencies_hz", "frequencies_shear_corrected_hz", "frequencies_timoshenko_hz", "static",
             "beta_l", "tip_mass_kg", "link", "modes"}


def test_beam_json_keys_and_clamped_free_frequencies(tmp_path):
    path = tmp_path / "plain.toml"
    path.write_text("[[link]]\nlength = 0.8\nEI = 3.0\nmass = 0.6\nmodes = 3\n")
    data = json.loads(run_ok("beam", str(path), "--link", "1", "--json"))
    assert BEAM_KEYS <= set(data)
    # textbook cantilever: beta_1 l = 1.875104069, beta_2 l = 4.694091133, f = (beta l)^2/(2 pi) sqrt(EI/(m l^3))
    scale = math.sqrt(3.0 / (0.6 * 0.8**3)) / (2 * math.pi)
    assert data["frequencies_hz"][0] == pytest.approx(1.875104069**2 * scale, rel=1e-8)
    assert data["frequencies_hz"][1] == pytest.approx(4.694091133**2 * scale, rel=1e-8)
    assert data["frequencies_hz"] == sorted(data["frequencies_hz"]) and len(data["frequencies_hz"]) == 3
    assert data["frequencies_shear_corrected_hz"] is None and data["frequencies_timoshenko_hz"] is None
    static = data["static"]
    assert set(static["tip_deflection_m"]) == set(static["tip_slope_rad"]) == {"linear", "corrected", "exact"}
    assert static["tip_deflection_m"] == {"linear": 0.0, "corrected": 0.0, "exact": 0.0}   # no gravity
    assert static["horizontal_m"] == pytest.approx(0.8)


def test_beam_tip_body_lowers_the_first_frequency():
    data = json.loads(run_ok("beam", "damaren1998", "--link", "2", "--json"))
    assert data["tip_mass_kg"] == 1.0 and data["tip_inertia_kgm2"] == 0.001
    # a light beam with a heavy tip mass: f1 ~ sqrt(3 EI / l^3 / (m_t + 33/140 m)) / (2 pi)
    approx = math.sqrt(3 * 1.0 / 0.5**3 / (1.0 + 33 / 140 * 0.1)) / (2 * math.pi)
    assert data["frequencies_hz"][0] == pytest.approx(approx, rel=0.02)
    assert data["frequencies_hz"][0] < data["frequencies_clamped_free_hz"][0]


def test_beam_statics_under_gravity_match_eq_4():
    data = json.loads(run_ok("beam", "morris_madani", "--link", "1", "--tip", "outboard", "--json"))
    l, EI, m, mt, g = 0.976, 11.5, 0.4, 0.8, 9.81
    assert data["tip_mass_kg"] == pytest.approx(mt)
    s = data["static"]
    assert s["tip_deflection_m"]["linear"] == pytest.approx(l**3 * g / (2 * EI) * (m / 4 + 2 * mt / 3), rel=1e-12)
    assert s["tip_slope_rad"]["linear"] == pytest.approx(-l**2 * g / (2 * EI) * (m / 3 + mt), rel=1e-12)
    # large deflection: the exact tip sags less and moves inwards
    assert s["tip_deflection_m"]["exact"] < s["tip_deflection_m"]["linear"]
    assert 0.9 < s["horizontal_m"] < l and s["horizontal_m"] == s["tip_position_m"]["exact"][0]
    own = json.loads(run_ok("beam", "morris_madani", "--link", "1", "--json", "--gravity", "9.81"))
    assert own["tip_mass_kg"] == 0.0 and own["static"]["tip_deflection_m"]["linear"] == pytest.approx(
        l**3 * g / (8 * EI) * m, rel=1e-12)


def test_beam_shear_and_timoshenko_frequencies():
    data = json.loads(run_ok("beam", "bascetta_prototype", "--link", "1", "--modes", "3", "--json"))
    E, G, b, h, l = 70e9, 26e9, 0.04, 0.005, 0.4
    A, I, rho = b * h, b * h**3 / 12, 2700 * b * h
    nu = E / (2 * G) - 1
    kappa = 10 * (1 + nu) / (12 + 11 * nu)                     # Cowper, rectangle
    assert data["shear"]["shear_factor"] == pytest.approx(kappa, rel=1e-12)
    eb, sc, ti = (data[k] for k in ("frequencies_hz", "frequencies_shear_corrected_hz", "frequencies_timoshenko_hz"))
    assert len(eb) == len(sc) == len(ti) == 3
    for j, bl in enumerate((1.875104069, 4.694091133, 7.854757438)):
        beta = bl / l
        assert eb[j] == pytest.approx(bl**2 / (2 * math.pi) * math.sqrt(E * I / (rho * l**4)), rel=1e-8)
        # eq. 29 by hand: f_c = f (1 - EI beta^2 / (2 kappa A G))
        assert sc[j] == pytest.approx(eb[j] * (1 - E * I * beta**2 / (2 * kappa * A * G)), rel=1e-10)
        # Timoshenko lowers f by about (beta r)^2 (1 + E/(kappa G)) / 2, r^2 = I/A (first order)
        first_order = 0.5 * beta**2 * I / A * (1 + E / (kappa * G))
        drop = (eb[j] - ti[j]) / eb[j]
        assert 0.5 * first_order < drop < 2.0 * first_order
    out = run_ok("beam", "bascetta_prototype", "--link", "1")
    assert "f Timoshenko [Hz]" in out and "kappa A G" in out


def test_beam_table_and_options():
    out = run_ok("beam", "morris_madani", "--link", "2", "--modes", "4", "--sections", "12")
    assert "natural frequencies" in out and "corrected (12 sections)" in out and "exact" in out
    assert sum(1 for line in out.splitlines() if line.strip()[:1].isdigit()) == 4


def test_beam_plot(tmp_path):
    target = tmp_path / "beam.png"
    out = run_ok("beam", "morris_madani", "--link", "1", "--plot", str(target))
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"wrote {target}" in out.splitlines()
    assert [p.name for p in tmp_path.iterdir()] == ["beam.png"]
    assert "does not exist" in run_fail("beam", "damaren1998", "--plot", str(tmp_path / "no" / "x.png"))
    assert ".png" in run_fail("beam", "damaren1998", "--plot", str(tmp_path / "x.jpeg"))


@pytest.mark.parametrize("argv, fragment", [
    (["beam", "damaren1998", "--link", "3"], "--link 3: expected an integer 1..2 (the arm has 2 links)"),
    (["beam", "damaren1998", "--link", "0"], "--link 0: expected an integer 1..2"),
    (["beam", "damaren1998", "--link", "abc"], "--link abc: expected an integer"),
    (["beam", "damaren1998", "--sections", "0"], "--sections 0: expected an integer 1..10000"),
    (["beam", "damaren1998", "--sections", "-3"], "--sections -3"),
    (["beam", "damaren1998", "--modes", "31"], "--modes 31: expected an integer 1..30"),
    (["beam", "damaren1998", "--gravity", "nan"], "--gravity nan"),
    (["beam", "damaren1998", "--tip", "all"], "invalid choice: 'all'"),
    (["bean", "damaren1998"], "did you mean 'beam'?"),
    (["check", "damaren1998", "--jsn"], "unrecognized arguments: --jsn"),
    ([], "a command is required"),
])
def test_bad_options_one_line(argv, fragment):
    message = run_fail(*argv)
    assert fragment in message, message
    if not any(a.startswith("--link") or a in ("--sections", "--modes", "--gravity") for a in argv):
        assert "--help" in message


# ----------------------------------------------------------------------------- helpers
def test_parse_angles():
    assert parse_angles("0,90deg") == [0.0, math.pi / 2]
    assert parse_angles("0.5, -1rad") == [0.5, -1.0]
    assert parse_angles("30deg,45°") == pytest.approx([math.pi / 6, math.pi / 4])
    assert parse_angles("1e-3", count=1) == [1e-3]
    assert parse_angles("90,90deg") == pytest.approx([math.pi / 2, math.pi / 2])   # the list's unit
    assert parse_angles("1rad,90deg") == pytest.approx([1.0, math.pi / 2])
    for bad in ("", "abc", "1,,2", "30deg,45", "nan", "inf", "1e999", "90 degrees", "1,2", "--"):
        with pytest.raises(OptionError) as info:
            parse_angles(bad, "--theta", count=3 if bad == "1,2" else None)
        assert str(info.value).startswith("--theta ") and "\n" not in str(info.value)


def test_int_option():
    assert int_option("--n", "7", 1, 9) == 7
    for bad in ("0", "10", "x", "", "1.5", True):
        with pytest.raises(OptionError):
            int_option("--n", bad, 1, 9)


def test_format_table_aligns_numbers_right_and_text_left():
    text = format_table(["name", "value"], [["a", 1.5], ["long name", -20.0], ["c", None]], indent="")
    lines = text.splitlines()
    assert lines == ["name       value", "a            1.5", "long name    -20", "c              -"]


def test_dumps_json_refuses_non_finite_numbers():
    assert json.loads(dumps_json({"a": [1.0, -0.0], "b": None})) == {"a": [1.0, 0.0], "b": None}
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ModelError, match=r"x\.y\[1\]"):
            dumps_json({"x": {"y": [0.0, bad]}})
