"""``flexarm reproduce``: the seed papers' tables and figures beside flexarm's numbers, in one
report (:mod:`flexarm.studies.reproduce`)."""

from __future__ import annotations

import os
import sys

from flexarm.choices import REPRODUCE_TARGETS
from flexarm.cli.text import format_table, out
from flexarm.errors import OptionError

__all__ = ["register"]

REPRODUCE_EPILOG = """\
examples:
  flexarm reproduce all --out report/            every item of the three papers
  flexarm reproduce damaren1998 --out damaren/ --quick
  flexarm reproduce bascetta --out bascetta/

Writes DIR/report.html (one page with its PNGs) and DIR/report.md (the same in Markdown): each
table and figure flexarm can compute, beside the paper's numbers with the difference; its status
is 'matches', 'differs' (with the reason and the docs that show it) or 'not yet reproducible'.
A line per item on stderr as it finishes; --quick runs the fast items only (a few minutes) and
lists the others as not run.
"""


def register(add, arm_args) -> None:
    """Add ``reproduce`` to the parser."""
    p = add("reproduce", "the seed papers' tables and figures, beside flexarm's numbers",
            REPRODUCE_EPILOG, command_reproduce,
            docs=("sweep", "morris", "control", "codegen", "spatial", "large-deflection"))
    p.add_argument("target", metavar="PAPER", choices=REPRODUCE_TARGETS,
                   help="|".join(REPRODUCE_TARGETS))
    p.add_argument("--out", metavar="DIR", required=True, help="folder of the report (created)")
    p.add_argument("--quick", action="store_true", help="the fast items only (a few minutes)")


def _progress(line: str) -> None:
    sys.stderr.write(f"flexarm: reproduce {line}\n")
    sys.stderr.flush()


def command_reproduce(args) -> int:
    from flexarm.studies.reproduce import reproduce, write_report

    if os.path.exists(args.out) and not os.path.isdir(args.out):
        raise OptionError("--out", args.out, "expected a folder (or a new name), not a file")
    parent = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(parent):
        raise OptionError("--out", args.out, f"expected a folder in an existing one ({parent} does not exist)")
    items = reproduce(args.target, args.out, quick=args.quick, progress=_progress)
    html_path, markdown_path = write_report(items, args.out)
    out(format_table(["paper", "item", "status", "reason"],
                     [[i.paper, i.key, i.status, (i.reason[:70] + "...") if len(i.reason) > 73 else i.reason]
                      for i in items]))
    out(f"report: {html_path} (Markdown: {markdown_path})")
    return 0
