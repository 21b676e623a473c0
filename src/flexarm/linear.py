"""Linearisation, modes, Damaren's endpoint-node measure, transfer matrix and passivity (issue #5).

Everything here is built on the public engine (:mod:`flexarm.model`, :mod:`flexarm.dynamics`,
:mod:`flexarm.kinematics`); equations and paper numbers are in docs/linear.md.

About an operating point ``q_bar = (theta_bar, q_e_bar)``, ``v = 0`` (``q_e_bar = 0``, or the static
equilibrium under gravity at fixed joint angles), the equation of motion
``M(q) a + c(q, v) + K q + D v - Q_g(q) = [tau; 0]`` linearises to::

    M dq'' + D dq' + K_t dq = B_q du,     K_t = K + dg/dq,  g = -Q_g,   B_q = [I_n; 0]

(``c`` is quadratic in ``v``, so it leaves no first-order term at ``v = 0``). With the state
``x = (dq, dv)`` the first-order form is ``x' = A x + B u``, ``y = C x + D u``::

    A = [[0, I], [-M^-1 K_t, -M^-1 D]],   B = [[0], [M^-1 B_q]].

Public API
----------
- :func:`linearize` -> :class:`LinearModel` (A, B, C, D with state/input/output names, M, K_t, D);
- :func:`static_equilibrium`, :func:`stiffness_matrix`, :func:`damping_matrix`;
- :func:`modes` -> :class:`ModalResult` (unconstrained / constrained modes, physical shapes, J_alpha),
  :func:`plot_mode_shapes` (Damaren Fig. 6);
- :func:`endpoint_node_measure` (Damaren eq. 33), :func:`lemma1_residual` (Lemma 1),
  :func:`jalpha_sweep` (Damaren Figs. 2-5, vectorised), :func:`damaren_arm`;
- :func:`transfer_matrix` -> :class:`DamarenTransfer` (eq. 10-12), :func:`positive_real`,
  :func:`mu_threshold`;
- :func:`bode`, :func:`plot_bode`; :func:`to_control`, :func:`save_npz`, :func:`load_npz`,
  :func:`save_mat`.
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
import scipy.linalg
from numba import njit

from .dynamics import gravity_forces, mass_matrix, rnea
from .errors import FlexarmError, ModelError, OptionError
from .kinematics import end_effector_jacobians, link_frames, point_jacobian, point_position
from .model import Model, build_model, make_data
from .rnea import mass_matrix_kernel
from .spec import ArmSpec, Link, Motor, TipBody

__all__ = [
    "OUTPUTS",
    "MissingDependencyError",
    "LinearModel",
    "ModalResult",
    "DamarenTransfer",
    "PositiveRealResult",
    "BodeData",
    "JAlphaSweep",
    "operating_point",
    "static_equilibrium",
    "stiffness_matrix",
    "damping_matrix",
    "linearize",
    "modes",
    "plot_mode_shapes",
    "task_jacobians",
    "endpoint_node_measure",
    "lemma1_residual",
    "damaren_arm",
    "jalpha_sweep",
    "transfer_matrix",
    "positive_real",
    "mu_threshold",
    "bode",
    "plot_bode",
    "to_control",
    "save_npz",
    "load_npz",
    "save_mat",
]

OUTPUTS = ("theta", "theta_dot", "q", "v", "end_effector", "end_effector_dot", "end_effector_angle",
           "mu_tip", "mu_tip_rate", "tip_deflection", "root_strain")
"""Output groups of :func:`linearize` (all are deviations from the operating point):

