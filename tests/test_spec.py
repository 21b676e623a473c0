"""Arm files: loading, derived quantities, round trips and one-line validation errors."""

from __future__ import annotations

import math
import os
import re

import pytest

from flexarm.errors import ArmFileError
from flexarm.arm.examples import example_path, list_examples, load_example
from flexarm.arm.spec import (CONSISTENCY_RTOL, MAX_MODES, ArmSpec, Link, Motor, Payload, Section, TipBody,
                          default_shear_factor, dump_arm, load_arm, loads_arm, save_arm, validate_arm)

EXAMPLES = ["bascetta_prototype", "damaren1998", "gantry_beam", "mast_arm", "morris_madani", "oakley_cannon",
            "spatial_waist"]

BASE = """\
name = "test arm"
gravity = [0.0, -9.81]
initial_theta = [0.0, 0.0]

[[link]]
length = 0.5
EI = 1.0
mass = 0.1
modes = 2
mode_kind = "clamped-free"
damping_ratio = 0.01

[[link]]
length = 0.4
E = 70e9
density = 2700.0
shear_modulus = 26e9
modes = 3
[link.section]
shape = "rectangle"
width = 0.04
height = 0.005
[link.tip]
mass = 0.5
inertia = 0.001
radius = 0.02
[link.motor]
rotor_inertia = 2.35e-6
gear_ratio = 100.0
stator_mass = 0.94
stator_inertia = 1.27e-4

[payload]
mass = 0.2
inertia = 0.0001
"""


def err(text: str, source: str = "arm.toml") -> ArmFileError:
    with pytest.raises(ArmFileError) as info:
        loads_arm(text, source)
    message = str(info.value)
    assert "\n" not in message and message == info.value.one_line()
    return info.value


# ----------------------------------------------------------------------------- the examples
def test_bundled_examples_are_listed():
    assert list_examples() == EXAMPLES
    for name in EXAMPLES:
        assert example_path(name).is_file()
        assert example_path(name + ".toml") == example_path(name)


@pytest.mark.parametrize("name", EXAMPLES)
def test_every_example_loads_and_round_trips(name):
    spec = load_arm(example_path(name))
    assert spec.source == str(example_path(name))
    assert spec.n_links == {"gantry_beam": 1, "spatial_waist": 3}.get(name, 2) and spec.name
    again = loads_arm(dump_arm(spec))
    assert again == spec
    assert dump_arm(again) == dump_arm(spec)


@pytest.mark.parametrize("name", EXAMPLES)
def test_every_example_cites_its_source(name):
    header = example_path(name).read_text().split("\n\n")[0]
    assert header.startswith("#") and re.search(r"Table 1|Section 4\.3\.1|Section 5|Bascetta et al\. section 2", header)


def test_damaren_table_1():
    spec = load_example("damaren1998")
    for link in spec.links:
        assert (link.length, link.mass, link.EI) == (0.5, 0.1, 1.0)
        assert link.tip == TipBody(mass=1.0, inertia=0.001)
        assert link.motor == Motor(rotor_inertia=0.001, gear_ratio=1.0)
        assert (link.modes, link.mode_kind) == (2, "clamped-free")
    assert spec.payload == Payload() and spec.gravity == (0.0, 0.0)
    assert spec.nq == 6


def test_oakley_cannon_numbers():
    spec = load_example("oakley_cannon")
    l1, l2 = spec.links
    assert (l1.length, l1.EI, l1.mass, l2.length, l2.EI, l2.mass) == (0.52, 0.77, 0.38, 0.52, 0.77, 0.37)
    assert l1.motor.rotor_inertia == 0.0039 and l1.tip == TipBody(0.56, 0.0013)
    assert l2.motor.stator_mass == 1.34 and l2.motor.rotor_inertia == 0.0029
    assert l2.tip == TipBody(0.37, 0.00077)
    assert spec.n_modes == (10, 10)


