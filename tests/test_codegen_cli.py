"""`flexarm codegen`: files, JSON summary, options and errors."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("symengine")

from flexarm.cli.main import main  # noqa: E402


def test_codegen_json_reports_counts_and_writes_the_c_target(tmp_path, capsys):
    assert main(["codegen", "bascetta_prototype", "--out", str(tmp_path), "--no-stiffening",
                 "--motor-model", "approximate", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["options"] == {"geometric_stiffening": False, "motor_model": "approximate"}
    for name in ("inverse_dynamics", "mass_matrix", "forward_dynamics"):
        assert set(out["ops"][name]) >= {"trig", "add", "mul", "div", "sqrt"}
    # forward dynamics holds the mass matrix, the bias forces and one division per pivot
    fd, m = out["ops"]["forward_dynamics"], out["ops"]["mass_matrix"]
    assert fd["mul"] > m["mul"] and fd["div"] == out["nq"]
    assert out["plain_lagrange"]["inverse_dynamics"]["trig"] > 100
    assert out["flexrob"]["flexrob"] == {"trig": 2, "add": 484, "mul": 648, "div": 3, "sqrt": None}
    assert out["flexrob"]["generated"]["mul"] <= 648
    info = json.loads((tmp_path / "model.json").read_text())
    assert info["nq"] == 6 and info["q_names"][0] == "theta1"
    assert {"flexarm_model.c", "flexarm_model.h", "Makefile"} <= {p.name for p in tmp_path.iterdir()}


def test_codegen_table_output(tmp_path, capsys):
    assert main(["codegen", "damaren1998", "--out", str(tmp_path), "--no-lagrange"]) == 0
    text = capsys.readouterr().out
    assert "inverse_dynamics" in text and "FLEXROB (paper)" in text and "plain Euler-Lagrange" in text


def test_codegen_bad_target_exits_2(tmp_path, capsys):
    assert main(["codegen", "damaren1998", "--out", str(tmp_path), "--target", "vhdl"]) == 2
    assert "invalid choice: 'vhdl'" in capsys.readouterr().err
    assert main(["codegen", "nosucharm", "--out", str(tmp_path)]) == 2
    assert "bundled arm" in capsys.readouterr().err
