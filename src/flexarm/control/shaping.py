"""Input shaping: ZV, ZVD and EI impulse sequences, multi-mode shapers by convolution, shaped
joint references and shaped torque tables, with frequencies from the arm's own modes.

A shaper is an impulse sequence ``sum_i A_i delta(t - t_i)`` with ``sum A_i = 1``. Convolving a
command with it delays and superposes copies of the command; a lightly damped mode (natural
frequency ``w``, damping ratio ``zeta``) driven by the shaped command is left with the residual
vibration of the unshaped one times (Singhose's percentage vibration)::

    V(w, zeta) = exp(-zeta w t_N) | sum_i A_i exp((zeta w + j w_d) t_i) |,   w_d = w sqrt(1 - zeta^2).

Formulas (``K = exp(-zeta pi / sqrt(1 - zeta^2))``, damped period ``T_d = 2 pi / w_d``):

- ZV:  ``A = (1, K) / (1 + K)``,               ``t = (0, T_d/2)``;
- ZVD: ``A = (1, 2K, K^2) / (1 + K)^2``,       ``t = (0, T_d/2, T_d)``;
- EI (extra-insensitive, Singhose et al. 1994/1997): three impulses with ``V(w) = V_tol`` and
  ``dV/dw = 0`` at the design frequency and ``V = 0`` at one frequency below and one above it;
  undamped: ``A = ((1 + V_tol)/4, (1 - V_tol)/2, (1 + V_tol)/4)``, ``t = (0, T/2, T)``. For
  ``zeta > 0`` the six conditions are solved (Newton, scipy.optimize.fsolve) from Singhose's curve
  fit. Details and derivations: docs/control.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from flexarm.choices import SHAPER_KINDS
from flexarm.engine.dynamics import mass_matrix
from flexarm.errors import ModelError, OptionError
from flexarm.engine.model import Model, make_data
from flexarm.engine.spatial_model import SpatialModel
from flexarm.sim.trajectory import JointTrajectory
from flexarm.control.feedforward import _EDGE, FeedforwardTable, _span, reference_samples

__all__ = ["Shaper", "SHAPER_KINDS", "zv", "zvd", "ei", "shaper", "convolve", "multi_mode",
           "residual_vibration", "shape_trajectory", "shape_torque", "mode_frequencies", "arm_shaper"]

_MERGE = 1e-12


@dataclass(frozen=True)
class Shaper:
    """An impulse sequence: ``times`` (m,) s, non-decreasing, >= 0; ``amplitudes`` (m,) summing to 1.

    ``kind``, ``design_hz``, ``design_zeta`` record what it was designed for (one entry per mode
    for a multi-mode shaper). ``a * b`` (or :func:`convolve`) is the convolution.
    """

    times: np.ndarray
    amplitudes: np.ndarray
    kind: str = ""
    design_hz: tuple = field(default=())
    design_zeta: tuple = field(default=())

    def __post_init__(self):
        t = np.ascontiguousarray(self.times, dtype=float).reshape(-1)
        a = np.ascontiguousarray(self.amplitudes, dtype=float).reshape(-1)
        if t.size == 0 or t.size != a.size:
            raise OptionError("shaper", f"{t.size} times, {a.size} amplitudes",
                              "expected as many impulse times as amplitudes (at least one)")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
            raise OptionError("shaper", "non-finite entries", "expected finite times and amplitudes")
        if np.any(t < 0) or np.any(np.diff(t) < 0):
            raise OptionError("shaper", t.tolist(), "expected non-decreasing impulse times >= 0 s")
        if abs(a.sum() - 1.0) > 1e-9:
            raise OptionError("shaper", a.tolist(), f"expected amplitudes summing to 1 (sum = {a.sum():.12g})")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "amplitudes", a)

    @property
    def duration(self) -> float:
        """Time of the last impulse (the delay the shaper adds to a move), s."""
        return float(self.times[-1])

    def __len__(self) -> int:
        return int(self.times.size)

    def __mul__(self, other: "Shaper") -> "Shaper":
        return convolve(self, other)

    def residual(self, f_hz, zeta: float = 0.0):
        """:func:`residual_vibration` of this sequence at f_hz (scalar or array)."""
        return residual_vibration(self, f_hz, zeta)


def _check_mode(f_hz, zeta) -> tuple[float, float]:
    if not (np.isfinite(f_hz) and f_hz > 0):
        raise OptionError("frequency", f_hz, "expected a finite frequency > 0 Hz")
    if not (np.isfinite(zeta) and 0 <= zeta < 1):
        raise OptionError("zeta", zeta, "expected a damping ratio 0 <= zeta < 1")
    return float(f_hz), float(zeta)


def _k_factor(zeta: float) -> float:
    return float(np.exp(-zeta * np.pi / np.sqrt(1.0 - zeta * zeta)))


def _damped_period(f_hz: float, zeta: float) -> float:
    return 1.0 / (f_hz * np.sqrt(1.0 - zeta * zeta))


def zv(f_hz: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration shaper: ``A = (1, K)/(1 + K)``, ``t = (0, T_d/2)``."""
    f_hz, zeta = _check_mode(f_hz, zeta)
    K = _k_factor(zeta)
    Td = _damped_period(f_hz, zeta)
    return Shaper(np.array([0.0, 0.5 * Td]), np.array([1.0, K]) / (1.0 + K), "zv", (f_hz,), (zeta,))


