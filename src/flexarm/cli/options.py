"""Options shared by the commands that build a model or run one: the model flags, number and gain
parsing, the run file, and output paths checked before any work is done.

A value may come from the command line or from a run file (``--run FILE.toml``); an
:class:`Options` remembers where each one came from, so a bad value is reported under the name
the user wrote (``--kp`` or ``run.toml: controller.kp``).
"""

from __future__ import annotations

import argparse
import math
import os
import tomllib
from contextlib import contextmanager
from dataclasses import replace


from flexarm.arm.spec import MAX_MODES, THETA_MAX, ArmSpec, validate_arm
from flexarm.choices import JOINT_UNITS, MOTOR_MODELS
from flexarm.cli.flags import flag_for
from flexarm.cli.text import int_option, parse_angles
from flexarm.errors import ArmFileError, OptionError

__all__ = ["model_options", "build_arm_model", "spatial_modes_per_link", "read_run_file", "Options", "number", "gains",
           "joint_coordinates", "format_joint_coordinates", "check_output", "writing", "two_link_arm", "OUTPUT_SUFFIXES"]

RUN_FILE_KEYS = {
    "trajectory": {"profile", "from", "to", "to_xy", "to_xyz", "duration"},
    "controller": {"kind", "mu", "kp", "kd", "bandwidth_hz", "damping", "shaper", "torque_table",
                   "gravity_compensation", "feedforward", "task"},
    "integrator": {"rtol", "atol", "dt", "t_end", "method", "engine"},
}
MAX_RUN_FILE_BYTES = 1_000_000
OUTPUT_SUFFIXES = {"--out": (".h5", ".hdf5"), "--csv": (".csv",),
                   "--plot": (".png", ".pdf", ".svg"), "--snapshots": (".png", ".pdf", ".svg"),
                   "--animate": (".gif", ".mp4"), "--export": (".npz", ".mat")}


def model_options(p) -> None:
    """--modes-per-link, --motor-model, --no-stiffening."""
    p.add_argument("--modes-per-link", metavar="N", help="override the number of modes of every link and of the base "
                   "(spatial arms: N bending modes in each plane of every flexible link, torsion as the file "
                   "says; or N,M,T: in-plane, out-of-plane, torsion)")
    p.add_argument("--motor-model", choices=MOTOR_MODELS, default="complete",
                   help="rotors with their gyroscopic coupling (complete) or Bascetta's approximation")
    p.add_argument("--no-stiffening", action="store_true",
                   help="leave out geometric stiffening (as the seed papers' models do)")


def build_arm_model(spec: ArmSpec, modes_per_link=None, motor_model: str = "complete",
                    stiffening: bool = True):
    """The dynamics model, with the modes of every link and of the flexible base overridden by
    ``modes_per_link`` if given; the spatial model for ``space = "spatial"``
    (:func:`spatial_modes_per_link` reads its ``--modes-per-link``)."""
    from flexarm.engine.model import build_model

    if spec.space == "spatial":
        from flexarm.engine.spatial_model import build_spatial_model

        counts = None if modes_per_link is None else spatial_modes_per_link(modes_per_link)
        return build_spatial_model(spec, stiffening, motor_model, modes_per_link=counts)
    if modes_per_link is not None:
        n = int_option("--modes-per-link", modes_per_link, 0, MAX_MODES)

        def with_modes(link):
            return replace(link, modes=min(n, 1) if link.mode_kind == "linear" else n)

        spec = validate_arm(replace(spec, links=tuple(map(with_modes, spec.links)),
                                    base=None if spec.base is None else with_modes(spec.base)))
    return build_model(spec, geometric_stiffening=stiffening, motor_model=motor_model)


