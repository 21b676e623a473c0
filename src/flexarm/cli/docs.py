"""``flexarm docs [TOPIC]``: list the documentation shipped with flexarm, or print one page.

The pages are the repository's docs/*.md; the package carries them as flexarm/docs (a link to
docs/ in the source tree, copied into the wheel as package data), so that they reach users of
an installed wheel too."""

from __future__ import annotations

from importlib import resources

from flexarm.cli.text import format_table, out
from flexarm.errors import OptionError

__all__ = ["register", "doc_topics", "doc_text"]

DOCS_EPILOG = """\
examples:
  flexarm docs              list the topics
  flexarm docs arm-file     print the arm-file reference
  flexarm docs simulation | less

The pages ship inside the package, so this works wherever flexarm is installed.
"""


def _folder():
    return resources.files("flexarm") / "docs"


def doc_topics() -> dict[str, str]:
    """Topic name (the file name without .md) -> the page's first heading."""
    topics = {}
    for page in sorted(_folder().iterdir(), key=lambda p: p.name):
        if page.name.endswith(".md"):
            heading = page.read_text(encoding="utf-8").lstrip().splitlines()[0]
            topics[page.name[:-3]] = heading.lstrip("# ").strip()
    return topics


def doc_text(topic: str) -> str:
    """The Markdown text of the page ``topic`` (a name from :func:`doc_topics`)."""
    topics = doc_topics()
    if topic not in topics:
        raise OptionError("topic", topic, f"expected one of {', '.join(topics)}")
    return (_folder() / f"{topic}.md").read_text(encoding="utf-8")


def command_docs(args) -> int:
    if args.topic is None:
        out(format_table(["topic", "title"], [[name, title] for name, title in doc_topics().items()]))
        out("\nflexarm docs TOPIC prints one page.")
    else:
        out(doc_text(args.topic).rstrip("\n"))
    return 0


def register(add, arm_args) -> None:
    """Add ``docs`` to the parser."""
    p = add("docs", "list the documentation, or print one page", DOCS_EPILOG, command_docs)
    p.add_argument("topic", nargs="?", metavar="TOPIC", help="a page, e.g. arm-file (none: list them)")
