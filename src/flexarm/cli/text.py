"""Text helpers of the command line: one-line usage errors, angle lists, integer options, aligned
tables, finite-only JSON, the arm argument (a path or a bundled arm's name) and stdout."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import Any, Sequence

from flexarm.arm.examples import example_path, is_example, list_examples
from flexarm.arm.spec import ArmSpec, load_arm
from flexarm.errors import ArmFileError, FlexarmError, ModelError, OptionError

__all__ = ["UsageError", "Parser", "FORMATTER", "parse_angles", "int_option", "fmt", "format_table",
           "dumps_json", "check_finite", "load_arm_arg", "out", "report_files"]


# --------------------------------------------------------------------------------------------
# Argument parsing that never prints more than one line on an error
# --------------------------------------------------------------------------------------------
class UsageError(FlexarmError):
    """A command-line usage error found by argparse (printed as one line, exit status 2)."""


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors raise :class:`UsageError` (one line + a ``--help`` hint)."""

    def error(self, message: str):  # type: ignore[override]
        message = " ".join(str(message).split())
        if "invalid choice" in message and hasattr(self, "_flexarm_commands"):
            word = message.split("invalid choice: ", 1)[1].split(" ", 1)[0].strip("'\"")
            close = _close_match(word, self._flexarm_commands, 0.6)
            if close:
                message += f"; did you mean {close[0]!r}?"
        raise UsageError(f"{message} (see '{self.prog} --help')")


FORMATTER = argparse.RawDescriptionHelpFormatter


# --------------------------------------------------------------------------------------------
# Reusable helpers
# --------------------------------------------------------------------------------------------
_UNITS = {"deg": math.pi / 180.0, "°": math.pi / 180.0, "rad": 1.0}


def parse_angles(text: str, option: str = "angles", count: int | None = None) -> list[float]:
    """Parse a comma-separated list of angles into radians.

    Each item may end in ``deg`` (or ``°``) or ``rad``. A unit on the last item applies to every
    item without one (``"90,90deg"``: both in degrees); otherwise an item without a unit is in
    radians, and then it must be 0 when another item says ``deg`` (``"30,45deg,1"`` is refused
    rather than read as 30 degrees and 1 radian).

    Parameters
    ----------
    text : str
        e.g. ``"0,90deg"``, ``"0.1, -0.2rad"``, ``"30deg,45deg"``.
    option : str
        The option name used in error messages (``--theta``).
    count : int, optional
        The number of angles required (e.g. the number of joints).

    Returns
    -------
    list of float
        The angles in radians.

    Raises
    ------
    OptionError
        Empty items, non-numbers, non-finite values, unit mix-ups or a wrong count.

    Examples
    --------
    >>> [round(a, 6) for a in parse_angles("0,90deg")]
    [0.0, 1.570796]
    """
    if not isinstance(text, str) or not text.strip():
        raise OptionError(option, repr(text), "expected comma-separated angles such as 0,90deg (unit deg or rad; default rad)")
    values: list[float] = []
    units: list[str | None] = []
    for item in text.split(","):
        raw = item.strip()
        unit = next((u for u in _UNITS if raw.lower().endswith(u)), None)
        number = raw[: -len(unit)].strip() if unit else raw
        try:
            value = float(number)
        except ValueError:
            raise OptionError(option, repr(text), f"{raw!r} is not an angle; expected numbers with an optional "
                                                  "deg or rad suffix, e.g. 0,90deg") from None
        if not math.isfinite(value) or abs(value) > 1e6:
            raise OptionError(option, repr(text), f"{raw!r}: expected a finite angle")
        values.append(value * _UNITS[unit] if unit else value)
        units.append(unit)
    # a unit on the last item is the list's unit: "90,90deg" is two right angles
    if units and units[-1] is not None:
        values = [value if unit else value * _UNITS[units[-1]] for value, unit in zip(values, units)]
        units = [unit or units[-1] for unit in units]
    if any(u in ("deg", "°") for u in units):
        for raw, unit, value in zip(text.split(","), units, values):
            if unit is None and value != 0.0:
                raise OptionError(option, repr(text), f"{raw.strip()!r} has no unit (radians) next to angles in deg; "
                                                      f"write {raw.strip()}deg or {raw.strip()}rad")
    if count is not None and len(values) != count:
        raise OptionError(option, repr(text), f"expected {count} angle{'s' if count != 1 else ''}, got {len(values)}")
    return values


