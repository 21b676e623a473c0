"""Simulation results: the Result object, its HDF5 file (atomic, lossless) and CSV export."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields

import numpy as np

from flexarm.errors import FlexarmError

__all__ = ["Result", "save_result", "load_result", "export_csv", "energy_audit", "EnergyAudit",
           "DATASETS", "column_names"]

FORMAT = "flexarm-result"
FORMAT_VERSION = 1


@dataclass
class EnergyAudit:
    """Energy balance after Bascetta et al. (section 5, Table 3), for any run:

        e_E(t) = (dE(t) - W(t) + D(t)) / E_scale x 100 %

    dE = E(t) - E(0) is the change of mechanical energy (kinetic + elastic + gravitational),
    W the work of the joint torques, D the energy the modal damping has dissipated (zero in the
    paper's undamped runs). E_scale (``peak_energy``, J) is the largest energy exchanged during
    the run: the peak over t of |dE|, |W|, D and of the change of each part (kinetic, elastic,
    gravitational) since t = 0. In the paper's runs (horizontal, from rest) that is their
    E_peak, the peak of E; an arm falling freely (no torque, dE = 0 to round-off) is measured
    against the kinetic energy it gains, not against the round-off of dE. Changes, not absolute
    values, keep the measure independent of where the gravitational potential's zero lies.
    """

    error_percent: np.ndarray
    rms_percent: float
    max_percent: float
    peak_energy: float


def energy_audit(total_energy, work, dissipated, parts=()) -> EnergyAudit:
    """Energy-balance error series e_E (nt,) and its RMS (see :class:`EnergyAudit`).

    total_energy, work, dissipated : (nt,) J; parts : the energies (each (nt,) J) that make up
    ``total_energy`` (kinetic, elastic, gravitational), whose changes also set the scale. A run
    in which no energy moves at all is measured against 1 J."""
    total, work, dissipated = (np.asarray(a, float) for a in (total_energy, work, dissipated))
    change = total - total[0]
    swings = [change, work, dissipated] + [np.asarray(p, float) - p[0] for p in parts]
    peak = max(float(np.max(np.abs(swing))) for swing in swings)
    if not np.isfinite(peak) or peak == 0.0:
        peak = 1.0
    error = 100.0 * (change - work + dissipated) / peak
    return EnergyAudit(error, float(np.sqrt(np.mean(error ** 2))), float(np.max(np.abs(error))),
                       peak)


@dataclass
class Result:
    """A simulated run. Arrays are indexed by time first.

    t : (nt,) s; q, v : (nt, nq) coordinates and rates (order in ``q_names``); tau : (nt, n)
    joint torques N m; work : (nt,) J done by the joint torques since t = 0 (and on a moving
    base by the ground, docs/dynamics.md section 13); dissipated : (nt,) J
    taken by damping; kinetic, elastic, gravitational : (nt,) J; tip_xy, tip_rigid_xy :
    (nt, n, 2) m deflected and rigid world positions of every link tip (the last is the end
    effector; (nt, n, 3), x y z, on a spatial arm);
    root_strain : (nt, n) bending strain at each link root (0 for links without a section);
    root_curvature : (nt, n) bending curvature w''(0) at each link root (1/m); status : how the run ended; meta :
    JSON-able description: ``arm_file`` (the arm's TOML text), ``options`` (every option of
    the run: trajectory, controller with its gains, integrator, initial state), ``run_options``
    (the command line's choices, when run by ``flexarm simulate``), ``flexarm_version``,
    ``date`` (UTC), timing (``steps``, ``wall_s``, ``jit_s``).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    work: np.ndarray
    dissipated: np.ndarray
    kinetic: np.ndarray
    elastic: np.ndarray
    gravitational: np.ndarray
    tip_xy: np.ndarray
    tip_rigid_xy: np.ndarray
    root_strain: np.ndarray
    root_curvature: np.ndarray
    q_names: list = field(default_factory=list)
    status: str = "ok"
    meta: dict = field(default_factory=dict)

    @property
    def n_links(self) -> int:
        return self.tau.shape[1]

    def __repr__(self) -> str:
        """One line: the arm, how the run ended, its span and size (the arrays stay out of it)."""
        span = f"t = {self.t[0]:g} .. {self.t[-1]:g} s" if self.t.size else "no rows"
        return (f"Result(arm={self.meta.get('arm', '')!r}, status={self.status!r}, {span}, "
                f"{self.t.size} rows, q: {len(self.q_names)} coordinates)")

    @property
    def theta(self) -> np.ndarray:
        """(nt, n) joint angles."""
        return self.q[:, : self.n_links]

    @property
    def theta_rate(self) -> np.ndarray:
        return self.v[:, : self.n_links]

    @property
    def modal(self) -> np.ndarray:
        """(nt, nq - n) elastic coordinates."""
        return self.q[:, self.n_links:]

    @property
    def total_energy(self) -> np.ndarray:
        return self.kinetic + self.elastic + self.gravitational

    @property
    def tip_deflection(self) -> np.ndarray:
        """(nt, n) distance between each deflected link tip and its rigid-kinematics position."""
        return np.linalg.norm(self.tip_xy - self.tip_rigid_xy, axis=2)

    @property
    def end_effector_xy(self) -> np.ndarray:
        return self.tip_xy[:, -1, :]

    def audit(self) -> EnergyAudit:
        return energy_audit(self.total_energy, self.work, self.dissipated,
                            (self.kinetic, self.elastic, self.gravitational))


_ARRAYS = [f.name for f in fields(Result) if f.name not in ("q_names", "status", "meta")]

# units and description of every array of a Result (the HDF5 datasets carry them as attributes);
# modal coordinates are in m: the shapes are dimensionless, normalised to (1/l) int phi^2 dx = 1
DATASETS = {
    "t": ("s", "output times"),
    "q": ("rad, m", "generalised coordinates (columns): joint angles (rad), then each link's "
                    "modal coordinates (m)"),
    "v": ("rad/s, m/s", "generalised rates (columns): joint rates, then modal rates"),
    "tau": ("N m", "joint torques (columns), as the controller applied them"),
    "work": ("J", "work done by the joint torques since t = 0"),
    "dissipated": ("J", "energy taken by the modal damping since t = 0"),
    "kinetic": ("J", "kinetic energy"),
    "elastic": ("J", "elastic (strain) energy 1/2 q^T K q"),
    "gravitational": ("J", "gravitational potential energy"),
    "tip_xy": ("m", "deflected position (x, y) of every link's tip, (time, link, xy); x, y, z "
                    "on a spatial arm"),
    "tip_rigid_xy": ("m", "rigid-kinematics position (x, y) of every link's tip, (time, link, "
                          "xy); x, y, z on a spatial arm"),
    "root_strain": ("1", "bending strain at each link's root (0 without a section)"),
    "root_curvature": ("1/m", "bending curvature w''(0) at each link's root"),
}


def column_names(result: Result) -> dict:
    """The names of the columns of q, v and tau, shared by the HDF5 file, the CSV export and the
    state-space export (``theta1``, ``q1.1``, ``theta1_dot``, ``q1.1_dot``, ``tau1``)."""
    names = list(result.q_names)
    return {"q": names, "v": [f"{name}_dot" for name in names],
            "tau": [f"tau{j + 1}" for j in range(result.n_links)]}


def save_result(result: Result, path: str) -> None:
    """Write ``result`` to an HDF5 file atomically (temporary file in the same folder, then rename).

    The file describes itself: every dataset has ``units`` and ``description`` attributes (and
    ``columns`` for q, v, tau); the file's attributes hold the status, ``meta`` as JSON (the run's
    options, the arm file's text, the flexarm version and date of the run) and the arm file's
    text, version and date also as plain attributes."""
    import h5py

    columns = column_names(result)

    def write(tmp):
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["description"] = "a flexarm simulation run (flexarm.sim.results.load_result)"
            f.attrs["q_names"] = json.dumps(list(result.q_names))
            f.attrs["status"] = result.status
            f.attrs["meta"] = json.dumps(result.meta)
            for key in ("arm_file", "flexarm_version", "date"):
                if key in result.meta:
                    f.attrs[key] = str(result.meta[key])
            for name in _ARRAYS:
                dataset = f.create_dataset(name, data=np.asarray(getattr(result, name)))
                dataset.attrs["units"], dataset.attrs["description"] = DATASETS[name]
                if name in columns:
                    dataset.attrs["columns"] = json.dumps(columns[name])

    _atomic_write(path, write, (".h5", ".hdf5"))


def load_result(path: str) -> Result:
    """Read a file written by ``save_result``: the arrays bit for bit, the status and ``meta``
    (options, arm file, version, date) as saved. A file that is not one, or is damaged, raises
    FlexarmError naming it."""
    import h5py

    try:
        f = h5py.File(path, "r")
    except (OSError, TypeError, ValueError) as exc:
        raise FlexarmError(f"{path}: cannot open as a flexarm result file ({exc})") from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise FlexarmError(f"{path}: attribute format = {f.attrs.get('format')!r}: expected "
                               f"{FORMAT!r}")
        try:
            arrays = {name: f[name][()] for name in _ARRAYS}
            return Result(**arrays, q_names=json.loads(f.attrs["q_names"]),
                          status=str(f.attrs["status"]), meta=json.loads(f.attrs["meta"]))
        except (KeyError, ValueError, TypeError, OSError) as exc:   # JSONDecodeError: ValueError
            raise FlexarmError(f"{path}: damaged flexarm result file ({exc.__class__.__name__}: "
                               f"{exc}): expected a file written by save_result") from None


def export_csv(result: Result, path: str) -> None:
    """One row per output time: t, q, v, tau, energies, work, dissipated, end-effector x and y
    (and z on a spatial arm) (atomic). A first comment line gives every column's unit; the names are those of the HDF5
    file's ``columns`` and of the state-space export (``theta1_dot``, ``x_ee``)."""
    columns = column_names(result)
    n = result.n_links
    tip = ["x_ee", "y_ee", "z_ee"][: result.tip_xy.shape[2]]   # z on a spatial arm
    names = (["t"] + columns["q"] + columns["v"] + columns["tau"]
             + ["kinetic", "elastic", "gravitational", "work", "dissipated"] + tip)
    units = (["s"] + ["rad"] * n + ["m"] * (len(columns["q"]) - n) + ["rad/s"] * n
             + ["m/s"] * (len(columns["q"]) - n) + ["N m"] * n + ["J"] * 5 + ["m"] * len(tip))
    table = np.column_stack([result.t, result.q, result.v, result.tau, result.kinetic,
                             result.elastic, result.gravitational, result.work, result.dissipated,
                             result.end_effector_xy])
    header = ("# units: " + ", ".join(f"{name} [{unit}]" for name, unit in zip(names, units))
              + "\n" + ",".join(names))

    def write(tmp):
        np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.17g")

    _atomic_write(path, write, (".csv",))


def _atomic_write(path: str, write, suffixes: tuple[str, ...]) -> None:
    """:func:`flexarm.files.atomic_write` of parameter ``path`` (imported when a file is
    written: its tempfile costs a run that writes none a few milliseconds)."""
    from flexarm.files import atomic_write

    atomic_write(path, write, "path", suffixes)