def zvd(f_hz: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration-and-derivative shaper: ``A = (1, 2K, K^2)/(1 + K)^2``, ``t = (0, T_d/2, T_d)``."""
    f_hz, zeta = _check_mode(f_hz, zeta)
    K = _k_factor(zeta)
    Td = _damped_period(f_hz, zeta)
    return Shaper(np.array([0.0, 0.5 * Td, Td]), np.array([1.0, 2.0 * K, K * K]) / (1.0 + K) ** 2,
                  "zvd", (f_hz,), (zeta,))


def _residual_complex(times, amps, w, zeta):
    """``sum A_i exp((zeta w + j w_d) t_i)`` (unnormalised), broadcasting w."""
    c = zeta + 1j * np.sqrt(1.0 - zeta * zeta)
    return np.sum(amps * np.exp(np.multiply.outer(np.asarray(w) * c, times)), axis=-1)


def residual_vibration(shaper: Shaper, f_hz, zeta: float = 0.0):
    """Singhose's percentage residual vibration ``V`` (a fraction: 1 = no shaping, 0 = none left)
    of a mode at ``f_hz`` (scalar or array) with damping ratio ``zeta`` after the sequence."""
    f = np.asarray(f_hz, float)
    if not (np.isfinite(zeta) and 0 <= zeta < 1):
        raise OptionError("zeta", zeta, "expected a damping ratio 0 <= zeta < 1")
    w = 2.0 * np.pi * f
    R = _residual_complex(shaper.times, shaper.amplitudes, w, zeta)
    V = np.exp(-zeta * w * shaper.duration) * np.abs(R)
    return float(V) if V.ndim == 0 else V


@lru_cache(maxsize=64)
def _ei_unit(zeta: float, v_tol: float) -> tuple[tuple, tuple]:
    """EI shaper for w = 1 rad/s: ((t1, t2, t3), (A1, A2, A3)). Six conditions, six unknowns
    (A1, A3, t2, t3, w_lo, w_hi): R(w_lo) = R(w_hi) = 0 (complex), V(1) = V_tol, dV/dw(1) = 0."""
    V, z = v_tol, zeta
    s = np.sqrt(1.0 - z * z)
    Td = 2.0 * np.pi / s
    # Singhose, Seering & Singer (1997) curve fit as the starting point
    A1 = 0.24968 + 0.24961 * V + 0.80008 * z + 1.23328 * V * z + 0.49599 * z ** 2 + 3.17316 * V * z ** 2
    A3 = 0.25149 + 0.21474 * V - 0.83249 * z + 1.41498 * V * z + 0.85181 * z ** 2 - 4.90094 * V * z ** 2
    t2 = (0.49990 + 0.46159 * V * z + 4.26169 * V * z ** 2 + 1.75601 * V * z ** 3 + 8.57843 * V ** 2 * z
          - 108.644 * V ** 2 * z ** 2 + 336.989 * V ** 2 * z ** 3) * Td
    lo = np.arccos(-(1.0 - V) / (1.0 + V)) / np.pi
    c = z + 1j * s

    def parts(x):
        a1, a3, tt2, tt3 = x[:4]
        times = np.array([0.0, tt2, tt3])
        amps = np.array([a1, 1.0 - a1 - a3, a3])
        return times, amps

    def equations(x):
        times, amps = parts(x)
        w_lo, w_hi = x[4], x[5]
        r_lo = np.sum(amps * np.exp(w_lo * c * times))
        r_hi = np.sum(amps * np.exp(w_hi * c * times))
        r1 = np.sum(amps * np.exp(c * times))
        dr1 = np.sum(amps * c * times * np.exp(c * times))
        scale = np.exp(-z * times[-1])
        v1 = scale * abs(r1)
        dv2 = scale ** 2 * (-z * times[-1] * abs(r1) ** 2 + (np.conj(r1) * dr1).real)
        return [r_lo.real, r_lo.imag, r_hi.real, r_hi.imag, v1 - V, dv2]

    import scipy.optimize   # deferred: 0.3 s to import, and only damped EI shapers need it

    x0 = np.array([A1, A3, t2, Td, lo, 2.0 - lo])
    x, info, ok, msg = scipy.optimize.fsolve(equations, x0, xtol=1e-13, full_output=True)
    times, amps = parts(x)
    if ok != 1 or np.max(np.abs(equations(x))) > 1e-9 or np.any(amps <= 0) or not (0 < x[2] < x[3]):
        raise OptionError("ei", f"zeta = {zeta}, v_tol = {v_tol}",
                          f"the EI conditions have no three-impulse solution with positive amplitudes "
                          f"here ({msg.strip()}); expected a lighter damping or a smaller v_tol")
    return tuple(times.tolist()), tuple(amps.tolist())


def ei(f_hz: float, zeta: float = 0.0, v_tol: float = 0.05) -> Shaper:
    """Extra-insensitive shaper: residual vibration exactly ``v_tol`` (a fraction, e.g. 0.05 = 5 %)
    at the design frequency, a local maximum there, zero at one frequency on each side."""
    f_hz, zeta = _check_mode(f_hz, zeta)
    if not (np.isfinite(v_tol) and 0 < v_tol < 0.5):
        raise OptionError("v_tol", v_tol, "expected a tolerable residual vibration in (0, 0.5)")
    w = 2.0 * np.pi * f_hz
    if zeta == 0.0:
        times = np.array([0.0, 0.5, 1.0]) / f_hz
        amps = np.array([(1 + v_tol) / 4, (1 - v_tol) / 2, (1 + v_tol) / 4])
    else:
        t_unit, a_unit = _ei_unit(zeta, float(v_tol))
        times = np.array(t_unit) / w
        amps = np.array(a_unit)
    return Shaper(times, amps / amps.sum(), "ei", (f_hz,), (zeta,))


def shaper(kind: str, f_hz: float, zeta: float = 0.0, v_tol: float = 0.05) -> Shaper:
    """``zv``, ``zvd`` or ``ei`` by name."""
    if kind == "zv":
        return zv(f_hz, zeta)
    if kind == "zvd":
        return zvd(f_hz, zeta)
    if kind == "ei":
        return ei(f_hz, zeta, v_tol)
    raise OptionError("shaper", repr(kind), f"expected one of {', '.join(SHAPER_KINDS)}")


def convolve(*shapers: Shaper) -> Shaper:
    """The convolution of impulse sequences (all pairwise sums of times, products of amplitudes;
    coincident impulses merged): cancels every mode each factor cancels."""
    if not shapers:
        raise OptionError("convolve", "()", "expected at least one shaper")
    out = shapers[0]
    for other in shapers[1:]:
        t = np.add.outer(out.times, other.times).ravel()
        a = np.multiply.outer(out.amplitudes, other.amplitudes).ravel()
        order = np.argsort(t, kind="stable")
        t, a = t[order], a[order]
        tol = _MERGE * max(float(t[-1]), 1.0)
        keep_t, keep_a = [t[0]], [a[0]]
        for ti, ai in zip(t[1:], a[1:]):
            if ti - keep_t[-1] <= tol:
                keep_a[-1] += ai
            else:
                keep_t.append(ti)
                keep_a.append(ai)
        kinds = "*".join(k for k in (out.kind, other.kind) if k)
        out = Shaper(np.array(keep_t), np.array(keep_a), kinds, out.design_hz + other.design_hz,
                     out.design_zeta + other.design_zeta)
    return out


def multi_mode(frequencies_hz, zetas=None, kind: str = "zv", v_tol: float = 0.05) -> Shaper:
    """The convolution of one ``kind`` shaper per mode (frequencies in Hz, damping ratios)."""
    freqs = np.atleast_1d(np.asarray(frequencies_hz, float))
    zs = np.zeros_like(freqs) if zetas is None else np.broadcast_to(np.asarray(zetas, float), freqs.shape)
    return convolve(*(shaper(kind, f, z, v_tol) for f, z in zip(freqs, zs)))


# --------------------------------------------------------------------------------------------
# shaped commands
# --------------------------------------------------------------------------------------------
def _knots(trajectory: JointTrajectory) -> list[float]:
    """Times where the reference acceleration may jump (start, breakpoints)."""
    ks = [0.0, *trajectory.breakpoints]
    if trajectory.profile == "table" and trajectory.times is not None:
        ks.append(float(np.asarray(trajectory.times)[-1]))
    else:
        ks.append(float(trajectory.duration))
    return sorted(set(ks))


def shape_trajectory(trajectory: JointTrajectory, shaper: Shaper, dt: float = 1e-3) -> JointTrajectory:
    """The joint reference convolved with the impulse sequence, as a 'table' JointTrajectory.

    ``theta_s(t) = sum_i A_i theta_d(t - t_i)`` (``theta_d`` held at its start for t < 0), and the
    same sum for the rates and the accelerations, so the table's angle, rate and acceleration
    stay mutually consistent (exact at the samples: the cubic Hermite angle matches the exact
    rates; the acceleration is interpolated linearly, with sample pairs straddling every shifted
    acceleration jump). Sampled every ``dt`` up to the end of the move plus the shaper's duration.
    """
    if trajectory.profile == "spinup":
        raise OptionError("trajectory", "'spinup'", "expected a rest-to-rest reference (a spin-up never ends)")
    if not (np.isfinite(dt) and dt > 0):
        raise OptionError("dt", dt, "expected a sample step > 0 s")
    end = _span(trajectory) + shaper.duration
    count = max(2, int(np.ceil(end / dt - 1e-9)) + 1)
    grid = [np.linspace(0.0, end, count)]
    eps = _EDGE * max(end, 1.0)
    for ti in shaper.times:
        for k in _knots(trajectory):
            b = ti + k
            if 0.0 <= b <= end:
                grid.append(np.array([b - eps, b + eps]).clip(0.0, end))
    times = np.unique(np.concatenate(grid))
    n = trajectory.theta0.size
    values = np.zeros((times.size, n))
    rates = np.zeros((times.size, n))
    accels = np.zeros((times.size, n))
    for ti, ai in zip(shaper.times, shaper.amplitudes):
        th, rt, ac = reference_samples(trajectory, times - ti)
        values += ai * th
        rates += ai * rt
        accels += ai * ac
    return JointTrajectory("table", values[0].copy(), values[-1].copy(), float(end), times, values,
                           rates, accels)


def shape_torque(table: FeedforwardTable, shaper: Shaper) -> FeedforwardTable:
    """A torque table convolved with the impulse sequence: ``tau_s(t) = sum_i A_i tau(t - t_i)``
    (each copy held at its first and last rows outside the table, as the simulator interpolates).
    Exact for the piecewise-linear table (the result's knots are the union of the shifted
    knots). For the nonlinear arm prefer ``rigid_inverse_dynamics(shape_trajectory(...))``: the
    rigid dynamics is not linear in the reference, so the two differ by the Coriolis terms."""
    t0 = table.times
    times = np.unique(np.concatenate([t0 + ti for ti in shaper.times]))
    out = np.zeros((times.size, table.n_joints))
    for ti, ai in zip(shaper.times, shaper.amplitudes):
        for j in range(table.n_joints):
            out[:, j] += ai * np.interp(times - ti, t0, table.torques[:, j])
    return FeedforwardTable(times, out)


# --------------------------------------------------------------------------------------------
# the arm's own modes
# --------------------------------------------------------------------------------------------
def _own_modes(model: Model, theta, joints: str) -> tuple[np.ndarray, np.ndarray]:
    """Fallback when flexarm.linear is unavailable: undeformed operating point, no gravity
    stiffness; generalised eigenproblem of (K, M) (joints free) or of the elastic block (locked)."""
    n = model.n_links
    q = np.zeros(model.nq)
    q[:n] = theta
    M = mass_matrix(model, make_data(model), q)
    K, D = np.asarray(model.K), np.asarray(model.D)
    if joints == "locked":
        M, K, D = M[n:, n:], K[n:, n:], D[n:, n:]
    import scipy.linalg   # deferred: only this fallback needs it

    w2, V = scipy.linalg.eigh(K, M)
    if joints == "free":
        w2, V = w2[n:], V[:, n:]
    omega = np.sqrt(np.clip(w2, 0.0, None))
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.einsum("ia,ij,ja->a", V, D, V) / (2.0 * omega)
    return omega / (2.0 * np.pi), np.where(omega > 0, zeta, np.nan)


def mode_frequencies(model: Model, theta=None, joints: str = "free",
                     equilibrium: str = "undeformed") -> tuple[np.ndarray, np.ndarray]:
    """Vibration frequencies (Hz, ascending) and damping ratios of the arm at theta.

    ``joints='free'``: the unconstrained modes (Damaren eq. 5; the arm driven by torques with no
    joint feedback); ``'locked'``: the constrained modes (joints held, e.g. prescribed motion or
    stiff joint servos). From :func:`flexarm.linear.modes`.
    """
    if joints not in ("free", "locked"):
        raise OptionError("joints", repr(joints), "expected 'free' or 'locked'")
    if isinstance(model, SpatialModel):
        return _spatial_mode_frequencies(model, theta, joints, equilibrium)
    try:
        from flexarm.linear import modes
    except ImportError:  # pragma: no cover - linear.py is part of the package
        th = np.zeros(model.n_links) if theta is None else np.asarray(theta, float)
        return _own_modes(model, th, joints)
    res = modes(model, theta, joints=joints, equilibrium=equilibrium, n_points=2)
    return np.asarray(res.frequencies_hz), np.asarray(res.damping_ratios)


def _spatial_mode_frequencies(model: SpatialModel, theta, joints: str,
                              equilibrium: str) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mode_frequencies` of a spatial arm (:func:`flexarm.linear.spatial_modes.spatial_modal`),
    without the free modes that no joint moves (J_alpha inf: no joint torque excites them, so a
    shaped reference has nothing to cancel there)."""
    from flexarm.linear.spatial_modes import spatial_modal

    res = spatial_modal(model, theta, joints, equilibrium=equilibrium)
    excited = np.isfinite(res.j_alpha) if joints == "free" else np.ones(res.omega.size, bool)
    return np.asarray(res.frequencies_hz)[excited], np.asarray(res.damping_ratios)[excited]


def arm_shaper(model: Model, kind: str = "zv", trajectory: JointTrajectory | None = None,
               at="target", joints: str = "free", n_modes: int = 1, zeta: float | None = None,
               v_tol: float = 0.05, samples: int = 5, frequency_scale: float = 1.0) -> Shaper:
    """A shaper for the arm's first ``n_modes`` vibration modes (one factor per mode, convolved).

    at : 'target' (the reference's final angles), 'start', 'mean' (each mode's frequency and
        damping averaged over ``samples`` configurations along the reference, start to target),
        or joint angles (rad). The modes are configuration dependent; 'mean' suits long moves.
    joints : 'free' or 'locked' modes (see :func:`mode_frequencies`).
    zeta : damping ratio to design for (default: the modes' own, 0 where undamped).
    frequency_scale : multiply the design frequencies (to study a mis-estimated frequency).
    """
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise OptionError("n_modes", repr(n_modes), "expected an integer >= 1")
    if isinstance(at, str):
        if at not in ("target", "start", "mean"):
            raise OptionError("at", repr(at), "expected 'target', 'start', 'mean' or joint angles")
        if trajectory is None:
            raise OptionError("at", repr(at), "needs the trajectory (or pass joint angles)")
        from . import gain_configuration
        start = np.asarray(trajectory.theta0, float)
        target = gain_configuration(trajectory)
        if at == "target":
            thetas = [target]
        elif at == "start":
            thetas = [start]
        else:
            ts = np.linspace(0.0, _span(trajectory), max(2, int(samples)))
            thetas = list(reference_samples(trajectory, ts)[0])
    else:
        thetas = [np.asarray(at, float)]
    freqs, zetas = [], []
    for th in thetas:
        f, z = mode_frequencies(model, th, joints)
        if f.size < n_modes:
            raise ModelError(f"the arm has {f.size} vibration modes ({joints} joints); asked for {n_modes}")
        freqs.append(f[:n_modes])
        zetas.append(np.nan_to_num(z[:n_modes], nan=0.0))
    f = np.mean(freqs, axis=0) * float(frequency_scale)
    z = np.mean(zetas, axis=0) if zeta is None else np.full(n_modes, float(zeta))
    return multi_mode(f, z, kind, v_tol)
