"""flexarm workspace / flexarm superpose: JSON keys, numbers from the library, one-line errors."""

import json
import math

import pytest

from flexarm.cli.main import main


def _run(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_superpose_json(capsys):
    status, out, _ = _run(capsys, "superpose", "morris_madani", "--to", "30,-30deg", "--duration", "1",
                          "--t-end", "2", "--dt", "0.005", "--json")
    assert status == 0
    data = json.loads(out)
    for key in ("final_tip_xy_m", "link1_tip_xy_m", "max_tip_deflection_m", "link1_rotation_deg",
                "initial_tip_xy_m"):
        assert key in data
    assert data["theta_to_rad"] == pytest.approx([math.radians(30), -math.radians(30)], rel=1e-12)
    # the start is the corrected static shape: link 1's tip x below l, y at the lumped sag
    assert 0.9 < data["link1_tip_initial_xy_m"][0] < 0.976
    assert data["holding_torque_initial_Nm"][0] == pytest.approx(1.4 * 9.81 * 0.976, rel=1e-12)


def test_workspace_json_and_plot(capsys, tmp_path):
    path = tmp_path / "ws.png"
    status, out, _ = _run(capsys, "workspace", "morris_madani", "--json", "--plot", str(path))
    assert status == 0 and path.stat().st_size > 1000
    radius = json.loads(out)["radius_m"]
    assert radius["rigid"] == pytest.approx(1.952, rel=1e-15)
    assert set(radius) == {"rigid", "linear", "corrected", "elastica", "engine"}


@pytest.mark.parametrize("argv, name", [
    (("superpose", "morris_madani", "--to", "30deg"), "--to"),
    (("superpose", "morris_madani"), "--to"),
    (("superpose", "morris_madani", "--to", "30,-30deg", "--duration", "0"), "--duration"),
    (("superpose", "morris_madani", "--to", "30,-30deg", "--t-end", "x"), "--t-end"),
    (("superpose", "morris_madani", "--to", "30,-30deg", "--sections", "0"), "--sections"),
    (("workspace", "morris_madani", "--plot", "/no/such/folder/a.png"), "--plot"),
    (("workspace", "damaren1998"), "gravity"),
])
def test_bad_options_are_one_line_exit_2(capsys, argv, name):
    status, out, err = _run(capsys, *argv)
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and name in err


def test_one_link_arm_is_refused(capsys, tmp_path):
    arm = tmp_path / "one.toml"
    arm.write_text("gravity = [0.0, -9.81]\n[[link]]\nlength = 1.0\nEI = 10.0\nmass = 0.5\n")
    status, _, err = _run(capsys, "superpose", str(arm), "--to", "30,-30deg")
    assert status == 2 and "ARM" in err and "two-link" in err