def test_bascetta_section_by_hand():
    spec = load_example("bascetta_prototype")
    b, h, l = 0.04, 0.005, 0.4            # width out of plane, height bends in the plane
    I = b * h**3 / 12                      # 4.1667e-10 m^4
    for link in spec.links:
        assert link.section == Section("rectangle", width=b, height=h)
        assert link.area_moment == pytest.approx(4.16666666667e-10, rel=1e-12)
        assert link.EI == pytest.approx(70e9 * I, rel=1e-14) == pytest.approx(29.1666666667, rel=1e-10)
        assert link.mass == pytest.approx(2700 * b * h * l, rel=1e-14) == pytest.approx(0.216, rel=1e-12)
        assert link.E == 70e9 and link.density == 2700.0 and link.shear_modulus == 26e9
    m1, m2 = spec.links[0].motor, spec.links[1].motor
    assert (m1.rotor_inertia, m1.gear_ratio, m1.stator_mass, m1.stator_inertia) == (8e-6, 200.0, 4.52, 3.06e-4)
    assert (m2.rotor_inertia, m2.gear_ratio, m2.stator_mass, m2.stator_inertia) == (2.35e-6, 100.0, 0.94, 1.27e-4)


def test_morris_madani_masses_and_chosen_stiffness():
    spec = load_example("morris_madani")
    l1, l2 = spec.links
    assert (l1.mass, l2.mass, l2.motor.stator_mass, spec.payload.mass) == (0.4, 0.4, 0.2, 0.2)
    assert spec.gravity == (0.0, -9.81)
    assert (l1.length, l1.EI) == (0.976, 11.5)
    # the choice reproduces the paper's link-1 tip (0.9, -0.34) m in the exact statics of the
    # whole arm (docs/statics.md); held here with an independent elastica of the lumped link
    from flexarm.link.statics import morris_arm_statics
    tip = morris_arm_statics(l1.length, l1.EI, next_link="elastic", method="exact").tip
    assert tip == pytest.approx((0.9, -0.34), abs=0.003)
    assert "docs/statics.md" in example_path("morris_madani").read_text()


# ----------------------------------------------------------------------------- derived values
def test_circle_and_tube_sections_by_hand():
    d, di, l, E, rho = 0.02, 0.015, 0.8, 200e9, 7850.0
    base = "[[link]]\nlength = {l}\nE = {E}\ndensity = {rho}\n[link.section]\n"
    circ = loads_arm(base.format(l=l, E=E, rho=rho) + f'shape = "circle"\ndiameter = {d}\n').links[0]
    assert circ.EI == pytest.approx(E * math.pi * d**4 / 64, rel=1e-14)
    assert circ.mass == pytest.approx(rho * math.pi * d**2 / 4 * l, rel=1e-14)
    tube = loads_arm(base.format(l=l, E=E, rho=rho)
                     + f'shape = "tube"\ndiameter = {d}\ninner_diameter = {di}\n').links[0]
    assert tube.EI == pytest.approx(E * math.pi * (d**4 - di**4) / 64, rel=1e-14)
    assert tube.mass == pytest.approx(rho * math.pi * (d**2 - di**2) / 4 * l, rel=1e-14)


def test_derived_material_numbers_and_defaults():
    spec = loads_arm(BASE)
    l1, l2 = spec.links
    assert l1.E is None and l1.density is None and l1.section is None and l1.shear_factor is None
    assert (l1.tip, l1.motor) == (None, None)
    assert l2.shear_factor == pytest.approx(default_shear_factor(l2.section, 70 / 52 - 1), rel=1e-14)
    # Cowper: rectangle 10(1+nu)/(12+11nu), circle 6(1+nu)/(7+6nu); thin tube -> 1/2
    assert default_shear_factor(Section("rectangle", 1, 1), 0.3) == pytest.approx(13 / 15.3)
    assert default_shear_factor(Section("circle", diameter=1), 0.3) == pytest.approx(7.8 / 8.8)
    assert default_shear_factor(Section("tube", diameter=1, inner_diameter=0.9999), 0.0) == pytest.approx(0.5, abs=1e-3)
    minimal = loads_arm("[[link]]\nlength = 1\nEI = 2\nmass = 3\n")
    link = minimal.links[0]
    assert (link.modes, link.mode_kind, link.damping_ratio) == (2, "clamped-tip", 0.0)
    assert isinstance(link.EI, float) and minimal.gravity == (0.0, 0.0) and minimal.initial_theta is None
    assert minimal.payload == Payload() and minimal.name == "" and minimal.source is None


