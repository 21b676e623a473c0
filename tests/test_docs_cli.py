"""``flexarm docs``: the docs shipped in the package are the repository's docs/*.md."""

from __future__ import annotations

from pathlib import Path

from flexarm.cli.main import main

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_docs_prints_the_arm_file_page(capsys):
    assert main(["docs", "arm-file"]) == 0
    printed = capsys.readouterr().out
    assert printed == (DOCS / "arm-file.md").read_text(encoding="utf-8").rstrip("\n") + "\n"
    assert printed.startswith("# The arm file (TOML)")


def test_docs_lists_every_page_and_refuses_an_unknown_one(capsys):
    assert main(["docs"]) == 0
    listing = capsys.readouterr().out
    for page in DOCS.glob("*.md"):
        assert page.stem in listing
    assert main(["docs", "arm_file"]) == 2
    assert "expected one of" in capsys.readouterr().err