- ``theta`` / ``theta_dot``: joint angles / rates (n);
- ``q`` / ``v``: every coordinate / rate (nq);
- ``end_effector`` / ``end_effector_dot``: tip of the last link, position / velocity (x, y);
- ``end_effector_angle``: absolute tangent angle of the last link's tip;
- ``mu_tip`` / ``mu_tip_rate``: Damaren's mu-tip ``J_theta dtheta + mu J_e dq_e`` (eq. 3) / its rate;
- ``tip_deflection``: ``w_i(l_i)`` of every link (n);
- ``root_strain``: extreme-fibre bending strain ``y_max w_i''(0)`` of every link (n; needs a section).
"""

_ALIASES = {"ee": "end_effector", "ee_dot": "end_effector_dot", "ee_angle": "end_effector_angle",
            "joint_angles": "theta", "joint_rates": "theta_dot", "tip_deflections": "tip_deflection",
            "root_strains": "root_strain", "mu_rate": "mu_tip_rate"}
EQUILIBRIA = ("undeformed", "gravity")
JOINTS = ("free", "locked")
SWEEP_PARAMETERS = ("mass_ratio", "tip_inertia_ratio", "rotor_inertia_ratio")


class MissingDependencyError(FlexarmError, ImportError):
    """An optional package (python-control) is needed for this call but is not installed."""


# ============================================================================================
# Small helpers
# ============================================================================================
def _theta(model: Model, theta) -> np.ndarray:
    n = model.n_links
    if theta is None:
        init = model.spec.initial_theta
        return np.zeros(n) if init is None else np.asarray(init, dtype=float).copy()
    try:
        arr = np.atleast_1d(np.asarray(theta, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise ModelError(f"theta: expected {n} joint angles (rad), got {type(theta).__name__}") from None
    if arr.size != n:
        raise ModelError(f"theta: expected {n} joint angles (rad), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        k = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ModelError(f"theta[{k}] (theta{k + 1}) = {arr[k]!r}: expected a finite angle (rad)")
    return arr


def _choice(option: str, value, choices) -> str:
    if not isinstance(value, str) or value not in choices:
        raise OptionError(option, repr(value), "expected one of: " + ", ".join(repr(c) for c in choices))
    return value


def _data(model: Model, data):
    return make_data(model) if data is None else data


def _finite_mu(mu) -> float:
    """mu as a float (OptionError when it is not a finite number)."""
    try:
        value = float(mu)
    except (TypeError, ValueError):
        raise OptionError("mu", repr(mu), "expected a finite number") from None
    if not np.isfinite(value):
        raise OptionError("mu", repr(mu), "expected a finite number")
    return value


def _has_gravity(model: Model) -> bool:
    return bool(np.any(np.asarray(model.gravity) != 0.0))


def _coordinate_scale(model: Model) -> np.ndarray:
    """A length-like scale per coordinate (1 rad for the joints, the link length for q_e in m)."""
    scale = np.ones(model.nq)
    for i in range(model.n_links):
        scale[model.elastic_slice(i)] = float(model.spec.links[i].length)
    return scale


def _atomic(path, suffix: str, write) -> None:
    """Write a file through ``write(tmp_path)`` into a temporary file, then ``os.replace``."""
    name = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(name))
    if not os.path.isdir(folder):
        raise OptionError("path", name, f"expected a file in an existing folder ({folder} is not)")
    fd, tmp = tempfile.mkstemp(prefix=".flexarm-", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        write(tmp)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)      # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, name)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


# ============================================================================================
# Operating point, stiffness, damping
# ============================================================================================
def stiffness_matrix(model: Model, q, data=None, step: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """Tangent stiffness at rest: ``K_t = d(rnea(q, 0, 0, gravity=True))/dq = K + dg/dq``.

    ``K`` is the engine's elastic stiffness (``model.K``); the gravity part ``dg/dq`` (``g`` =
    :func:`flexarm.dynamics.gravity_forces`) is taken by a fourth-order central difference with
    step ``step`` x (1 rad for joints, the link length for elastic coordinates) and symmetrised
    (it is the Hessian of the gravitational potential). Without gravity it is exactly zero.

    Returns
    -------
    (K_t, K_g) : ndarray (nq, nq) each
    """
    data = _data(model, data)
    q = np.asarray(q, dtype=float)
    nq = model.nq
    Kg = np.zeros((nq, nq))
    if _has_gravity(model):
        h = step * _coordinate_scale(model)
        for j in range(nq):
            e = np.zeros(nq)
            e[j] = h[j]
            f = [gravity_forces(model, data, q + k * e) for k in (2, 1, -1, -2)]
            Kg[:, j] = (-f[0] + 8.0 * f[1] - 8.0 * f[2] + f[3]) / (12.0 * h[j])
        Kg = 0.5 * (Kg + Kg.T)
    return np.asarray(model.K) + Kg, Kg


def damping_matrix(model: Model, q=None, data=None, check: bool = False) -> np.ndarray:
    """Viscous damping of the linearised model at ``v = 0``: the engine's modal damping ``model.D``.

    The velocity terms of the equation of motion are ``c(q, v) + D v`` with ``c`` quadratic in v,
    so ``d/dv`` at ``v = 0`` is exactly ``D``. ``check=True`` recomputes it by central differences
    of :func:`flexarm.dynamics.rnea` in v (step 1: exact for a quadratic) at ``q`` and raises
    ModelError if the two disagree (a safeguard should the engine grow other velocity terms).
    """
    D = np.asarray(model.D).copy()
    if check:
        data = _data(model, data)
        q = np.zeros(model.nq) if q is None else np.asarray(q, dtype=float)
        z = np.zeros(model.nq)
        Dfd = np.empty_like(D)
        for j in range(model.nq):
            e = np.zeros(model.nq)
            e[j] = 1.0
            Dfd[:, j] = 0.5 * (rnea(model, data, q, e, z) - rnea(model, data, q, -e, z))
        scale = max(1.0, float(np.abs(D).max(initial=0.0)))
        if np.abs(Dfd - D).max(initial=0.0) > 1e-8 * scale:
            raise ModelError("damping matrix: d(rnea)/dv at v = 0 differs from model.D")
    return D


def static_equilibrium(model: Model, theta=None, data=None, tol: float = 1e-12,
                       max_iter: int = 50) -> np.ndarray:
    """The static deflection under gravity at fixed joint angles: q_e with
    ``rnea(q, 0, 0, gravity=True)[n:] = 0`` (Newton with a tangent stiffness and step halving).

    Returns the full q (nq,). Without gravity (or without elastic coordinates) q_e = 0.

    Raises
    ------
    ModelError
        No convergence (the links buckle or are too soft for gravity).
    """
    data = _data(model, data)
    th = _theta(model, theta)
    n, nq = model.n_links, model.nq
    q = np.zeros(nq)
    q[:n] = th
    if nq == n or not _has_gravity(model):
        return q
    z = np.zeros(nq)

    def residual(qq):
        return rnea(model, data, qq, z, z)[n:]

    r = residual(q)
    scale = max(float(np.abs(gravity_forces(model, data, q)[n:]).max()), 1e-300)
    for _ in range(max_iter):
        if np.abs(r).max() <= tol * scale:
            return q
        Kt, _ = stiffness_matrix(model, q, data)
        try:
            dq = -np.linalg.solve(Kt[n:, n:], r)
        except np.linalg.LinAlgError:
            raise ModelError("static equilibrium: singular elastic stiffness (a link without "
                             "bending stiffness?)") from None
        step = 1.0
        while True:
            trial = q.copy()
            trial[n:] += step * dq
            r_trial = residual(trial)
            if np.abs(r_trial).max() < np.abs(r).max() or step < 1e-6:
                break
            step *= 0.5
        q, r = trial, r_trial
    if np.abs(r).max() <= 1e3 * tol * scale:
        return q
    raise ModelError(f"static equilibrium under gravity did not converge in {max_iter} Newton steps "
                     f"(residual {np.abs(r).max():.3g} N): the links may be too soft for gravity")


def operating_point(model: Model, theta=None, equilibrium: str = "undeformed", data=None) -> np.ndarray:
    """``q_bar``: ``(theta, 0)`` for ``'undeformed'``, ``(theta, q_e*)`` for ``'gravity'``."""
    _choice("equilibrium", equilibrium, EQUILIBRIA)
    th = _theta(model, theta)
    if equilibrium == "gravity":
        return static_equilibrium(model, th, data)
    q = np.zeros(model.nq)
    q[: model.n_links] = th
    return q


# ============================================================================================
# Output matrices
# ============================================================================================
def _output_rows(model: Model, q: np.ndarray, name: str, mu: float, y_max) -> tuple:
    """(C_q, C_v, names, y_bar) of one output group at q."""
    n, nq = model.n_links, model.nq
    Z = lambda r: np.zeros((r, nq))  # noqa: E731
    if name == "theta":
        C = np.eye(n, nq)
        return C, Z(n), [f"theta{i + 1}" for i in range(n)], q[:n].copy()
    if name == "theta_dot":
        return Z(n), np.eye(n, nq), [f"theta{i + 1}_dot" for i in range(n)], np.zeros(n)
    if name == "q":
        return np.eye(nq), Z(nq), list(model.q_names), q.copy()
    if name == "v":
        return Z(nq), np.eye(nq), [f"{s}_dot" for s in model.q_names], np.zeros(nq)
    if name in ("end_effector", "end_effector_dot", "mu_tip", "mu_tip_rate", "end_effector_angle"):
        Jt, Je = end_effector_jacobians(model, q, angle=True)
        J = np.hstack([Jt, Je])
        if name == "end_effector_angle":
            fr = link_frames(model, q)
            return J[2:3], Z(1), ["phi_ee"], np.array([fr.tip_angles[-1]])
        if name.startswith("mu_tip"):
            J = np.hstack([Jt, mu * Je])
        J = J[:2]
        pos = link_frames(model, q).tips[-1]
        if name.endswith("_dot") or name.endswith("_rate"):
            labels = ["x_ee_dot", "y_ee_dot"] if name == "end_effector_dot" else ["x_mu_dot", "y_mu_dot"]
            return Z(2), J, labels, np.zeros(2)
        labels = ["x_ee", "y_ee"] if name == "end_effector" else ["x_mu", "y_mu"]
        if name == "mu_tip":
            rigid = link_frames(model, q, deflected=False).tips[-1]
            pos = rigid + mu * (pos - rigid)
        return J, Z(2), labels, pos.copy()
    if name in ("tip_deflection", "root_strain"):
        C = np.zeros((n, nq))
        if name == "root_strain":
            from .kinematics import section_y_max

            ym = section_y_max(model) if y_max is None else np.broadcast_to(
                np.asarray(y_max, dtype=float), (n,)).copy()
        for i in range(n):
            sl = model.elastic_slice(i)
            if sl.stop == sl.start:
                continue
            basis = model.bases[i]
            if name == "tip_deflection":
                C[i, sl] = model.integrals[i].phi_tip
            else:
                if not (np.isfinite(ym[i]) and ym[i] >= 0):
                    raise ModelError(f"link {i + 1}: root strain needs y_max: the link has no section; "
                                     "pass y_max= (m) or give the link a section")
                C[i, sl] = ym[i] * basis.shapes([0.0], 2)[:, 0]
        label = "w_tip" if name == "tip_deflection" else "strain"
        return C, Z(n), [f"{label}{i + 1}" for i in range(n)], C @ q
    raise OptionError("outputs", repr(name), "expected some of: " + ", ".join(OUTPUTS))


# ============================================================================================
# The linear model
# ============================================================================================
@dataclass(frozen=True, eq=False)
class LinearModel:
    """First-order linear model ``x' = A x + B u``, ``y = C x + D u`` about an operating point.

    Attributes
    ----------
    A, B, C, D : ndarray
        (2 nq, 2 nq), (2 nq, n), (ny, 2 nq), (ny, n).
    state_names, input_names, output_names : tuple of str
        States ``q_names`` then ``<name>_dot``; inputs ``tau1..taun`` (joint torque deviations,
        N m); outputs as listed in :data:`OUTPUTS`.
    M, K, damping : ndarray (nq, nq)
        Mass matrix at q_bar, tangent stiffness (elastic + gravity), damping.
    K_gravity : ndarray (nq, nq)
        The gravity part of K (zero without gravity).
    input_matrix : ndarray (nq, n)
        ``B_q = [I_n; 0]``.
    C_q, C_v : ndarray (ny, nq)
        The output map split into its position and rate parts (``C = [C_q, C_v]``).
    q_bar, theta_rad, tau_bar, y_bar : ndarray
        Operating point; its joint angles; the joint torques holding it (gravity); the outputs
        there (the model's outputs are deviations from y_bar).
    residual : ndarray (nq - n,)
        Elastic rows of ``rnea(q_bar, 0, 0)``: zero at an equilibrium; non-zero for
        ``equilibrium='undeformed'`` under gravity (q_e = 0 is then not at rest).
    equilibrium, outputs, mu : str, tuple, float
        How it was built.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple
    input_names: tuple
    output_names: tuple
    M: np.ndarray
    K: np.ndarray
    damping: np.ndarray
    K_gravity: np.ndarray
    input_matrix: np.ndarray
    C_q: np.ndarray
    C_v: np.ndarray
    q_bar: np.ndarray
    theta_rad: np.ndarray
    tau_bar: np.ndarray
    y_bar: np.ndarray
    residual: np.ndarray
    equilibrium: str = "undeformed"
    outputs: tuple = ()
    mu: float = 1.0
    q_names: tuple = ()

    @property
    def nq(self) -> int:
        return self.M.shape[0]

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def poles(self) -> np.ndarray:
        """Eigenvalues of A (rad/s), sorted by imaginary part then real part."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.lexsort((ev.real, ev.imag))]

    def transfer(self, s) -> np.ndarray:
        """``G(s) = (C_q + s C_v)(s^2 M + s D + K)^-1 B_q + D`` (ny, nu), or (len(s), ny, nu)
        for an array of s (second-order form: no inversion of A, fine at rigid-body poles' s != 0)."""
        s_arr = np.atleast_1d(np.asarray(s, dtype=complex))
        Z = (s_arr[:, None, None] ** 2 * self.M + s_arr[:, None, None] * self.damping + self.K)
        rhs = np.broadcast_to(self.input_matrix.astype(complex), Z.shape[:1] + self.input_matrix.shape)
        X = np.linalg.solve(Z, rhs)
        G = (self.C_q[None] + s_arr[:, None, None] * self.C_v[None]) @ X + self.D[None]
        return G[0] if np.ndim(s) == 0 else G

    def response(self, t, x0=None, u=None) -> tuple[np.ndarray, np.ndarray]:
        """Exact response to an initial state and a constant input (step) by the matrix exponential.

        Parameters
        ----------
        t : array_like (nt,)
            Times (s) from 0.
        x0 : array_like (2 nq,), optional
            Initial state deviation (default 0).
        u : array_like (n,), optional
            Constant input (joint-torque deviation) from t = 0 (default 0).

        Returns
        -------
        (x, y) : ndarray (nt, 2 nq), (nt, ny)
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        nx, nu = self.B.shape
        x0 = np.zeros(nx) if x0 is None else np.asarray(x0, dtype=float).reshape(nx)
        u = np.zeros(nu) if u is None else np.asarray(u, dtype=float).reshape(nu)
        aug = np.zeros((nx + nu, nx + nu))
        aug[:nx, :nx] = self.A
        aug[:nx, nx:] = self.B
        z0 = np.concatenate([x0, u])
        x = np.array([(scipy.linalg.expm(aug * tk) @ z0)[:nx] for tk in t])
        y = x @ self.C.T + u @ self.D.T
        return x, y

    def to_control(self):
        """python-control ``StateSpace`` (see :func:`to_control`)."""
        return to_control(self)

    def save_npz(self, path) -> None:
        save_npz(self, path)

    def save_mat(self, path) -> None:
        save_mat(self, path)


def linearize(model: Model, theta=None, equilibrium: str = "undeformed",
              outputs: Sequence[str] = ("theta", "theta_dot"), mu: float = 1.0, y_max=None,
              data=None) -> LinearModel:
    """Linearise the arm about ``(theta, q_e_bar)``, ``v = 0``.

    Parameters
    ----------
    model : Model
    theta : array_like (n,), optional
        Joint angles (rad); default ``spec.initial_theta`` or zeros.
    equilibrium : {'undeformed', 'gravity'}
        ``q_e_bar = 0``, or the static deflection under gravity (:func:`static_equilibrium`).
    outputs : sequence of str
        Output groups from :data:`OUTPUTS` (aliases: 'ee', 'ee_dot', 'mu_rate', ...), in order.
    mu : float
        Damaren's mu for the 'mu_tip' / 'mu_tip_rate' outputs.
    y_max : float or array_like, optional
        Extreme-fibre distance for 'root_strain' (default from each link's section).

    Returns
    -------
    LinearModel
    """
    _choice("equilibrium", equilibrium, EQUILIBRIA)
    if isinstance(outputs, str):
        outputs = (outputs,)
    outs = tuple(_ALIASES.get(o, o) for o in outputs)
    for o in outs:
        _choice("outputs", o, OUTPUTS)
    mu = _finite_mu(mu)
    data = _data(model, data)
    q = operating_point(model, theta, equilibrium, data)
    n, nq = model.n_links, model.nq
    M = mass_matrix(model, data, q)
    Kt, Kg = stiffness_matrix(model, q, data)
    Dm = damping_matrix(model, q, data)
    Bq = np.eye(nq, n)
    try:
        cho = scipy.linalg.cho_factor(M)
    except np.linalg.LinAlgError:
        raise ModelError("linearize: " + _SINGULAR_M) from None
    MiK = scipy.linalg.cho_solve(cho, Kt)
    MiD = scipy.linalg.cho_solve(cho, Dm)
    MiB = scipy.linalg.cho_solve(cho, Bq)
    A = np.block([[np.zeros((nq, nq)), np.eye(nq)], [-MiK, -MiD]])
    B = np.vstack([np.zeros((nq, n)), MiB])
    rows = [_output_rows(model, q, o, mu, y_max) for o in outs]
    Cq = np.vstack([r[0] for r in rows]) if rows else np.zeros((0, nq))
    Cv = np.vstack([r[1] for r in rows]) if rows else np.zeros((0, nq))
    names = tuple(s for r in rows for s in r[2])
    ybar = np.concatenate([r[3] for r in rows]) if rows else np.zeros(0)
    z = np.zeros(nq)
    static = rnea(model, data, q, z, z)
    return LinearModel(
        A=A, B=B, C=np.hstack([Cq, Cv]), D=np.zeros((len(names), n)),
        state_names=tuple(model.q_names) + tuple(f"{s}_dot" for s in model.q_names),
        input_names=tuple(f"tau{i + 1}" for i in range(n)), output_names=names,
        M=M, K=Kt, damping=Dm, K_gravity=Kg, input_matrix=Bq, C_q=Cq, C_v=Cv,
        q_bar=q, theta_rad=q[:n].copy(), tau_bar=static[:n].copy(), y_bar=ybar,
        residual=static[n:].copy(), equilibrium=equilibrium, outputs=outs, mu=mu,
        q_names=tuple(model.q_names))


# ============================================================================================
# Modes
# ============================================================================================
@dataclass(frozen=True, eq=False)
class ModalResult:
    """Unconstrained (joints free, Damaren eq. 5-7) or constrained (joints locked) modes.

    Attributes
    ----------
    joints, equilibrium : str
        'free' | 'locked'; 'undeformed' | 'gravity'.
    theta_rad, q_bar : ndarray
        Operating point.
    frequencies_hz, omega : ndarray (m,)
        Vibration modes only, ascending (Hz, rad/s).
    damping_ratios : ndarray (m,)
        ``zeta_a = q_a^T D q_a / (2 omega_a)`` (M-normalised q_a; exact for classical damping).
    vectors : ndarray (nq, m)
        Mode vectors ``q_a = (theta_a, q_ea)``, M-orthonormal (eq. 6); for locked joints the joint
        rows are zero. Sign: largest-magnitude entry positive.
    rigid_frequencies_hz, rigid_vectors : ndarray (r,), (nq, r)
        The n lowest modes of the free problem (zero frequency without gravity; pendulum-like
        modes under gravity); empty for locked joints.
    x : ndarray (n_links, p)
        Stations along each link (m) where the shapes are sampled.
    points : ndarray (n_links, p, 2)
        World positions of the stations at the operating point.
    shapes : ndarray (m, n_links, p, 2)
        World displacement of each station per unit modal amplitude (mode shape in physical space;
        plot ``points + s * shapes[a]``).
    j_alpha : ndarray (m,)
        Damaren's endpoint-node measure (eq. 33) of each mode (nan for locked joints).
    q_names : tuple of str
    """

    joints: str
    equilibrium: str
    theta_rad: np.ndarray
    q_bar: np.ndarray
    frequencies_hz: np.ndarray
    omega: np.ndarray
    damping_ratios: np.ndarray
    vectors: np.ndarray
    rigid_frequencies_hz: np.ndarray
    rigid_vectors: np.ndarray
    x: np.ndarray
    points: np.ndarray
    shapes: np.ndarray
    j_alpha: np.ndarray
    q_names: tuple = ()
    name: str = ""

    @property
    def n_modes(self) -> int:
        return int(self.frequencies_hz.size)

    def to_dict(self) -> dict:
        """JSON-ready summary (lists of floats; shapes included as nested lists)."""
        return {
            "name": self.name, "joints": self.joints, "equilibrium": self.equilibrium,
            "theta_rad": self.theta_rad.tolist(), "theta_deg": np.degrees(self.theta_rad).tolist(),
            "frequencies_hz": self.frequencies_hz.tolist(), "damping_ratios": self.damping_ratios.tolist(),
            "rigid_frequencies_hz": self.rigid_frequencies_hz.tolist(),
            "j_alpha": [None if not np.isfinite(v) else float(v) for v in self.j_alpha],
            "q_names": list(self.q_names), "vectors": self.vectors.T.tolist(),
            "x": self.x.tolist(), "points": self.points.tolist(), "shapes": self.shapes.tolist(),
        }


_SINGULAR_M = ("the mass matrix is not positive definite at this configuration: with mode_kind 'linear' "
               "(phi = x) and no rotor inertia a joint angle and its root spring move the same body "
               "(Damaren's Lemma 2 is the limit J_r -> 0+: give the motors a small rotor_inertia); "
               "otherwise look for a massless link or free end")


def _sign_fix(V: np.ndarray) -> np.ndarray:
    if V.size == 0:
        return V
    idx = np.argmax(np.abs(V), axis=0)
    s = np.sign(V[idx, np.arange(V.shape[1])])
    s[s == 0] = 1.0
    return V * s


def _eig(K: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Generalised symmetric eigenproblem, eigenvalues ascending, M-orthonormal vectors."""
    if K.shape[0] == 0:
        return np.zeros(0), np.zeros((0, 0))
    try:
        w, V = scipy.linalg.eigh(0.5 * (K + K.T), 0.5 * (M + M.T))
    except np.linalg.LinAlgError:
        raise ModelError(_SINGULAR_M) from None
    return w, V


def task_jacobians(model: Model, q, angle: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Damaren's task-space Jacobians ``(J_theta, J_e)`` at q (eq. 16-19), square when possible.

    Two links: end-effector (x, y). Three links: (x, y, phi) (Damaren's three-link extension).
    One link: the tip displacement normal to the link (a scalar: the SISO case). ``angle`` forces
    the angle row on (True) or off (False) for n >= 2.
    """
    n = model.n_links
    Jt, Je = end_effector_jacobians(model, q, angle=True)
    if n == 1:
        phi = link_frames(model, q).angles[0]
        e = np.array([-np.sin(phi), np.cos(phi), 0.0])
        return (e @ Jt).reshape(1, 1), (e @ Je).reshape(1, -1)
    use_angle = (n >= 3) if angle is None else bool(angle)
    rows = 3 if use_angle else 2
    return Jt[:rows].copy(), Je[:rows].copy()


def _jalpha(Jt: np.ndarray, Je: np.ndarray, V: np.ndarray, n: int) -> np.ndarray:
    """``|J_theta theta_a + J_e q_ea| / |J_theta theta_a|`` for the columns of V (eq. 33)."""
    b = Jt @ V[:n]
    rho = b + Je @ V[n:]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.linalg.norm(rho, axis=0) / np.linalg.norm(b, axis=0)


def modes(model: Model, theta=None, joints: str = "free", equilibrium: str = "undeformed",
          n_points: int = 41, data=None, angle: bool | None = None) -> ModalResult:
    """Unconstrained (``joints='free'``) or constrained (``'locked'``) vibration modes at theta.

    Free joints solve Damaren eq. 5, ``(K_t - omega^2 M) q_a = 0`` over all coordinates: the
    n lowest are the rigid modes (zero frequency without gravity), the rest are returned as the
    vibration modes. Locked joints solve the elastic block ``(K_t,ee - omega^2 M_ee) q_e = 0``
    (the rotors then turn with their stators: the complete motor model keeps their inertia in
    M_ee). ``K_t`` includes the gravity stiffness at the operating point (see :func:`linearize`).

    Parameters
    ----------
    n_points : int
        Stations per link for the physical mode shapes (>= 2).
    angle : bool, optional
        Passed to :func:`task_jacobians` for J_alpha.

    Returns
    -------
    ModalResult
    """
    _choice("joints", joints, JOINTS)
    _choice("equilibrium", equilibrium, EQUILIBRIA)
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 2:
        raise OptionError("n_points", repr(n_points), "expected an integer >= 2")
    data = _data(model, data)
    q = operating_point(model, theta, equilibrium, data)
    n, nq = model.n_links, model.nq
    M = mass_matrix(model, data, q)
    Kt, _ = stiffness_matrix(model, q, data)
    Dm = np.asarray(model.D)
    if joints == "free":
        w, V = _eig(Kt, M)
        V = _sign_fix(V)
        r = n
        rigid_w, rigid_V = w[:r], V[:, :r]
        w, V = w[r:], V[:, r:]
    else:
        we, Ve = _eig(Kt[n:, n:], M[n:, n:])
        V = np.zeros((nq, we.size))
        V[n:] = Ve
        V = _sign_fix(V)
        w = we
        rigid_w, rigid_V = np.zeros(0), np.zeros((nq, 0))
    if np.any(w < -1e-9 * max(1.0, float(np.abs(w).max(initial=0.0)))):
        raise ModelError("modes: negative stiffness at this operating point (unstable equilibrium "
                         "under gravity?): " + ", ".join(f"{v:.3g}" for v in w[w < 0][:3]))
    omega = np.sqrt(np.clip(w, 0.0, None))
    if _has_gravity(model):      # pendulum-like; negative = unstable (sign carries it)
        rigid_omega = np.sign(rigid_w) * np.sqrt(np.abs(rigid_w))
    else:                        # K has zero joint rows and columns: exactly zero (eq. 5-7)
        rigid_omega = np.zeros_like(rigid_w)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.einsum("ia,ij,ja->a", V, Dm, V) / (2.0 * omega)
    zeta = np.where(omega > 0, zeta, np.nan)
    if joints == "free" and V.shape[1]:
        Jt, Je = task_jacobians(model, q, angle)
        ja = _jalpha(Jt, Je, V, n)
    else:
        ja = np.full(V.shape[1], np.nan)
    xs = np.stack([np.linspace(0.0, float(link.length), n_points) for link in model.spec.links])
    pts = np.stack([point_position(model, q, i, xs[i]) for i in range(n)])
    shapes = np.zeros((V.shape[1], n, n_points, 2))
    for i in range(n):
        Jp = point_jacobian(model, q, i, xs[i])              # (p, 2, nq)
        shapes[:, i] = np.einsum("pkq,qa->apk", Jp, V)
    return ModalResult(
        joints=joints, equilibrium=equilibrium, theta_rad=q[:n].copy(), q_bar=q,
        frequencies_hz=omega / (2 * np.pi), omega=omega, damping_ratios=zeta, vectors=V,
        rigid_frequencies_hz=rigid_omega / (2 * np.pi), rigid_vectors=rigid_V, x=xs, points=pts,
        shapes=shapes, j_alpha=ja, q_names=tuple(model.q_names), name=model.spec.name)


def plot_mode_shapes(result: ModalResult, path, count: int | None = None, scale: float | None = None,
                     title: str = "") -> None:
    """Damaren Fig. 6: each mode's deformed arm over the undeformed one (Agg; written atomically).

    ``count``: modes to draw (default all, at most 12); ``scale``: displacement magnification
    (default: the largest displacement drawn as 15 % of the arm's reach).
    """
    from .plot import _pyplot, save_figure

    plt = _pyplot()
    m = result.n_modes if count is None else min(int(count), result.n_modes)
    m = min(m, 12)
    if m == 0:
        raise ModelError("plot_mode_shapes: the result has no vibration modes (rigid links?)")
    cols = min(m, 4 if m > 4 else m)
    rows = int(np.ceil(m / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.2 * rows), squeeze=False)
    pts = result.points
    reach = float(np.max(np.linalg.norm(pts.reshape(-1, 2), axis=1))) or 1.0
    for a in range(rows * cols):
        ax = axes[a // cols, a % cols]
        if a >= m:
            ax.axis("off")
            continue
        disp = result.shapes[a]
        s = scale if scale is not None else 0.15 * reach / max(float(np.abs(disp).max()), 1e-300)
        for i in range(pts.shape[0]):
            ax.plot(pts[i, :, 0], pts[i, :, 1], color="0.7", lw=1.5, ls="--")
            d = pts[i] + s * disp[i]
            ax.plot(d[:, 0], d[:, 1], lw=2, color=f"C{i}")
            ax.plot(d[-1, 0], d[-1, 1], "o", color="k", ms=4)
        ax.plot(0, 0, "ks", ms=5)
        ja = result.j_alpha[a]
        label = f"mode {a + 1}: {result.frequencies_hz[a]:.2f} Hz"
        if np.isfinite(ja):
            label += f"\nJ = {ja:.3g}"
        ax.set_title(label, fontsize=9)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    fig.suptitle(title or f"{'unconstrained' if result.joints == 'free' else 'constrained'} mode shapes, "
                 f"theta = {np.round(np.degrees(result.theta_rad), 1).tolist()} deg", fontsize=10)
    fig.tight_layout()
    save_figure(fig, os.fspath(path), option="path")


# ============================================================================================
# J_alpha (eq. 33) and Lemma 1
# ============================================================================================
def endpoint_node_measure(model: Model, theta=None, data=None, angle: bool | None = None) -> np.ndarray:
    """Damaren's ``J_alpha = |J_theta theta_a + J_e q_ea| / |J_theta theta_a|`` (eq. 33) of every
    unconstrained vibration mode at ``(theta, q_e = 0)``, ascending frequency."""
    data = _data(model, data)
    q = operating_point(model, theta, "undeformed", data)
    n = model.n_links
    M = mass_matrix(model, data, q)
    w, V = _eig(np.asarray(model.K), M)
    Jt, Je = task_jacobians(model, q, angle)
    return _jalpha(Jt, Je, V[:, n:], n)


def lemma1_residual(model: Model, theta=None, data=None, normalized: bool = False,
                    angle: bool | None = None) -> np.ndarray:
    """Lemma 1's ``M_thth J_theta^-1 J_e - M_thetae`` (n, N_e) at ``(theta, 0)``: zero iff every
    unconstrained mode has a node at the end effector. ``normalized``: divided by ``|M_thetae|_F``.

    Needs a square J_theta (two links: (x, y); three: (x, y, phi); one: the normal tip motion).
    """
    data = _data(model, data)
    q = operating_point(model, theta, "undeformed", data)
    n = model.n_links
    M = mass_matrix(model, data, q)
    Jt, Je = task_jacobians(model, q, angle)
    if Jt.shape[0] != Jt.shape[1]:
        raise ModelError(f"lemma1_residual: J_theta is {Jt.shape[0]}x{Jt.shape[1]}, not square")
    try:
        R = M[:n, :n] @ np.linalg.solve(Jt, Je) - M[:n, n:]
    except np.linalg.LinAlgError:
        raise ModelError("lemma1_residual: J_theta is singular at this configuration "
                         "(fully extended or folded arm)") from None
    if normalized:
        R = R / max(float(np.linalg.norm(M[:n, n:])), 1e-300)
    return R


# ============================================================================================
# Fast sweeps (Damaren Figs. 2-5)
# ============================================================================================
def damaren_arm(mass_ratio: float = 10.0, tip_inertia_ratio: float = 0.0, rotor_inertia_ratio: float = 0.0,
                modes: int = 2, mode_kind: str = "clamped-free", length: float = 0.5,
                link_mass: float = 0.1, EI: float = 1.0, theta2: float = np.pi / 2) -> ArmSpec:
    """Damaren's §5 two-link arm: identical links (l = 0.5 m, m_l = 0.1 kg, EI = 1 N m^2),
    tip masses ``m_t = mass_ratio m_l``, tip inertias ``J_t = tip_inertia_ratio m_t l^2`` and rotor
    inertias ``J_r = rotor_inertia_ratio m_t l^2`` (gear ratio 1) on both links; theta = (0, theta2)."""
    mt = float(mass_ratio) * link_mass
    link = Link(length=length, EI=EI, mass=link_mass, modes=int(modes), mode_kind=mode_kind,
                tip=TipBody(mass=mt, inertia=float(tip_inertia_ratio) * mt * length**2),
                motor=Motor(rotor_inertia=float(rotor_inertia_ratio) * mt * length**2, gear_ratio=1.0))
    return ArmSpec(links=(link, link), initial_theta=(0.0, float(theta2)),
                   name=f"Damaren 1998 arm, m_t/m_l = {mass_ratio:g}")


@dataclass(frozen=True, eq=False)
class JAlphaSweep:
    """J_alpha and frequencies of the unconstrained vibration modes along a sweep.

    parameter : str; values : (B,); theta_rad : (B, n) the configurations; frequencies_hz,
    j_alpha : (B, m) mode alpha sorted by frequency at each point; elapsed_s : wall time;
    method : how M was obtained ('affine' in the parameter, 'kernel' per configuration, or
    'rebuild' per value).
    """

    parameter: str
    values: np.ndarray
    theta_rad: np.ndarray
    frequencies_hz: np.ndarray
    j_alpha: np.ndarray
    elapsed_s: float
    method: str


@njit(cache=True)
def _mass_matrices(ilink, flink, modal, glob, work, Q, out):
    for b in range(Q.shape[0]):
        mass_matrix_kernel(ilink, flink, modal, glob, work, Q[b], out[b])


def _batched_modes(M: np.ndarray, K: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Batched ``K v = w M v`` via Cholesky: M (B, nq, nq), K (nq, nq) -> w (B, nq), V (B, nq, nq)."""
    L = np.linalg.cholesky(M)
    Li = np.linalg.inv(L)
    S = Li @ K @ np.swapaxes(Li, -1, -2)
    w, Y = np.linalg.eigh(0.5 * (S + np.swapaxes(S, -1, -2)))
    V = np.swapaxes(Li, -1, -2) @ Y
    return w, V


def _rigid_jacobians(model: Model, thetas: np.ndarray, angle: bool) -> tuple[np.ndarray, np.ndarray]:
    """J_theta, J_e at (theta_b, q_e = 0) for a batch (B, n) of configurations (vectorised eq. 19)."""
    Bn, n = thetas.shape
    lengths = np.array([float(l.length) for l in model.spec.links])
    phi = np.cumsum(thetas, axis=1)                                   # (B, n)
    c, s = np.cos(phi), np.sin(phi)
    origins = np.zeros((Bn, n + 1, 2))
    origins[:, 1:, 0] = np.cumsum(lengths * c, axis=1)
    origins[:, 1:, 1] = np.cumsum(lengths * s, axis=1)
    end = origins[:, -1]
    rows = 3 if angle else 2
    Jt = np.zeros((Bn, rows, n))
    rel = end[:, None, :] - origins[:, :n]                            # (B, n, 2)
    Jt[:, 0] = -rel[..., 1]
    Jt[:, 1] = rel[..., 0]
    if angle:
        Jt[:, 2] = 1.0
    Je = np.zeros((Bn, rows, model.nq - n))
    for i in range(n):
        sl = model.elastic_slice(i)
        if sl.stop == sl.start:
            continue
        cols = slice(sl.start - n, sl.stop - n)
        pt, dpt = model.integrals[i].phi_tip, model.integrals[i].dphi_tip
        r2 = end - origins[:, i + 1]                                  # (B, 2)
        Je[:, 0, cols] = -s[:, i, None] * pt - r2[:, 1, None] * dpt
        Je[:, 1, cols] = c[:, i, None] * pt + r2[:, 0, None] * dpt
        if angle:
            Je[:, 2, cols] = dpt
    if n == 1:   # SISO: the tip motion normal to the link
        e = np.stack([-s[:, 0], c[:, 0]], axis=1)
        Jt = np.einsum("bk,bkn->bn", e, Jt[:, :2])[:, None, :]
        Je = np.einsum("bk,bkn->bn", e, Je[:, :2])[:, None, :]
    return Jt, Je


def _sweep_spec(spec: ArmSpec, parameter: str, value: float) -> ArmSpec:
    links = []
    for link in spec.links:
        tip = link.tip or TipBody()
        motor = link.motor or Motor()
        mt = tip.mass
        if parameter == "mass_ratio":
            tip = replace(tip, mass=float(value) * link.mass)
        elif parameter == "tip_inertia_ratio":
            tip = replace(tip, inertia=float(value) * mt * link.length**2)
        else:
            motor = replace(motor, rotor_inertia=float(value) * mt * link.length**2)
        links.append(replace(link, tip=tip, motor=motor))
    return replace(spec, links=tuple(links))


def jalpha_sweep(spec: ArmSpec, parameter: str, values, theta=None, motor_model: str = "complete",
                 geometric_stiffening: bool = True, angle: bool | None = None) -> JAlphaSweep:
    """J_alpha (eq. 33) and unconstrained frequencies along a sweep, vectorised.

    Parameters
    ----------
    spec : ArmSpec
        The base arm (e.g. :func:`damaren_arm`).
    parameter : str
        ``'mass_ratio'``: every link's tip mass set to ``value x`` its link mass (Fig. 2);
        ``'tip_inertia_ratio'``: tip inertias ``value x m_t l^2`` (Fig. 4);
        ``'rotor_inertia_ratio'``: rotor inertias ``value x m_t l^2`` of each link's own motor,
        m_t, l of that link (Fig. 5); ``'theta1'``, ``'theta2'``, ...: that joint angle in rad (Fig. 3).
    values : array_like (B,)
    theta : array_like (n,), optional
        Configuration (default ``spec.initial_theta``); for a theta sweep, the other joints.

    Notes
    -----
    The mass matrix at q_e = 0 is affine in tip masses, tip inertias and rotor inertias when the
    mode shapes do not depend on them, so a parameter sweep builds the model twice (checked at
    a third value) and forms ``M(p) = M(0) + p (M(1) - M(0))`` for all B values at once; a
    'clamped-tip' basis depends on the tip body, so that sweep rebuilds per value (~2 ms each).
    A theta sweep evaluates M with the compiled kernel per configuration. Then one batched
    Cholesky + eigh solves every eigenproblem.
    """
    t0 = time.perf_counter()
    values = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
    if not np.all(np.isfinite(values)):
        raise OptionError("values", "non-finite", "expected finite sweep values")
    is_theta = isinstance(parameter, str) and parameter.startswith("theta") and parameter[5:].isdigit()
    if not is_theta:
        _choice("parameter", parameter, SWEEP_PARAMETERS + tuple(f"theta{k + 1}" for k in range(spec.n_links)))
    base = build_model(spec, geometric_stiffening, motor_model)
    n, nq = base.n_links, base.nq
    th = _theta(base, theta)
    use_angle = (n >= 3) if angle is None else bool(angle)
    if is_theta:
        k = int(parameter[5:]) - 1
        if not 0 <= k < n:
            raise OptionError("parameter", repr(parameter), f"expected theta1..theta{n}")
        thetas = np.repeat(th[None], values.size, axis=0)
        thetas[:, k] = values
        Q = np.zeros((values.size, nq))
        Q[:, :n] = thetas
        Ms = np.empty((values.size, nq, nq))
        _mass_matrices(*base.kernel_args, np.zeros(base.work_size), Q, Ms)
        K = np.asarray(base.K)
        method = "kernel"
    else:
        thetas = np.repeat(th[None], values.size, axis=0)
        q = np.zeros(nq)
        q[:n] = th
        # a 'clamped-tip' basis is built for the tip body: M is then not affine in m_t, J_t
        affine = not any(link.modes and link.mode_kind == "clamped-tip" for link in spec.links)
        K = np.asarray(base.K)
        if affine:
            mods = [build_model(_sweep_spec(spec, parameter, p), geometric_stiffening, motor_model)
                    for p in (0.0, 1.0, 0.5)]
            Mp = [mass_matrix(m, make_data(m), q) for m in mods]
            dM = Mp[1] - Mp[0]
            if np.abs(Mp[0] + 0.5 * dM - Mp[2]).max() > 1e-10 * np.abs(Mp[1]).max():
                affine = False
        if affine:
            Ms = Mp[0][None] + values[:, None, None] * dM[None]
            method = "affine"
        else:   # the basis (so K, J_e and M) changes with the parameter: one model per value
            Ks = np.empty((values.size, nq, nq))
            Ms = np.empty((values.size, nq, nq))
            Jt = np.empty((values.size, 1 if n == 1 else 3 if use_angle else 2, n))
            Je = np.empty(Jt.shape[:2] + (nq - n,))
            for b, p in enumerate(values):
                m = build_model(_sweep_spec(spec, parameter, p), geometric_stiffening, motor_model)
                Ms[b] = mass_matrix(m, make_data(m), q)
                Ks[b] = m.K
                jt, je = _rigid_jacobians(m, th[None], use_angle)
                Jt[b], Je[b] = jt[0], je[0]
            K = Ks
            method = "rebuild"
    try:
        w, V = _batched_modes(Ms, K, n)
    except np.linalg.LinAlgError:
        raise ModelError("jalpha_sweep: a mass matrix along the sweep is not positive definite; "
                         + _SINGULAR_M) from None
    if method != "rebuild":
        Jt, Je = _rigid_jacobians(base, thetas, use_angle)
    Vv = V[:, :, n:]
    b = Jt @ Vv[:, :n]
    rho = b + Je @ Vv[:, n:]
    with np.errstate(divide="ignore", invalid="ignore"):
        ja = np.linalg.norm(rho, axis=1) / np.linalg.norm(b, axis=1)
    freqs = np.sqrt(np.clip(w[:, n:], 0.0, None)) / (2 * np.pi)
    return JAlphaSweep(parameter=parameter, values=values, theta_rad=thetas, frequencies_hz=freqs,
                       j_alpha=ja, elapsed_s=time.perf_counter() - t0, method=method)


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
    if Jt.shape[0] != Jt.shape[1] or abs(np.linalg.det(Jt)) < 1e-12 * max(1.0, np.abs(Jt).max()) ** Jt.shape[0]:
        raise ModelError("transfer_matrix: J_theta is not square and invertible at this configuration "
                         "(Damaren's u = J_theta^-T tau needs it; avoid theta2 = 0 or pi)")
    w, V = _eig(K, M)
    Vv = V[:, n:]
    omega = np.sqrt(np.clip(w[n:], 0.0, None))
    b = (Jt @ Vv[:n]).T
    c = (Jt @ Vv[:n] + mu * (Je @ Vv[n:])).T
    R0 = Jt @ np.linalg.solve(M[:n, :n], Jt.T)
    r = Jt.shape[0]
    names = {1: ["n"], 2: ["x", "y"], 3: ["x", "y", "phi"]}[r]
    return DamarenTransfer(mu=mu, theta_rad=q[:n].copy(), R0=0.5 * (R0 + R0.T), omega=omega, b=b, c=c,
                           residues=np.einsum("ai,aj->aij", c, b), M=M, K=K, J_theta=Jt, J_e=Je,
                           input_names=tuple(f"u_{s}" for s in names),
                           output_names=tuple(f"{s}_mu_dot" for s in names),
                           gravity_ignored=_has_gravity(model))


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


def plot_bode(data: BodeData, path, pairs=None, title: str = "") -> None:
    """Magnitude and phase of the chosen (output, input) index pairs (default: all, at most 6)."""
    from .plot import _pyplot, save_figure

    plt = _pyplot()
    ny, nu = data.response.shape[1:]
    if pairs is None:
        pairs = [(i, j) for i in range(ny) for j in range(nu)][:6]
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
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
    save_figure(fig, os.fspath(path), option="path")


# ============================================================================================
# Export
# ============================================================================================
def to_control(lin: LinearModel):
    """The model as a python-control ``StateSpace`` with state/input/output names.

    Raises
    ------
    MissingDependencyError
        python-control is not installed (``pip install control``; optional dependency).
    """
    try:
        import control
    except ImportError:
        raise MissingDependencyError("python-control is not installed: `pip install control` "
                                     "(needed only for to_control; use save_npz/save_mat otherwise)") from None
    return control.ss(lin.A, lin.B, lin.C, lin.D, states=list(lin.state_names),
                      inputs=list(lin.input_names), outputs=list(lin.output_names))


_ARRAYS = ("A", "B", "C", "D", "M", "K", "damping", "K_gravity", "input_matrix", "C_q", "C_v",
           "q_bar", "theta_rad", "tau_bar", "y_bar", "residual")
_NAMES = ("state_names", "input_names", "output_names", "outputs", "q_names")


def _export_dict(lin: LinearModel) -> dict:
    out = {k: np.asarray(getattr(lin, k), dtype=float) for k in _ARRAYS}
    for k in _NAMES:
        out[k] = np.array(list(getattr(lin, k)), dtype=str)
    out["equilibrium"] = np.array(lin.equilibrium)
    out["mu"] = np.array(float(lin.mu))
    return out


def save_npz(lin: LinearModel, path) -> None:
    """Write A, B, C, D, the names (string arrays) and the operating point to ``.npz``, atomically."""
    name = os.fspath(path)
    if not name.endswith(".npz"):
        raise OptionError("path", name, "expected a file name ending in .npz")
    payload = _export_dict(lin)

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **payload)

    _atomic(name, ".npz", write)


def load_npz(path) -> LinearModel:
    """Read a :func:`save_npz` file back into a LinearModel."""
    with np.load(os.fspath(path), allow_pickle=False) as f:
        kw = {k: np.array(f[k]) for k in _ARRAYS}
        kw.update({k: tuple(str(s) for s in f[k]) for k in _NAMES})
        kw["equilibrium"] = str(f["equilibrium"])
        kw["mu"] = float(f["mu"])
    return LinearModel(**kw)


def save_mat(lin: LinearModel, path) -> None:
    """Write a MATLAB ``.mat`` (scipy.io.savemat) with A, B, C, D, the names as cell arrays of
    strings (state_names, input_names, output_names, ...) and the operating point, atomically."""
    import scipy.io

    name = os.fspath(path)
    if not name.endswith(".mat"):
        raise OptionError("path", name, "expected a file name ending in .mat")
    payload = {k: np.asarray(getattr(lin, k), dtype=float) for k in _ARRAYS}
    for k in _NAMES:
        cell = np.empty((len(getattr(lin, k)), 1), dtype=object)
        for i, s in enumerate(getattr(lin, k)):
            cell[i, 0] = s
        payload[k] = cell
    payload["equilibrium"] = lin.equilibrium
    payload["mu"] = float(lin.mu)

    def write(tmp):
        with open(tmp, "wb") as fh:
            scipy.io.savemat(fh, payload, oned_as="column")

    _atomic(name, ".mat", write)

