"""Fuzz the command with hundreds of malformed arm files and bad options.

Every malformed input must exit with status 2, print exactly one line on stderr and never a
traceback. The generator is seeded, so a failure reproduces; the failing case is printed.
Most cases run in-process through ``flexarm.cli.main``; a few real subprocesses prove the
console script's exit status.
"""

from __future__ import annotations

import contextlib
import copy
import datetime
import io
import json
import math
import os
import random
import re
import subprocess
import sys
import tomllib

import pytest

from flexarm.cli.main import main
from flexarm.arm.examples import example_path, list_examples

SEED = 20240611
RICH = """\
name = "rich"
gravity = [0.0, -9.81]
initial_theta = [0.1, -0.2]
[[link]]
length = 0.4
E = 70e9
density = 2700.0
shear_modulus = 26e9
shear_factor = 0.85
modes = 2
mode_kind = "clamped-tip"
damping_ratio = 0.02
[link.section]
shape = "tube"
diameter = 0.02
inner_diameter = 0.015
[link.tip]
mass = 0.3
inertia = 0.001
radius = 0.01
[link.motor]
rotor_inertia = 1e-5
gear_ratio = 50.0
stator_mass = 0.5
stator_inertia = 1e-4
[[link]]
length = 0.3
EI = 2.0
mass = 0.1
modes = 1
mode_kind = "linear"
[payload]
mass = 0.1
inertia = 1e-4
radius = 0.02
"""

# values that no numeric key accepts
BAD_NUMBERS = [-1.0, -1e-300, float("nan"), float("inf"), float("-inf"), 1e300, 10**30, -(10**30), True, False,
               "1.0", "", [], [1.0], {}, {"a": 1}, datetime.date(2020, 1, 1)]
BAD_ANYTHING = BAD_NUMBERS + ["nonsense", [[[[[]]]]], {"deep": {"deeper": {"deepest": 1}}}]


