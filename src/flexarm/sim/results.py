"""Simulation results: the Result object, its HDF5 file (atomic, lossless) and CSV export."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields

import numpy as np

from flexarm.files import atomic_write
from flexarm.errors import FlexarmError

__all__ = ["Result", "save_result", "load_result", "export_csv", "energy_audit", "EnergyAudit"]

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
    joint torques N m; work : (nt,) J done by the joint torques since t = 0; dissipated : (nt,) J
    taken by damping; kinetic, elastic, gravitational : (nt,) J; tip_xy, tip_rigid_xy :
    (nt, n, 2) m deflected and rigid positions of every link tip (the last is the end effector);
    root_strain : (nt, n) bending strain at each link root (0 for links without a section);
    root_curvature : (nt, n) bending curvature w''(0) at each link root (1/m); status : how the run ended; meta :
    JSON-able description (arm file text, options, timing).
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


def save_result(result: Result, path: str) -> None:
    """Write ``result`` to an HDF5 file atomically (temporary file in the same folder, then rename)."""
    import h5py

    def write(tmp):
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["q_names"] = json.dumps(list(result.q_names))
            f.attrs["status"] = result.status
            f.attrs["meta"] = json.dumps(result.meta)
            for name in _ARRAYS:
                f.create_dataset(name, data=np.asarray(getattr(result, name)))

    atomic_write(path, write, "path", (".h5", ".hdf5"))


def load_result(path: str) -> Result:
    """Read a file written by ``save_result``; the arrays come back bit for bit."""
    import h5py

    try:
        f = h5py.File(path, "r")
    except (OSError, FileNotFoundError) as exc:
        raise FlexarmError(f"{path}: cannot open as a flexarm result file ({exc})") from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise FlexarmError(f"{path}: attribute format = {f.attrs.get('format')!r}: expected "
                               f"{FORMAT!r}")
        arrays = {name: f[name][()] for name in _ARRAYS}
        return Result(**arrays, q_names=json.loads(f.attrs["q_names"]),
                      status=str(f.attrs["status"]), meta=json.loads(f.attrs["meta"]))


def export_csv(result: Result, path: str) -> None:
    """One row per output time: t, q, v, tau, energies, work, end-effector x and y (atomic)."""
    n = result.n_links
    columns = (["t"] + list(result.q_names) + [f"d{name}" for name in result.q_names]
               + [f"tau{j + 1}" for j in range(n)]
               + ["kinetic", "elastic", "gravitational", "work", "dissipated", "ee_x", "ee_y"])
    table = np.column_stack([result.t, result.q, result.v, result.tau, result.kinetic,
                             result.elastic, result.gravitational, result.work, result.dissipated,
                             result.end_effector_xy])

    def write(tmp):
        np.savetxt(tmp, table, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")

    atomic_write(path, write, "path", (".csv",))