def test_default_shear_factor_agrees_with_vibration_module():
    from flexarm.link.vibration import shear_coefficient

    for section in (Section("rectangle", 0.04, 0.005), Section("circle", diameter=0.02),
                    Section("tube", diameter=0.02, inner_diameter=0.015)):
        for nu in (0.0, 0.3, 0.346):
            assert default_shear_factor(section, nu) == pytest.approx(shear_coefficient(section, nu), rel=1e-14)


def test_both_EI_and_E_accepted_only_when_consistent():
    I = 0.04 * 0.005**3 / 12
    sec = '[link.section]\nshape = "rectangle"\nwidth = 0.04\nheight = 0.005\n'
    ok = loads_arm(f"[[link]]\nlength = 0.4\nmass = 0.2\nE = 70e9\nEI = {70e9 * I!r}\n" + sec)
    assert ok.links[0].EI == 70e9 * I
    e = err(f"[[link]]\nlength = 0.4\nmass = 0.2\nE = 70e9\nEI = {70e9 * I * (1 + 10 * CONSISTENCY_RTOL)!r}\n" + sec)
    assert e.key == "link[1].EI" and "E x section" in e.expected
    e = err("[[link]]\nlength = 0.4\nEI = 1\ndensity = 2700\nmass = 0.3\n" + sec)
    assert e.key == "link[1].mass" and "density x section" in e.expected


def test_round_trip_of_all_optional_parts(tmp_path):
    spec = loads_arm(BASE, "base.toml")
    text = dump_arm(spec)
    assert loads_arm(text) == spec
    path = tmp_path / "saved.toml"
    save_arm(spec, path)
    assert load_arm(path) == spec and load_arm(path).source == str(path)
    assert [p.name for p in tmp_path.iterdir()] == ["saved.toml"]       # no temporary left over
    with pytest.raises(ArmFileError, match="does not exist"):
        save_arm(spec, tmp_path / "missing" / "x.toml")


def test_round_trip_of_a_spec_built_in_code():
    spec = ArmSpec(links=(Link(length=0.3, EI=2.5, mass=0.05, modes=1, mode_kind="linear",
                               tip=TipBody(0.1, 1e-4, 0.01)),
                          Link(length=0.7, EI=4.0, mass=0.2, modes=0, motor=Motor(1e-5, 50.0, 0.3, 1e-4))),
                   gravity=(0.5, -9.81), payload=Payload(0.25, 2e-4, 0.03), initial_theta=(0.1, -0.2),
                   name='quote " and back\\slash and ünïcode')
    assert validate_arm(spec) == spec
    assert loads_arm(dump_arm(spec)) == spec
    bad = ArmSpec(links=(Link(length=-1.0, EI=1.0, mass=1.0),))
    with pytest.raises(ArmFileError, match=r"link\[1\]\.length = -1\.0: expected a finite number > 1e-6"):
        validate_arm(bad)


# ----------------------------------------------------------------------------- validation messages
def mutate(old: str, new: str, count: int = 1) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, count)