def toml_value(value) -> str:
    """Inline TOML for any value the fuzzer produces (inline tables, nested arrays, nan/inf)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value) if abs(value) < 2**63 else repr(float(value))
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value == math.inf else "-inf" if value == -math.inf else repr(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (datetime.date, datetime.datetime)):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(type(value))


def toml_doc(doc: dict) -> str:
    return "".join(f"{json.dumps(k)} = {toml_value(v)}\n" for k, v in doc.items())


def paths(doc, prefix=()):
    """Every (container, key) pair inside a parsed arm document."""
    out = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc)
    for key, value in items:
        out.append((doc, key, prefix + (key,)))
        if isinstance(value, (dict, list)):
            out.extend(paths(value, prefix + (key,)))
    return out


def numeric_leaves(doc):
    return [(c, k, p) for c, k, p in paths(doc) if isinstance(c[k], (int, float)) and not isinstance(c[k], bool)
            and "gravity" not in p and "initial_theta" not in p
            and not any(signed in p for signed in SIGNED_KEYS)]


SIGNED_KEYS = ("joint_angle", "mount_rpy", "axis", "inertia_matrix")
"""Numbers a valid file may have negative (angles, axis components, products of inertia)."""


# Mutations of a parsed valid document, each returning (doc, must_fail)
def m_bad_number(rng, doc):
    container, key, _ = rng.choice(numeric_leaves(doc))
    container[key] = copy.deepcopy(rng.choice(BAD_NUMBERS))
    must = not (key in ("damping_ratio", "gear_ratio") and container[key] is False)  # False is still not a number
    return doc, must


def m_negative(rng, doc):
    container, key, _ = rng.choice(numeric_leaves(doc))
    container[key] = -abs(container[key]) - rng.choice([1e-9, 1.0, 1e6])
    return doc, True


def m_unknown_key(rng, doc):
    tables = [doc] + [c[k] for c, k, _ in paths(doc) if isinstance(c[k], dict)]
    table = rng.choice(tables)
    name = rng.choice(["lenght", "Ei", "masss", "mode", "tipmass", "gravty", "x", "link_", "zz top", "é"])
    table[name] = 1.0
    return doc, True


def m_delete_required(rng, doc):
    link = rng.choice(doc["link"])
    key = rng.choice(["length", "EI", "mass"])
    if key == "EI" and "E" in link:
        key = "E"
    if key == "mass" and "density" in link:
        key = "density"
    if key in ("E", "density") and "EI" not in link and "mass" not in link:
        link.pop(key, None)
        return doc, True
    if key in link:
        link.pop(key)
        return doc, "EI" not in link and "E" not in link or key in ("length", "mass", "density")
    link.pop("length", None)
    return doc, True


def m_delete_any(rng, doc):
    container, key, _ = rng.choice(paths(doc))
    container.pop(key) if isinstance(container, dict) else container.pop(key)
    return doc, None          # may or may not stay valid


def m_wrong_type_anywhere(rng, doc):
    container, key, _ = rng.choice(paths(doc))
    old = container[key]
    new = copy.deepcopy(rng.choice(BAD_ANYTHING))
    if type(new) is type(old) and not isinstance(new, (float, int)):
        new = 12345
    container[key] = new
    return doc, None


def m_too_many_modes(rng, doc):
    rng.choice(doc["link"])["modes"] = rng.choice([31, 100, -1, 2**40])
    return doc, True


def m_bad_kind(rng, doc):
    rng.choice(doc["link"])["mode_kind"] = rng.choice(["clamped", "free", "Clamped-Free", "", "linear2"])
    return doc, True


def m_no_links(rng, doc):
    doc["link"] = rng.choice([[], {}, 0, "link", [[]], [1, 2]])
    return doc, True


def m_bad_vector(rng, doc):
    key = rng.choice(["gravity", "initial_theta"])
    doc[key] = rng.choice([[], [0.0], [0.0, 0.0, 0.0], [float("nan"), 0.0], ["a", "b"], 9.81, [[0.0], [0.0]],
                           [1e9, 0.0], [True, False]])
    return doc, True


def m_deep_nesting(rng, doc):
    depth = rng.choice([10, 60, 150])
    value = 1.0
    for _ in range(depth):
        value = [value] if rng.random() < 0.5 else {"k": value}
    container, key, _ = rng.choice(numeric_leaves(doc))
    container[key] = value
    return doc, True


def m_ratio(rng, doc):
    link = rng.choice(doc["link"])
    key = rng.choice(["damping_ratio", "shear_factor"])
    link[key] = rng.choice([1.0, 1.5, -0.1, 2.0] if key == "damping_ratio" else [0.0, -0.5, 1.01, 5.0])
    return doc, True


def m_inconsistent_material(rng, doc):
    link = doc["link"][0]
    link["EI"] = 123.0
    link["mass"] = link.get("mass", 0.5)
    return doc, "E" in link and "section" in link


DOC_MUTATIONS = [m_bad_number, m_negative, m_unknown_key, m_delete_required, m_delete_any, m_wrong_type_anywhere,
                 m_too_many_modes, m_bad_kind, m_no_links, m_bad_vector, m_deep_nesting, m_ratio,
                 m_inconsistent_material]


# Mutations of the raw text or bytes: (bytes, must_fail)
def t_truncate(rng, text):
    cut = rng.randrange(1, len(text))
    return text[:cut].encode(), None


def t_junk_chars(rng, text):
    pos = rng.randrange(len(text))
    junk = "".join(rng.choice("[]{}=\"'#,.\\\n\t\x00\x01\x7f€\ufeff") for _ in range(rng.randint(1, 6)))
    return (text[:pos] + junk + text[pos:]).encode(), None


def t_drop_line(rng, text):
    lines = text.splitlines(True)
    del lines[rng.randrange(len(lines))]
    return "".join(lines).encode(), None


def t_duplicate_line(rng, text):
    lines = [l for l in text.splitlines(True) if "=" in l]
    line = rng.choice(lines)
    return text.replace(line, line + line, 1).encode(), True


def t_binary(rng, text):
    return bytes(rng.randrange(256) for _ in range(rng.randint(1, 300))), True


def t_bad_utf8(rng, text):
    pos = rng.randrange(len(text))
    return text[:pos].encode() + bytes([rng.choice([0x80, 0xC3, 0xFF, 0xFE])]) + text[pos:].encode(), True


def t_empty(rng, text):
    return rng.choice([b"", b"\n\n", b"# only a comment\n", b"   "]), True


def t_syntax(rng, text):
    return text.replace("=", rng.choice([":", "==", ""]), 1).encode(), True


def t_deep_text(rng, text):
    depth = rng.choice([1000, 3000])
    return (text + "deep = " + "[" * depth + "]" * depth + "\n").encode(), True


def t_huge_integer(rng, text):
    digits = rng.choice(["9" * 5000, "0x" + "f" * 3000, "-" + "1" * 400, "0b" + "1" * 9000])
    key = rng.choice(["length", "EI", "mass", "modes"])
    return re.sub(rf"(?m)^{key} = .*$", f"{key} = {digits}", text, count=1).encode(), None


TEXT_MUTATIONS = [t_truncate, t_junk_chars, t_drop_line, t_duplicate_line, t_binary, t_bad_utf8, t_empty, t_syntax,
                  t_deep_text, t_huge_integer]


def run(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(argv))
        except BaseException as exc:   # anything escaping main is a failure of this test
            return -1, out.getvalue(), f"{type(exc).__name__}: {exc}"
    return rc, out.getvalue(), err.getvalue()


def check_outcome(rc, out, err, must_fail, what):
    assert "Traceback" not in err and "Traceback" not in out, what
    if rc == 0:
        assert must_fail is not True, f"accepted an invalid arm: {what}"
        assert err == "", what
    else:
        assert rc == 2, f"exit {rc} ({err!r}): {what}"
        assert err.count("\n") == 1 and err.startswith("flexarm: ") and err.strip(), f"{err!r}: {what}"
        assert out == "", what


def bases() -> list[str]:
    """The valid files, comment lines removed (so a text mutation hits TOML, not prose)."""
    texts = [example_path(n).read_text() for n in list_examples()] + [RICH]
    return [re.sub(r"(?m)^\s*#.*\n|#.*", "", t) for t in texts]


def test_malformed_arm_files(tmp_path):
    rng = random.Random(SEED)
    texts = bases()
    failures = total = 0
    for i in range(500):
        text = rng.choice(texts)
        if rng.random() < 0.65:
            mutation = rng.choice(DOC_MUTATIONS)
            doc, must_fail = mutation(rng, tomllib.loads(text))
            data = toml_doc(doc).encode()
        else:
            mutation = rng.choice(TEXT_MUTATIONS)
            data, must_fail = mutation(rng, text)
        path = tmp_path / f"case{i:03d}.toml"
        path.write_bytes(data)
        command = rng.choice([["check"], ["check", "--json"]] * 6 + [["beam", "--link", "1"], ["beam", "--json"]])
        argv = [command[0], str(path), *command[1:]]
        rc, out, err = run(argv)
        what = f"case {i} ({mutation.__name__}, seed {SEED}): {data[:300]!r} -> {err.strip()!r}"
        check_outcome(rc, out, err, must_fail, what)
        failures += rc == 2
        total += 1
    assert failures > 0.8 * total      # the generator mostly makes broken files


def test_bad_options():
    rng = random.Random(SEED + 1)
    arm = str(example_path("damaren1998"))
    fixed = [
        [], ["nope"], ["chek", arm], ["--bogus"], ["check"], ["beam"], ["check", arm, "--bogus"],
        ["check", arm, "extra"], ["check", "--example"], ["check", "--example", "nope"],
        ["beam", arm, "--link"], ["beam", arm, "--sections"], ["beam", arm, "--tip", "x"],
        ["beam", arm, "--plot", "/nonexistent-dir/x.png"], ["beam", arm, "--plot", "x.bmp"],
        ["beam", "--example", "damaren1998", arm], ["check", "/"], ["check", "/nonexistent.toml"],
        ["check", ""], ["beam", arm, "--gravity", "-1"], ["beam", arm, "--gravity", "abc"],
        ["beam", arm, "--modes", "0"], ["beam", arm, "--modes", "2.5"],
    ]
    junk = ["abc", "", "-3", "0", "1.5", "1e3", "nan", "inf", "--", "9" * 30, "٣", "0x1", " ", "-0", "3", "100000"]
    for argv in fixed:
        rc, out, err = run(argv)
        check_outcome(rc, out, err, True, f"flexarm {' '.join(argv)} -> {err.strip()!r}")
    for _ in range(150):
        option = rng.choice(["--link", "--sections", "--modes", "--gravity"])
        argv = ["beam", arm, f"{option}={rng.choice(junk)}", "--json"]
        rc, out, err = run(argv)
        # a few random values are legal (--sections=3, --gravity=0): those must succeed cleanly
        check_outcome(rc, out, err, None, f"flexarm {' '.join(argv)} -> {err.strip()!r}")


def test_bad_angle_strings():
    from flexarm.cli.text import parse_angles
    from flexarm.errors import OptionError

    rng = random.Random(SEED + 2)
    alphabet = "0123456789.,-+e degradπ°x "
    for _ in range(300):
        text = "".join(rng.choice(alphabet) for _ in range(rng.randint(0, 12)))
        try:
            values = parse_angles(text, "--theta")
        except OptionError as exc:
            assert "\n" not in str(exc) and str(exc).startswith("--theta ")
        else:
            assert all(math.isfinite(v) for v in values)


@pytest.mark.parametrize("argv, status", [
    (["check", "damaren1998"], 0),
    (["check", "{bad}"], 2),
    (["beam", "damaren1998", "--link", "9"], 2),
    (["frobnicate"], 2),
    (["check", "--help"], 0),
])
def test_console_script_exit_status(tmp_path, argv, status):
    exe = os.path.join(os.path.dirname(sys.executable), "flexarm")
    command = [exe] if os.path.exists(exe) else [sys.executable, "-m", "flexarm.cli.main"]
    argv = [a.replace("{bad}", str(tmp_path / "bad.toml")) for a in argv]
    (tmp_path / "bad.toml").write_text("[[link]]\nlength = -1\n")
    proc = subprocess.run(command + argv, capture_output=True, text=True, timeout=60)
    assert proc.returncode == status, proc.stderr
    assert "Traceback" not in proc.stderr
    if status == 2:
        assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("flexarm: ") and proc.stdout == ""