def spatial_modes_per_link(text) -> tuple:
    """A spatial arm's ``--modes-per-link``: ``N`` -> ``(N, N, None)`` (N bending modes in each
    plane, each link's torsion modes kept) or ``N,M,T`` -> ``(N, M, T)`` (in-plane, out-of-plane,
    torsion), each 0..MAX_MODES."""
    items = str(text).split(",")
    if len(items) not in (1, 3):
        raise OptionError("--modes-per-link", repr(str(text)), "expected N (bending modes in each plane) "
                          "or N,M,T (in-plane, out-of-plane, torsion modes) for a spatial arm")
    counts = [int_option("--modes-per-link", item.strip(), 0, MAX_MODES) for item in items]
    return (counts[0], counts[0], None) if len(counts) == 1 else tuple(counts)


# ---------------------------------------------------------------------------------------------
# numbers, gains and angles from text (or from a run file's TOML values)
# ---------------------------------------------------------------------------------------------
def number(option: str, text, low: float = -math.inf, high: float = math.inf, open_low=False) -> float:
    """A finite number in [low, high] (or (low, high] with ``open_low``)."""
    expected = f"expected a number {'>' if open_low else '>='} {low:g}" if low > -math.inf else \
        "expected a finite number"
    if high < math.inf:
        expected += f" and <= {high:g}"
    if isinstance(text, bool):
        raise OptionError(option, text, expected)
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise OptionError(option, text, expected) from None
    if not math.isfinite(value) or value < low or (open_low and value == low) or value > high:
        raise OptionError(option, text, expected)
    return value


def gains(option: str, text, size: int) -> np.ndarray:
    """A gain list ``"20,10"`` (diagonal) or a single number for every entry."""
    import numpy as np   # deferred, as in the functions below: 'flexarm check' needs no NumPy

    items = str(text).split(",") if not isinstance(text, (list, tuple)) else list(text)
    values = [number(option, item, 0.0) for item in items]
    if len(values) == 1:
        values *= size
    if len(values) != size:
        raise OptionError(option, text, f"expected {size} gains (or one for all)")
    return np.diag(values)


def joint_coordinates(option: str, value, kinds) -> np.ndarray:
    """Joint coordinates from ``"0,90deg"``, ``"0.2m,30deg"`` or a run file's list (numbers, or
    strings with a unit: ``["0.2", "90deg"]``), one per joint of ``kinds`` (JOINT_KINDS).

    A revolute joint's angle follows :func:`flexarm.cli.text.parse_angles` (deg or rad, default
    rad; the angles among the items form one list for its unit rules); a prismatic joint's
    displacement is in metres, with an optional ``m`` suffix (an angle unit is refused)."""
    import numpy as np

    text = ",".join(map(str, value)) if isinstance(value, (list, tuple)) else str(value)
    items = text.split(",")
    if len(items) != len(kinds):
        raise OptionError(option, repr(text), f"expected {len(kinds)} joint coordinate"
                          f"{'s' if len(kinds) != 1 else ''} ({_units(kinds)}), got {len(items)}")
    revolute = [item for item, kind in zip(items, kinds) if kind == "revolute"]
    angle_values = iter(parse_angles(",".join(revolute), option) if revolute else [])
    return np.array([next(angle_values) if kind == "revolute" else _displacement(option, text, item)
                     for item, kind in zip(items, kinds)])


def _units(kinds) -> str:
    """'rad, m': the unit of each joint coordinate."""
    return ", ".join(JOINT_UNITS[kind] for kind in kinds)


def format_joint_coordinates(values, kinds) -> str:
    """'30.0 deg, 0.2 m': joint coordinates for people (angles in degrees, slides in metres)."""
    import numpy as np

    return ", ".join(f"{np.degrees(v):.1f} deg" if kind == "revolute" else f"{v:.4g} m"
                     for v, kind in zip(values, kinds))


def _displacement(option: str, text: str, item: str) -> float:
    """A prismatic joint's displacement in m: ``0.2`` or ``0.2m``."""
    raw = item.strip()
    number_text = raw[:-1] if raw.lower().endswith("m") else raw
    try:
        value = float(number_text)
    except ValueError:
        value = None
    if value is None or not math.isfinite(value) or abs(value) > THETA_MAX:
        raise OptionError(option, repr(text), f"{raw!r} is a prismatic joint's displacement; expected "
                                              f"a finite number of metres (optional m suffix), e.g. 0.2m")
    return value