BAD_VALUES = [
    # (file text, key path, shown value, fragment of the expectation)
    (mutate("mass = 0.5", "mass = -1.0"), "link[2].tip.mass", "-1.0", "expected a finite number >= 0 (kg)"),
    (mutate("length = 0.5", "length = 0"), "link[1].length", "0", "expected a finite number > 1e-6 (m)"),
    (mutate("length = 0.5", "length = -0.5"), "link[1].length", "-0.5", "> 1e-6 (m)"),
    (mutate("length = 0.5", "length = nan"), "link[1].length", "nan", "finite number > 1e-6"),
    (mutate("length = 0.5", "length = inf"), "link[1].length", "inf", "finite number > 1e-6"),
    (mutate("length = 0.5", "length = 5e5"), "link[1].length", "500000.0", "<= 10000 (m); is it in SI"),
    (mutate("length = 0.5", 'length = "0.5"'), "link[1].length", '"0.5"', "not a string"),
    (mutate("EI = 1.0", "EI = true"), "link[1].EI", "true", "not a boolean"),
    (mutate("EI = 1.0", "EI = -1.0"), "link[1].EI", "-1.0", "> 0 (N m^2)"),
    (mutate("EI = 1.0", "EI = [1.0]"), "link[1].EI", "[1.0]", "not an array"),
    (mutate("EI = 1.0\n", ""), "link[1].EI", "(missing)", "or E with a [link.section]"),
    (mutate("mass = 0.1\n", ""), "link[1].mass", "(missing)", "or density with a [link.section]"),
    (mutate("length = 0.5\n", ""), "link[1].length", "(missing)", "> 1e-6 (m)"),
    (mutate("mass = 0.1", "mass = 0.0"), "link[1].mass", "0.0", "> 0 (kg)"),
    (mutate("damping_ratio = 0.01", "damping_ratio = 1.0"), "link[1].damping_ratio", "1.0", ">= 0 and < 1"),
    (mutate("damping_ratio = 0.01", "damping_ratio = -0.1"), "link[1].damping_ratio", "-0.1", ">= 0 and < 1"),
    (mutate("modes = 2", f"modes = {MAX_MODES + 1}"), "link[1].modes", str(MAX_MODES + 1), f"integer 0..{MAX_MODES}"),
    (mutate("modes = 2", "modes = -1"), "link[1].modes", "-1", "integer 0..30"),
    (mutate("modes = 2", "modes = 2.0"), "link[1].modes", "2.0", "not a float"),
    (mutate("modes = 2", "modes = true"), "link[1].modes", "true", "not a boolean"),
    (mutate('mode_kind = "clamped-free"', 'mode_kind = "clamped_free"'), "link[1].mode_kind", '"clamped_free"',
     "did you mean 'clamped-free'?"),
    (mutate('mode_kind = "clamped-free"', 'mode_kind = "free-free"'), "link[1].mode_kind", '"free-free"',
     '"clamped-free", "clamped-tip", "pinned-free", "linear"'),
    (mutate('mode_kind = "clamped-free"', 'mode_kind = "linear"'), "link[1].modes", "2", "0 or 1"),
    (mutate("gear_ratio = 100.0", "gear_ratio = 0.0"), "link[2].motor.gear_ratio", "0.0", "> 0"),
    (mutate("gear_ratio = 100.0", "gear_ratio = -5"), "link[2].motor.gear_ratio", "-5", "> 0"),
    (mutate("rotor_inertia = 2.35e-6", "rotor_inertia = -2.35e-6"), "link[2].motor.rotor_inertia", "-2.35e-06",
     ">= 0 (kg m^2)"),
    (mutate("inertia = 0.001", "inertia = -0.001"), "link[2].tip.inertia", "-0.001", ">= 0 (kg m^2)"),
    (mutate("inertia = 0.0001", "inertia = nan"), "payload.inertia", "nan", ">= 0 (kg m^2)"),
    (mutate("length = 0.5", "lenght = 0.5"), "link[1].lenght", "0.5",
     "unknown key (did you mean 'length'?)"),
    (mutate("stator_mass", "stator_mas"), "link[2].motor.stator_mas", "0.94", "did you mean 'stator_mass'?"),
    (mutate('name = "test arm"', 'name = "test arm"\ngravty = [0.0, 0.0]'), "gravty", "[0.0, 0.0]",
     "did you mean 'gravity'?"),
    (mutate("[payload]", "[payload]\ncolour = \"red\""), "payload.colour", '"red"', "expected one of: mass, inertia, radius"),
    (mutate("[link.tip]", "[link.tip.extra]"), "link[2].tip.extra", "{mass = 0.5", "unknown key"),
    (mutate("EI = 1.0", "ei = 1.0"), "link[1].ei", "1.0", "did you mean 'EI'?"),
    (mutate("gravity = [0.0, -9.81]", "gravity = [0.0]"), "gravity", "[0.0]", "array of 2 finite numbers"),
    (mutate("gravity = [0.0, -9.81]", "gravity = [0.0, nan]"), "gravity", "[0.0, nan]", "finite numbers"),
    (mutate("gravity = [0.0, -9.81]", "gravity = [true, 1.0]"), "gravity", "[true, 1.0]", "is a boolean"),
    (mutate("gravity = [0.0, -9.81]", "gravity = -9.81"), "gravity", "-9.81", "not a float"),
    (mutate("initial_theta = [0.0, 0.0]", "initial_theta = [0.0]"), "initial_theta", "[0.0]",
     "one joint angle per link"),
    (mutate('name = "test arm"', "name = 7"), "name", "7", "string"),
    (mutate('shape = "rectangle"', 'shape = "rectangel"'), "link[2].section.shape", '"rectangel"',
     "did you mean 'rectangle'?"),
    (mutate("height = 0.005", "diameter = 0.005"), "link[2].section.diameter", "0.005",
     'not used by shape "rectangle"'),
    (mutate("height = 0.005\n", ""), "link[2].section.height", "(missing)", "> 0 (m)"),
    (mutate("width = 0.04", "width = -0.04"), "link[2].section.width", "-0.04", "> 0 (m)"),
    (mutate("E = 70e9", "E = 0"), "link[2].E", "0", "> 0 (Pa)"),
    (mutate("shear_modulus = 26e9", "shear_modulus = -26e9"), "link[2].shear_modulus", "-26000000000.0", "> 0 (Pa)"),
    (mutate("shear_modulus = 26e9", "shear_modulus = 26e9\nshear_factor = 1.2"), "link[2].shear_factor", "1.2",
     "<= 1"),
    (mutate("EI = 1.0", "EI = 1.0\nE = 70e9"), "link[1].E", "70000000000.0", "[link.section] to go with E"),
    (mutate('[link.section]\nshape = "rectangle"\nwidth = 0.04\nheight = 0.005\n', "section = 3\n"),
     "link[2].section", "3", "not an integer"),
    (mutate("[link.tip]\nmass = 0.5\ninertia = 0.001\nradius = 0.02\n", "").replace("modes = 3", "modes = 3\ntip = 1.0"),
     "link[2].tip", "1.0",
     "expected a table ([link.tip])"),
    (mutate("[payload]\nmass = 0.2\ninertia = 0.0001\n", "").replace('name = "test arm"', "payload = 0.2"),
     "payload", "0.2", "expected a table"),
    (mutate("[payload]\nmass = 0.2\ninertia = 0.0001\n", "payload = 0.2\n"), "link[2].motor.payload", "0.2",
     "belongs to that table"),
    (mutate("modes = 3", "shear_factor = 0.8").replace("stator_inertia = 1.27e-4", "stator_inertia = 1.27e-4\nmodes = 3"),
     "link[2].motor.modes", "3", "move it above [link.motor]"),
    (mutate("[link.section]\nshape", "[link.section]\nshap"), "link[2].section.shap", '"rectangle"',
     "did you mean 'shape'?"),
]


