"""Damaren's transfer matrix (eq. 10-12), its positive realness and mu threshold, and Bode
data / plots of a :class:`~flexarm.linear.LinearModel` or a :class:`DamarenTransfer`."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from flexarm.engine.dynamics import mass_matrix
from flexarm.errors import ModelError, OptionError
from flexarm.engine.model import Model
from flexarm.linear._common import _data, _eig, _finite_mu, _has_gravity
from flexarm.linear.endpoint import task_jacobians
from flexarm.linear.state_space import operating_point


# ============================================================================================
# Transfer matrix (eq. 10-12) and positive realness
# ============================================================================================
@dataclass(frozen=True, eq=False)
class DamarenTransfer:
    """Damaren's ``G(s)`` from ``u = J_theta^-T tau`` to the mu-tip rate ``y = J_theta theta' +
    mu J_e q_e'`` about ``(theta, 0)``, undamped, gravity-free (eq. 10-12)::

        G(s) = R0 / s + sum_a s / (s^2 + omega_a^2) c_a b_a^T,
        R0 = J_theta M_thth^-1 J_theta^T,  b_a = J_theta theta_a,  c_a = b_a + mu J_e q_ea.

    Attributes
    ----------
    mu : float; theta_rad : (n,); R0 : (r, r); omega : (m,) rad/s; b, c : (m, r);
    residues : (m, r, r) ``c_a b_a^T``; M, K, J_theta, J_e: the pieces (for :meth:`direct`);
    input_names, output_names : tuple of str.
    """

    mu: float
    theta_rad: np.ndarray
    R0: np.ndarray
    omega: np.ndarray
    b: np.ndarray
    c: np.ndarray
    residues: np.ndarray
    M: np.ndarray
    K: np.ndarray
    J_theta: np.ndarray
    J_e: np.ndarray
    input_names: tuple = ()
    output_names: tuple = ()
    gravity_ignored: bool = False

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def __call__(self, s) -> np.ndarray:
        """G(s) by the modal sum (eq. 11): (r, r) or (len(s), r, r)."""
        s_arr = np.atleast_1d(np.asarray(s, dtype=complex))
        G = self.R0[None] / s_arr[:, None, None]
        if self.omega.size:
            f = s_arr[:, None] / (s_arr[:, None] ** 2 + self.omega[None] ** 2)     # (ns, m)
            G = G + np.einsum("sa,aij->sij", f, self.residues)
        return G[0] if np.ndim(s) == 0 else G

    transfer = __call__

    def direct(self, s) -> np.ndarray:
        """G(s) = s C (s^2 M + K)^-1 B with B = [J_theta^T; 0], C = [J_theta, mu J_e] (eq. 4)."""
        s_arr = np.atleast_1d(np.asarray(s, dtype=complex))
        Bq = np.vstack([self.J_theta.T, np.zeros((self.J_e.shape[1], self.J_theta.shape[0]))])
        C = np.hstack([self.J_theta, self.mu * self.J_e])
        Z = s_arr[:, None, None] ** 2 * self.M + self.K
        X = np.linalg.solve(Z, np.broadcast_to(Bq.astype(complex), (s_arr.size,) + Bq.shape))
        G = s_arr[:, None, None] * (C[None] @ X)
        return G[0] if np.ndim(s) == 0 else G


def transfer_matrix(model: Model, theta=None, mu: float = 1.0, data=None,
                    angle: bool | None = None) -> DamarenTransfer:
    """Damaren's transfer matrix (eq. 10-12) at ``(theta, q_e = 0)``, rigid modes included.

    Input ``u = J_theta^-T tau`` (task-space force), output the mu-tip rate (eq. 3); J_theta is
    the square task Jacobian of :func:`task_jacobians`. Gravity (if the arm has any) and damping
    are left out, as in Damaren's eq. 1 and 4; use :func:`linearize` for those.
    """
    mu = _finite_mu(mu)
    data = _data(model, data)
    q = operating_point(model, theta, "undeformed", data)
    n = model.n_links
    M = mass_matrix(model, data, q)
    K = np.asarray(model.K).copy()
    Jt, Je = task_jacobians(model, q, angle)
    names = {1: ["n"], 2: ["x", "y"], 3: ["x", "y", "phi"]}[Jt.shape[0]]
    return damaren_transfer(q[:n], M, K, Jt, Je, mu, names, _has_gravity(model))


def damaren_transfer(theta: np.ndarray, M: np.ndarray, K: np.ndarray, Jt: np.ndarray, Je: np.ndarray,
                     mu: float, task_names, gravity_ignored: bool) -> DamarenTransfer:
    """Eq. 10-12 from the pieces at ``(theta, q_e = 0)``: M, K (nq, nq), the square J_theta (r, n)
    and J_e (r, nq - n), for any engine; ``task_names`` (r,) label the task coordinates."""
    if Jt.shape[0] != Jt.shape[1] or abs(np.linalg.det(Jt)) < 1e-12 * max(1.0, np.abs(Jt).max()) ** Jt.shape[0]:
        raise ModelError("transfer_matrix: J_theta is not square and invertible at this configuration "
                         "(Damaren's u = J_theta^-T tau needs it; avoid theta2 = 0 or pi)")
    n = theta.size
    w, V = _eig(K, M)
    Vv = V[:, n:]
    omega = np.sqrt(np.clip(w[n:], 0.0, None))
    b = (Jt @ Vv[:n]).T
    c = (Jt @ Vv[:n] + mu * (Je @ Vv[n:])).T
    R0 = Jt @ np.linalg.solve(M[:n, :n], Jt.T)
    return DamarenTransfer(mu=mu, theta_rad=np.array(theta, dtype=float), R0=0.5 * (R0 + R0.T), omega=omega,
                           b=b, c=c, residues=np.einsum("ai,aj->aij", c, b), M=M, K=K, J_theta=Jt, J_e=Je,
                           input_names=tuple(f"u_{s}" for s in task_names),
                           output_names=tuple(f"{s}_mu_dot" for s in task_names),
                           gravity_ignored=gravity_ignored)


@dataclass(frozen=True, eq=False)
class PositiveRealResult:
    """Positive-realness test of a :class:`DamarenTransfer`.

    coefficient_margin : (m,) ``lambda_min(sym(c_a b_a^T)) / |b_a|^2`` (>= 0 for every mode is
    the coefficient condition ``c_a b_a^T >= 0`` of eq. 11; a rank-one ``c b^T`` passes only if
    ``c = k b``, k >= 0); rigid_margin : lambda_min(R0) / lambda_max(R0); coefficient_ok : bool;
    omega : (nw,) sweep (rad/s) along ``s = sigma + j omega``; min_eig : (nw,)
    ``lambda_min(G(s) + G(s)^H)``; relative_min_eig : ``min_eig / (2 |G(s)|_2)`` (in [-1, 1]);
    sweep_ok : bool; ok : both; sigma : the real part used; tol : the relative tolerance.
    """

    mu: float
    coefficient_margin: np.ndarray
    rigid_margin: float
    coefficient_ok: bool
    omega: np.ndarray
    min_eig: np.ndarray
    relative_min_eig: np.ndarray
    sweep_ok: bool
    sigma: float
    tol: float

    @property
    def ok(self) -> bool:
        return bool(self.coefficient_ok and self.sweep_ok)


def positive_real(tf: DamarenTransfer, omega=None, sigma: float | None = None, tol: float = 1e-9,
                  points: int = 2000) -> PositiveRealResult:
    """Positive-realness test of Damaren's G(s): the coefficient condition of eq. 11 and a sweep
    of ``lambda_min(G(s) + G(s)^H)`` along ``s = sigma + j omega`` (sigma > 0, small).

    G is lossless (undamped), so on the imaginary axis ``G + G^H`` vanishes but for the
    skew parts of the residues; the sweep runs slightly inside the right half-plane, where
    the definition (``G + G^H >= 0`` for Re s > 0) applies and a negative residue shows up as a
    large negative eigenvalue near its resonance. Default sigma: 1e-3 x the lowest vibration
    frequency (rad/s); default grid: ``points`` log-spaced from omega_1/100 to 100 omega_max plus
    every omega_a and omega_a (1 +- sigma/omega_a).
    """
    margin = _coefficient_margins(tf.b, tf.c - tf.b, np.array([1.0]))[0]
    ev0 = np.linalg.eigvalsh(tf.R0)
    rigid_margin = float(ev0[0] / max(abs(ev0[-1]), 1e-300))
    coefficient_ok = bool(np.all(margin >= -tol) and rigid_margin >= -tol)
    w_lo = float(tf.omega[0]) if tf.omega.size else 1.0
    w_hi = float(tf.omega[-1]) if tf.omega.size else 1.0
    sigma = 1e-3 * w_lo if sigma is None else float(sigma)
    if not sigma > 0:
        raise OptionError("sigma", repr(sigma), "expected a small positive real part (rad/s)")
    if omega is None:
        extra = np.concatenate([tf.omega, tf.omega + sigma, tf.omega - sigma])
        omega = np.unique(np.concatenate([np.geomspace(w_lo / 100, 100 * w_hi, points), extra[extra > 0]]))
    omega = np.asarray(omega, dtype=float)
    G = tf(sigma + 1j * omega)
    H = G + np.conj(np.swapaxes(G, 1, 2))
    min_eig = np.linalg.eigvalsh(H)[:, 0]
    rel = 0.5 * min_eig / np.maximum(np.linalg.norm(G, ord=2, axis=(1, 2)), 1e-300)
    return PositiveRealResult(mu=tf.mu, coefficient_margin=margin, rigid_margin=rigid_margin,
                              coefficient_ok=coefficient_ok, omega=omega, min_eig=min_eig,
                              relative_min_eig=rel, sweep_ok=bool(np.all(rel >= -tol)), sigma=sigma, tol=tol)


def _coefficient_margins(b: np.ndarray, e: np.ndarray, mus: np.ndarray) -> np.ndarray:
    """``lambda_min(sym((b_a + mu e_a) b_a^T)) / |b_a|^2`` for each mu (rows) and mode (columns)."""
    bb = np.einsum("ai,ai->a", b, b)
    c = b[None] + mus[:, None, None] * e[None]                      # (k, m, r)
    R = np.einsum("kai,aj->kaij", c, b)
    ev = np.linalg.eigvalsh(0.5 * (R + np.swapaxes(R, -1, -2)))[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(bb[None] > 0, ev / bb[None], 0.0)


def mu_threshold(model: Model, theta=None, data=None, tol: float = 1e-9, mu_max: float = 10.0,
                 angle: bool | None = None) -> float:
    """The smallest mu > 0 at which eq. 11's coefficient condition ``c_a b_a^T >= 0`` first fails
    (to the relative tolerance ``tol`` of :func:`positive_real`), searched on ``[0, mu_max]``.

    With ``b_a = J_theta theta_a``, ``e_a = J_e q_ea`` and ``c_a = b_a + mu e_a``: if every
    ``e_a = k_a b_a`` (a node at the end effector gives ``k_a = -1``, the single-link SISO case is
    always of this form) the condition holds exactly while ``1 + mu k_a >= 0``, so the threshold is
    ``min(-1 / k_a)`` (1 for Lemma 2's arm, as the paper states for ``rho_a = 0``). A component of
    e_a normal to b_a makes ``sym(c_a b_a^T)`` indefinite for every mu > 0, by ``-O(mu^2 J_a^2)``:
    the threshold then depends on ``tol`` and tends to 1 as J_alpha -> 0 (Theorem 1).
    Returns ``inf`` when the condition holds on the whole interval.
    """
    tf = transfer_matrix(model, theta, 0.0, data, angle)
    n = tf.J_theta.shape[1]
    _, V = _eig(tf.K, tf.M)
    Vv = V[:, n:]
    b = (tf.J_theta @ Vv[:n]).T
    e = (tf.J_e @ Vv[n:]).T
    if b.shape[0] == 0:
        return np.inf

    def ok(mus):
        return np.all(_coefficient_margins(b, e, np.atleast_1d(mus)) >= -tol, axis=1)

    grid = np.linspace(0.0, float(mu_max), 4001)
    good = ok(grid)
    if good.all():
        return np.inf
    k = int(np.argmin(good))
    if k == 0:
        return 0.0
    lo, hi = grid[k - 1], grid[k]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if ok(mid)[0]:
            lo = mid
        else:
            hi = mid
    return float(lo)


# ============================================================================================
# Bode
# ============================================================================================
@dataclass(frozen=True, eq=False)
class BodeData:
    """Frequency response: omega (nw,) rad/s, frequency_hz, response (nw, ny, nu) complex,
    magnitude_db, phase_deg (unwrapped along omega), input_names, output_names."""

    omega: np.ndarray
    frequency_hz: np.ndarray
    response: np.ndarray
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    input_names: tuple
    output_names: tuple


def bode(system, omega=None, points: int = 1000) -> BodeData:
    """Bode data of a :class:`LinearModel` or a :class:`DamarenTransfer` at ``s = j omega``.

    Default grid: ``points`` log-spaced from a tenth of the lowest to ten times the highest
    non-zero natural frequency.
    """
    if omega is None:
        if isinstance(system, DamarenTransfer):
            wn = system.omega[system.omega > 0]
        else:
            ev = np.abs(system.poles())
            wn = ev[ev > 1e-9 * max(1.0, ev.max(initial=0.0))]
        lo, hi = (float(wn.min()), float(wn.max())) if wn.size else (1.0, 1.0)
        omega = np.geomspace(lo / 10, hi * 10, points)
    omega = np.asarray(omega, dtype=float)
    G = system.transfer(1j * omega)
    with np.errstate(divide="ignore"):
        mag = 20 * np.log10(np.abs(G))
    phase = np.degrees(np.unwrap(np.angle(G), axis=0))
    return BodeData(omega=omega, frequency_hz=omega / (2 * np.pi), response=G, magnitude_db=mag,
                    phase_deg=phase, input_names=tuple(system.input_names),
                    output_names=tuple(system.output_names))


def plot_bode(data: BodeData, path=None, pairs=None, title: str = "", fig=None):
    """Magnitude and phase of the chosen (output, input) index pairs (default: all, at most 6),
    drawn into ``fig`` (a new 8 x 6 in figure if None), written atomically to ``path`` if given.
    Returns the Figure."""
    from flexarm.sim.plot import _pyplot, save_figure

    ny, nu = data.response.shape[1:]
    if pairs is None:
        pairs = [(i, j) for i in range(ny) for j in range(nu)][:6]
    if fig is None:
        fig = _pyplot().figure(figsize=(8, 6))
    ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    for i, j in pairs:
        label = f"{data.output_names[i]} / {data.input_names[j]}"
        ax_m.semilogx(data.frequency_hz, data.magnitude_db[:, i, j], label=label)
        ax_p.semilogx(data.frequency_hz, data.phase_deg[:, i, j], label=label)
    ax_m.set_ylabel("magnitude [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    for ax in (ax_m, ax_p):
        ax.grid(alpha=0.3, which="both")
    ax_m.legend(fontsize=7)
    fig.suptitle(title or "frequency response")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, os.fspath(path), option="path")
    return fig
