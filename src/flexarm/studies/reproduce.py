"""``flexarm reproduce``: every table and figure of the seed papers that flexarm can compute, set
beside the paper's numbers, in one report (an HTML page with its PNGs, and a Markdown twin).

    items = reproduce("all", out_dir, quick=False, progress=print)
    html, markdown = write_report(items, out_dir)

Each item of :data:`ITEMS` is a function ``(out_dir) -> Item`` in
:mod:`~flexarm.studies.reproduce_damaren`, :mod:`~flexarm.studies.reproduce_bascetta` or
:mod:`~flexarm.studies.reproduce_morris`; its status is ``matches``, ``differs`` (with the
reason, and the docs section that shows it) or ``not yet reproducible`` (what is missing). An
issue that makes another figure reproducible adds its function to ITEMS.
"""

from __future__ import annotations

import html
import math
import os
import time
from dataclasses import dataclass, field, replace
from typing import Callable

from flexarm.choices import REPRODUCE_TARGETS
from flexarm.errors import FlexarmError, OptionError
from flexarm.files import atomic_write

__all__ = ["Item", "Row", "ITEMS", "STATUSES", "reproduce", "write_report", "row", "items_for"]

STATUSES = ("matches", "differs", "not yet reproducible", "not run (quick)")
PAPERS = {"morris1995": "Morris & Madani (1995), Static and dynamic modelling of a two-flexible-link robot manipulator",
          "damaren1998": "Damaren (1998), Modal properties and control system design for two-link flexible manipulators",
          "bascetta": "Bascetta, Bernasconi, Locatelli, Rocco, Efficient models for flexible manipulators with motors at the joints (FLEXROB)"}


@dataclass(frozen=True)
class Row:
    """One quantity: the paper's value (None: the paper gives none), flexarm's, and the relative
    difference (flexarm / paper - 1; None where not a number)."""
    quantity: str
    paper: object
    flexarm: object
    difference: float | None = None


def row(quantity: str, paper, ours) -> Row:
    """A Row with the relative difference of two numbers."""
    if isinstance(paper, (int, float)) and isinstance(ours, (int, float)) and paper != 0:
        return Row(quantity, paper, ours, float(ours) / float(paper) - 1.0)
    return Row(quantity, paper, ours)


@dataclass(frozen=True)
class Item:
    """One table or figure of a paper and how flexarm stands against it."""
    paper: str
    key: str
    title: str
    status: str
    rows: tuple = ()
    reason: str = ""
    docs: str = ""
    figures: tuple = ()
    seconds: float = 0.0


@dataclass(frozen=True)
class Entry:
    """A registered item: its paper, its key, whether a quick report runs it, and its function."""
    paper: str
    key: str
    title: str
    quick: bool
    run: Callable = field(repr=False)


def _entries() -> tuple:
    from flexarm.studies import reproduce_bascetta, reproduce_damaren, reproduce_morris

    return reproduce_morris.ENTRIES + reproduce_damaren.ENTRIES + reproduce_bascetta.ENTRIES


ITEMS = _entries
"""The registered items (a function, so the item modules load when asked)."""


def items_for(target: str) -> list:
    """The registered entries of one paper (or 'all')."""
    if target not in REPRODUCE_TARGETS:
        raise OptionError("target", target, f"expected one of {', '.join(REPRODUCE_TARGETS)}")
    return [e for e in ITEMS() if target in ("all", e.paper)]


def reproduce(target: str, out_dir, quick: bool = False,
              progress: Callable[[str], None] | None = None) -> list:
    """Run the items of ``target`` (a paper of REPRODUCE_TARGETS or 'all'), writing their
    figures into ``out_dir``; ``quick`` runs the fast ones only (the others are listed as not
    run). ``progress(line)`` is called once per item, when it is done. Returns the Items."""
    entries = items_for(target)
    os.makedirs(out_dir, exist_ok=True)
    items = []
    for k, entry in enumerate(entries, start=1):
        started = time.perf_counter()
        if quick and not entry.quick:
            item = Item(entry.paper, entry.key, entry.title, "not run (quick)",
                        reason="a longer run, left out of a quick report")
        else:
            item = _run(entry, out_dir)
        item = replace(item, seconds=time.perf_counter() - started)
        items.append(item)
        if progress is not None:
            progress(f"[{k}/{len(entries)}] {entry.paper} {entry.key}: {item.status} ({item.seconds:.1f} s)")
    return items


def _run(entry: Entry, out_dir) -> Item:
    """One item; a missing optional dependency or a request flexarm cannot answer makes it
    'not yet reproducible' with that reason (the report goes on)."""
    try:
        return entry.run(out_dir)
    except (ImportError, FlexarmError) as error:
        return Item(entry.paper, entry.key, entry.title, "not yet reproducible",
                    reason=f"{type(error).__name__}: {' '.join(str(error).split())}")