@pytest.mark.parametrize("text, key, shown, fragment", BAD_VALUES,
                         ids=[f"{i}-{row[1]}" for i, row in enumerate(BAD_VALUES)])
def test_each_error_names_file_key_value_and_expectation(text, key, shown, fragment):
    e = err(text, "arm.toml")
    message = str(e)
    assert message.startswith(f"arm.toml: {key} = {shown}"), message
    assert ": expected" in message or "unknown key" in message or "not used by" in message, message
    assert fragment in message, message
    assert e.key == key and e.path == "arm.toml"


def test_structural_errors():
    assert str(err("")) == "arm.toml: link = (missing): expected at least one [[link]] table (the file is empty)"
    assert "link = []" in str(err("link = []"))
    assert "two brackets" in str(err("[link]\nlength = 1\nEI = 1\nmass = 1\n"))
    assert str(err("link = [1]")).startswith("arm.toml: link[1] = 1: expected a table")
    assert "at most 100" in str(err("link = [" + ", ".join(["{length=1, EI=1, mass=1}"] * 101) + "]"))
    e = err(mutate('name = "test arm"', 'name = """two\nlines"""'))
    assert e.key == "name" and '"two\\nlines"' in str(e)
    e = err("[[link]]\nlength = 1\nEI = 1\nmass = 1\n[link.section]\nshape = \"tube\"\ndiameter = 0.02\n"
            "inner_diameter = 0.02\n")
    assert e.key == "link[1].section.inner_diameter" and "< diameter" in str(e)