# ---------------------------------------------------------------------------------------------
# the run file and where each value came from
# ---------------------------------------------------------------------------------------------
def read_run_file(path: str) -> dict:
    """The sections of a run file, checked for unknown sections and keys."""
    if not os.path.isfile(path):
        raise ArmFileError(path, None, "no such run file" if not os.path.exists(path)
                           else "expected a regular file")
    if os.path.getsize(path) > MAX_RUN_FILE_BYTES:
        raise ArmFileError(path, None, f"expected a run file of at most {MAX_RUN_FILE_BYTES} bytes")
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except (OSError, UnicodeDecodeError) as exc:
        raise ArmFileError(path, None, f"cannot read the run file ({exc.__class__.__name__})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ArmFileError(path, None, f"TOML syntax error: {exc}") from None
    for section, value in data.items():
        if section not in RUN_FILE_KEYS or not isinstance(value, dict):
            raise ArmFileError(path, section, f"expected one of the sections "
                                              f"{', '.join(f'[{s}]' for s in RUN_FILE_KEYS)}")
        for key in value:
            if key not in RUN_FILE_KEYS[section]:
                raise ArmFileError(path, f"{section}.{key}", "unknown key; expected one of "
                                   + ", ".join(sorted(RUN_FILE_KEYS[section])))
    return data


class Options:
    """Values from the command line (which wins) or the run file, with their origins.

    ``get(flag, section, key, default)`` returns the value and records where it came from;
    ``origin(flag)`` is then ``'--kp'`` or ``'run.toml: controller.kp'``."""

    def __init__(self, args, run: dict, run_path: str | None = None):
        self.args, self.run, self.run_path = args, run, run_path
        self._origins: dict[str, str] = {}
        self._overridden: set[str] = set()   # flags given on the command line and in the file

    DESTS = {"--from": "start", "--start": "start_state"}   # argparse destinations not named after the flag

    def get(self, flag: str, section: str | None = None, key: str | None = None, default=None):
        dest = self.DESTS.get(flag, flag.lstrip("-").replace("-", "_"))
        value = getattr(self.args, dest, None)
        if value is not None or section is None:
            self._origins[flag] = flag
            if value is not None and key in self.run.get(section or "", {}):
                self._overridden.add(flag)
            return value if value is not None else default
        if key in self.run.get(section, {}):
            self._origins[flag] = f"{self.run_path}: {section}.{key}"
            return self.run[section][key]
        self._origins[flag] = flag
        return default

    def origin(self, flag: str) -> str:
        return self._origins.get(flag, flag)

    def file_only(self) -> "Options":
        """These options with the run file's values where the command line overrode them, so
        that those are checked too: a mistake in the file is reported, not hidden."""
        cleared = {self.DESTS.get(flag, flag.lstrip("-").replace("-", "_")): None
                   for flag in self._overridden}
        return Options(argparse.Namespace(**{**vars(self.args), **cleared}), self.run, self.run_path)

    def renamed(self, error: OptionError) -> OptionError:
        """An error from the library or a parser, under the name the user wrote."""
        flag = flag_for(error.option)
        where = self.origin(flag)
        return error if where == error.option else error.renamed(where)


def check_output(option: str, path: str, suffixes=None) -> None:
    """Refuse an output path that cannot be written, or of the wrong kind, before any work."""
    from flexarm.files import check_writable

    check_writable(path, option, OUTPUT_SUFFIXES.get(option, ()) if suffixes is None else suffixes)


@contextmanager
def writing(option: str):
    """Report a library writer's failure (its parameter ``path``) under the output's flag."""
    try:
        yield
    except OptionError as error:
        raise (error.renamed(option) if error.option == "path" else error) from None


def two_link_arm(spec) -> None:
    """Refuse an arm that is not a two-link arm (the Morris & Madani studies)."""
    if spec.n_links != 2:
        raise OptionError("ARM", spec.source or spec.name, f"expected a two-link arm, got {spec.n_links} links")