# --------------------------------------------------------------------------------------------
# The report
# --------------------------------------------------------------------------------------------
def _fmt(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(_fmt(v) for v in value) + ")"
    return str(value)


def _difference(value: float | None) -> str:
    return "—" if value is None else f"{100 * value:+.3g} %"


def _counts(items) -> str:
    return ", ".join(f"{sum(i.status == s for i in items)} {s}" for s in STATUSES
                     if any(i.status == s for i in items))


def _docs_link(docs: str, prefix: str) -> str:
    return f"{prefix}{docs}" if docs else ""


def markdown_report(items, docs_prefix: str = "../docs/") -> str:
    """The report as Markdown."""
    lines = ["# flexarm against the seed papers", "", f"{len(items)} items: {_counts(items)}.", ""]
    for paper in PAPERS:
        mine = [i for i in items if i.paper == paper]
        if not mine:
            continue
        lines += [f"## {PAPERS[paper]}", "", "| item | status | reason |", "|---|---|---|"]
        lines += [f"| {i.key}: {i.title} | {i.status} | {i.reason or ''}"
                  + (f" ([docs]({_docs_link(i.docs, docs_prefix)}))" if i.docs else "") + " |" for i in mine]
        for i in mine:
            lines += ["", f"### {i.key}: {i.title}", "", f"**{i.status}**" + (f": {i.reason}" if i.reason else "")]
            if i.rows:
                lines += ["", "| quantity | paper | flexarm | difference |", "|---|---|---|---|"]
                lines += [f"| {r.quantity} | {_fmt(r.paper)} | {_fmt(r.flexarm)} | {_difference(r.difference)} |"
                          for r in i.rows]
            lines += [f"\n![{i.key}]({name})" for name in i.figures]
        lines.append("")
    return "\n".join(lines) + "\n"


_STYLE = """body{font-family:sans-serif;max-width:70em;margin:auto;padding:1em}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:.2em .5em}
.matches{color:#070}.differs{color:#a50}.not{color:#888}img{max-width:100%}"""


def html_report(items, docs_prefix: str = "../docs/") -> str:
    """The report as one HTML page (the PNGs beside it)."""
    e = html.escape
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>flexarm reproduce</title>",
             f"<style>{_STYLE}</style></head><body><h1>flexarm against the seed papers</h1>",
             f"<p>{len(items)} items: {e(_counts(items))}.</p>"]
    for paper in PAPERS:
        mine = [i for i in items if i.paper == paper]
        if not mine:
            continue
        parts.append(f"<h2>{e(PAPERS[paper])}</h2><table><tr><th>item</th><th>status</th><th>reason</th></tr>")
        for i in mine:
            link = f" (<a href='{e(_docs_link(i.docs, docs_prefix))}'>docs</a>)" if i.docs else ""
            parts.append(f"<tr><td><a href='#{e(paper + i.key)}'>{e(i.key)}: {e(i.title)}</a></td>"
                         f"<td class='{i.status.split()[0]}'>{e(i.status)}</td><td>{e(i.reason)}{link}</td></tr>")
        parts.append("</table>")
        for i in mine:
            parts.append(f"<h3 id='{e(paper + i.key)}'>{e(i.key)}: {e(i.title)}</h3>"
                         f"<p class='{i.status.split()[0]}'><b>{e(i.status)}</b> {e(i.reason)}</p>")
            if i.rows:
                parts.append("<table><tr><th>quantity</th><th>paper</th><th>flexarm</th><th>difference</th></tr>")
                parts += [f"<tr><td>{e(r.quantity)}</td><td>{e(_fmt(r.paper))}</td><td>{e(_fmt(r.flexarm))}</td>"
                          f"<td>{e(_difference(r.difference))}</td></tr>" for r in i.rows]
                parts.append("</table>")
            parts += [f"<p><img src='{e(name)}' alt='{e(i.key)}'></p>" for name in i.figures]
    parts.append("</body></html>")
    return "\n".join(parts)


def _installed_docs() -> str:
    """The docs shipped with the package, as a file URL prefix."""
    from pathlib import Path

    return (Path(__file__).resolve().parents[1] / "docs").as_uri() + "/"


def write_report(items, out_dir, docs_prefix: str | None = None) -> tuple[str, str]:
    """Write ``report.html`` and ``report.md`` into out_dir (docs linked under ``docs_prefix``,
    default: the installed package's docs); returns their paths."""
    docs_prefix = _installed_docs() if docs_prefix is None else docs_prefix
    paths = os.path.join(out_dir, "report.html"), os.path.join(out_dir, "report.md")
    for path, text in zip(paths, (html_report(items, docs_prefix), markdown_report(items, docs_prefix))):
        atomic_write(path, lambda tmp, text=text: _write_text(tmp, text), option="out")
    return paths


def _write_text(path: str, text: str) -> None:
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(text)


def save_figure_in(out_dir, name: str, fig) -> str:
    """Save a figure of an item into out_dir; returns its file name (for the report)."""
    from flexarm.sim.plot import save_figure

    save_figure(fig, os.path.join(out_dir, name), option="out")
    return name