def test_value_shown_is_short_and_one_line():
    e = err(mutate("EI = 1.0", "EI = [" + ", ".join(["1.0"] * 100) + "]"))
    assert len(str(e)) < 250
    e = err(mutate("length = 0.5", "length = " + "[" * 40 + "]" * 40))
    assert "\n" not in str(e) and e.key == "link[1].length"


def test_toml_syntax_error_has_its_line():
    text = BASE.replace("modes = 3", "modes = = 3")
    line = BASE.splitlines().index("modes = 3") + 1
    message = str(err(text))
    assert message.startswith(f"arm.toml: line {line}, column") and "invalid TOML" in message
    assert "invalid TOML" in str(err("a = [1,\n"))
    assert "nested too deeply" in str(err("a = " + "[" * 5000 + "]" * 5000))
    assert "invalid TOML: Exceeds the limit" in str(err("a = " + "9" * 5000))       # tomllib's ValueError
    assert "(an integer of 20000 bits)" in str(err("[[link]]\nlength = 0x" + "f" * 5000))


def test_file_errors(tmp_path):
    with pytest.raises(ArmFileError, match=r"nope\.toml: file not found$"):
        load_arm(tmp_path / "nope.toml")
    with pytest.raises(ArmFileError, match="is a directory"):
        load_arm(tmp_path)
    junk = tmp_path / "junk.toml"
    junk.write_bytes(b'name = "x"\n\xff\xfe\x00binary')
    with pytest.raises(ArmFileError, match=r"junk\.toml: line 2: not UTF-8"):
        load_arm(junk)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * 2_000_000)
    with pytest.raises(ArmFileError, match="larger than"):
        load_arm(big)
    bom = tmp_path / "bom.toml"
    bom.write_bytes("\ufeff".encode() + b"[[link]]\nlength = 1\nEI = 1\nmass = 1\n")
    assert load_arm(bom).links[0].length == 1.0
    if os.name == "posix" and os.geteuid() != 0:
        locked = tmp_path / "locked.toml"
        locked.write_text(BASE)
        locked.chmod(0)
        with pytest.raises(ArmFileError, match="permission denied"):
            load_arm(locked)


def test_source_not_compared_but_recorded(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text(BASE)
    assert load_arm(path) == loads_arm(BASE)
    assert load_arm(path).source == str(path) and loads_arm(BASE).source is None
    assert loads_arm(BASE, "other.toml").source == "other.toml"