def int_option(option: str, text: Any, low: int, high: int, what: str = "") -> int:
    """An integer option within ``low..high`` (OptionError otherwise)."""
    expected = f"expected an integer {low}..{high}" + (f" ({what})" if what else "")
    if isinstance(text, bool):
        raise OptionError(option, text, expected)
    try:
        value = int(str(text).strip())
    except ValueError:
        raise OptionError(option, repr(text) if not str(text).strip() else text, expected) from None
    if not low <= value <= high:
        raise OptionError(option, text, expected)
    return value


def fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value + 0.0:.6g}"   # + 0.0 turns -0.0 into 0.0
    return str(value)


def format_table(headers: Sequence[str], rows: Sequence[Sequence[Any]], indent: str = "  ") -> str:
    """An aligned text table: numbers right-aligned (6 significant digits), text left-aligned.

    Parameters
    ----------
    headers : sequence of str
    rows : sequence of sequences
        Cells: float, int, str, bool or None (shown as ``-``).
    indent : str
        Prefix of every line.

    Returns
    -------
    str
        The table, lines joined by newlines, no trailing newline.
    """
    cells = [[fmt(c) for c in row] for row in rows]
    numeric = [all(isinstance(row[j], (int, float)) and not isinstance(row[j], bool) or row[j] is None
                   for row in rows) if rows else False for j in range(len(headers))]
    widths = [max([len(h)] + [len(r[j]) for r in cells]) for j, h in enumerate(headers)]

    def line(values):
        parts = [v.rjust(w) if num else v.ljust(w) for v, w, num in zip(values, widths, numeric)]
        return (indent + "  ".join(parts)).rstrip()

    return "\n".join([line(headers)] + [line(r) for r in cells])


def _finite_tree(obj: Any, path: str) -> Any:
    """Copy of a JSON tree with floats checked finite (ModelError naming the key if not)."""
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return obj
    if isinstance(obj, float) or hasattr(obj, "dtype"):
        if hasattr(obj, "tolist"):
            obj = obj.tolist()
            if isinstance(obj, list):
                return [_finite_tree(v, f"{path}[{i}]") for i, v in enumerate(obj)]
            if isinstance(obj, (bool, int)):
                return obj
        value = float(obj) + 0.0   # -0.0 -> 0.0
        if not math.isfinite(value):
            raise ModelError(f"{path or 'result'} = {value}: the model gave a non-finite number for this arm "
                             "(check the arm's magnitudes)")
        return value
    if isinstance(obj, dict):
        return {str(k): _finite_tree(v, f"{path}.{k}" if path else str(k)) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_tree(v, f"{path}[{i}]") for i, v in enumerate(obj)]
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def dumps_json(obj: Any) -> str:
    """JSON text (indent 2) in which every number is finite; a NaN/inf raises ModelError."""
    return json.dumps(_finite_tree(obj, ""), indent=2, allow_nan=False)


def check_finite(values: dict[str, Any]) -> None:
    """ModelError when a number to be printed in a table is not finite."""
    _finite_tree(values, "")


def load_arm_arg(arg: str | None, example: str | None = None) -> ArmSpec:
    """The arm named on the command line: a file path, or a bundled arm's name.

    A path that exists wins; otherwise a bundled name (``damaren1998``, with or without
    ``.toml``) is looked up; ``example`` (from ``--example``) always means a bundled arm.
    """
    if example is not None:
        if arg is not None:
            raise OptionError("--example", example, "give either an ARM file or --example NAME, not both")
        return load_arm(example_path(example))
    if arg is None:
        raise OptionError("ARM", "(missing)", "expected an arm file or a bundled arm name "
                                              f"({', '.join(list_examples())})")
    if os.path.exists(arg):
        return load_arm(arg)
    if is_example(arg):
        return load_arm(example_path(arg))
    if os.sep not in arg and "/" not in arg and not arg.endswith(".toml"):
        close = _close_match(arg, list_examples(), 0.5)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise ArmFileError(arg or "''", None, f"no such file, and no bundled arm of that name; {hint}"
                                      f"bundled arms: {', '.join(list_examples())}")
    return load_arm(arg)


def _close_match(word: str, choices, cutoff: float) -> list[str]:
    """The closest of ``choices`` to a mistyped ``word`` (difflib, imported for a mistake only)."""
    import difflib

    return difflib.get_close_matches(word, choices, n=1, cutoff=cutoff)


def out(text: str = "") -> None:
    sys.stdout.write(text + "\n")


def report_files(paths) -> None:
    """One line ``wrote PATH`` per file a command wrote, on stdout after its results. Under
    --json a command lists them in the JSON's "files" instead, so that stdout stays one JSON
    document and stderr stays for errors, warnings and progress."""
    for path in paths:
        out(f"wrote {path}")
