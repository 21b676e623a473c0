"""What every command tells its user: the documentation page its --help points to, and one
``wrote PATH`` line per file it writes (issue 15), with --json output that stays one JSON
document (the written paths in its "files" list) and an empty stderr."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_cli import run_ok

from flexarm.cli.docs import doc_topics
from flexarm.cli.main import build_parser

COMMANDS = build_parser()._flexarm_commands


@pytest.mark.parametrize("command", [c for c in COMMANDS if c != "docs"])
def test_every_command_help_names_its_shipped_docs_pages(command):
    text = run_ok(command, "--help")
    pointers = [line for line in text.splitlines() if line.startswith("Documentation: ")]
    assert len(pointers) == 1, text
    topics = [item.strip().removeprefix("flexarm docs ") for item in
              pointers[0].removeprefix("Documentation: ").split(";")]
    assert topics and set(topics) <= set(doc_topics())   # each one a page `flexarm docs` prints
    assert "docs/" not in text      # no repository path: the wheel has no docs/ folder


def _wrote(out: str) -> list[str]:
    return [line.removeprefix("wrote ") for line in out.splitlines() if line.startswith("wrote ")]


def _check_files(paths):
    for path in paths:
        assert path.is_file() and path.stat().st_size > 0


# every command that writes a file, with its output options (a short run each)
WRITERS = {
    "simulate": (["simulate", "damaren1998", "--to", "10,10deg", "--duration", "2",
                  "--t-end", "0.2", "--dt", "0.01"],
                 [("--out", "run.h5"), ("--csv", "run.csv"), ("--plot", "run.png"),
                  ("--snapshots", "snap.png")]),
    "modes": (["modes", "damaren1998"], [("--plot", "modes.png"), ("--export", "arm.npz")]),
    "beam": (["beam", "damaren1998"], [("--plot", "beam.png")]),
    "workspace": (["workspace", "morris_madani", "--sections", "2"], [("--plot", "ws.png")]),
    "superpose": (["superpose", "morris_madani", "--to", "5,-5deg", "--duration", "0.5",
                   "--t-end", "0.5", "--dt", "0.01"], [("--plot", "sup.png")]),
}


@pytest.mark.parametrize("command", sorted(WRITERS))
def test_each_written_file_is_reported_once(command, tmp_path):
    argv, outputs = WRITERS[command]
    text_dir, json_dir = tmp_path / "text", tmp_path / "json"
    text_dir.mkdir(), json_dir.mkdir()
    options = [[flag, str(text_dir / name)] for flag, name in outputs]
    out = run_ok(*argv, *sum(options, []))              # run_ok: stderr stays empty
    expected = [str(text_dir / name) for _, name in outputs]
    assert _wrote(out) == expected                      # one line each, in the order written
    _check_files([Path(p) for p in expected])
    options = [[flag, str(json_dir / name)] for flag, name in outputs]
    summary = json.loads(run_ok(*argv, *sum(options, []), "--json"))   # one JSON document
    assert summary["files"] == [str(json_dir / name) for _, name in outputs]
    assert sorted(p.name for p in json_dir.iterdir()) == sorted(name for _, name in outputs)


def test_json_without_outputs_lists_no_files():
    summary = json.loads(run_ok("modes", "damaren1998", "--json"))
    assert summary["files"] == []


def test_codegen_reports_every_file_it_writes(tmp_path):
    pytest.importorskip("symengine")
    out = run_ok("codegen", "damaren1998", "--out", str(tmp_path), "--no-lagrange")
    written = _wrote(out)
    assert sorted(written) == sorted(str(p) for p in tmp_path.iterdir())
    assert {"flexarm_model.c", "flexarm_model.h", "Makefile", "model.json"} == \
        {p.rsplit("/", 1)[-1] for p in written}


def test_saved_arm_files_point_to_the_shipped_docs():
    # a saved arm file is kept outside the repository: its header names the docs command
    from flexarm.arm.examples import load_example
    from flexarm.arm.spec import dump_arm

    header = dump_arm(load_example("damaren1998")).splitlines()[0]
    assert "flexarm docs arm-file" in header and "docs/" not in header
    assert "arm-file" in doc_topics()
