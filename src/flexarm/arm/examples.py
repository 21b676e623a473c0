"""The arm files bundled with flexarm (the seed papers' arms), by name.

The files live in the package, ``src/flexarm/arm/bundled/*.toml`` (the one source of truth; they are
package data, so they ship in the wheel). ``examples/arms/README.md`` points there.

>>> list_examples()
['bascetta_prototype', 'damaren1998', 'morris_madani', 'oakley_cannon']
>>> spec = load_example("damaren1998")
"""

from __future__ import annotations

import os
from pathlib import Path

from flexarm.errors import OptionError
from flexarm.arm.spec import ArmSpec, load_arm

__all__ = ["list_examples", "example_path", "load_example", "is_example"]


def _folder() -> Path:
    """The package's folder of bundled arms (package data next to this module; found without
    importlib.resources, whose import costs more than a whole arm file's loading)."""
    return Path(__file__).parent / "bundled"


def list_examples() -> list[str]:
    """Names of the bundled arm files (without ``.toml``), sorted."""
    folder = _folder()
    if not folder.is_dir():
        return []
    return sorted(name[:-5] for name in os.listdir(folder) if name.endswith(".toml"))


def is_example(name: str) -> bool:
    """True when ``name`` (optionally ending in ``.toml``) is a bundled arm."""
    return _stem(name) in list_examples()


def _stem(name: str) -> str:
    return name[:-5] if name.endswith(".toml") else name


def example_path(name: str) -> Path:
    """Path of the bundled arm file ``name`` (e.g. ``'damaren1998'``; ``.toml`` optional).

    Raises
    ------
    OptionError
        When there is no bundled arm of that name (the message lists them and suggests the
        closest).
    """
    names = list_examples()
    stem = _stem(str(name))
    if stem not in names:
        import difflib   # deferred: only a wrong name needs it

        close = difflib.get_close_matches(stem, names, n=1, cutoff=0.5)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise OptionError("example", repr(str(name)), f"no bundled arm of that name; {hint}expected one of: "
                          f"{', '.join(names)}")
    return _folder() / f"{stem}.toml"


def load_example(name: str) -> ArmSpec:
    """``load_arm(example_path(name))``."""
    return load_arm(example_path(name))
