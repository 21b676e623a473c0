"""Operating point, static equilibrium, stiffness and damping matrices, output maps and
:func:`linearize` -> :class:`LinearModel`.

Everything here is built on the public engine (:mod:`flexarm.engine.model`, :mod:`flexarm.engine.dynamics`,
:mod:`flexarm.engine.kinematics`); equations and paper numbers are in docs/linear.md.

About an operating point ``q_bar = (theta_bar, q_e_bar)``, ``v = 0`` (``q_e_bar = 0``, or the static
equilibrium under gravity at fixed joint angles), the equation of motion
``M(q) a + c(q, v) + K q + D v - Q_g(q) = [tau; 0]`` linearises to::

    M dq'' + D dq' + K_t dq = B_q du,     K_t = K + dg/dq,  g = -Q_g,   B_q = [I_n; 0]

(``c`` is quadratic in ``v``, so it leaves no first-order term at ``v = 0``). With the state
``x = (dq, dv)`` the first-order form is ``x' = A x + B u``, ``y = C x + D u``::

    A = [[0, I], [-M^-1 K_t, -M^-1 D]],   B = [[0], [M^-1 B_q]].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from flexarm.choices import EQUILIBRIA
from flexarm.engine.dynamics import gravity_forces, mass_matrix, rnea
from flexarm.errors import ModelError, OptionError
from flexarm.engine.kinematics import end_effector_jacobians, link_frames, point_jacobian, tip_deflections
from flexarm.engine.inputs import joint_angles
from flexarm.engine.model import Model
from flexarm.linear._common import _SINGULAR_M, _choice, _data, _finite_mu, _gravity_stiffness, _has_gravity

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


def _coordinate_scale(model: Model) -> np.ndarray:
    """A length-like scale per coordinate (1 rad for the joints, the link length for q_e in m)."""
    scale = np.ones(model.nq)
    for i in range(model.n_links):
        scale[model.elastic_slice(i)] = float(model.spec.links[i].length)
    return scale


# ============================================================================================
# Operating point, stiffness, damping
# ============================================================================================
def stiffness_matrix(model: Model, q, data=None, step: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """Tangent stiffness at rest: ``K_t = d(rnea(q, 0, 0, gravity=True))/dq = K + dg/dq``.

    ``K`` is the engine's elastic stiffness (``model.K``); the gravity part ``dg/dq`` (``g`` =
    :func:`flexarm.engine.dynamics.gravity_forces`) is taken by a fourth-order central difference with
    step ``step`` x (1 rad for joints, the link length for elastic coordinates) and symmetrised
    (it is the Hessian of the gravitational potential). Without gravity it is exactly zero.

    Returns
    -------
    (K_t, K_g) : ndarray (nq, nq) each
    """
    data = _data(model, data)
    q = np.asarray(q, dtype=float)
    Kg = np.zeros((model.nq, model.nq))
    if _has_gravity(model):
        Kg = _gravity_stiffness(lambda qq: gravity_forces(model, data, qq), q, step * _coordinate_scale(model))
    return np.asarray(model.K) + Kg, Kg


def damping_matrix(model: Model, q=None, data=None, check: bool = False) -> np.ndarray:
    """Viscous damping of the linearised model at ``v = 0``: the engine's modal damping ``model.D``.

    The velocity terms of the equation of motion are ``c(q, v) + D v`` with ``c`` quadratic in v,
    so ``d/dv`` at ``v = 0`` is exactly ``D``. ``check=True`` recomputes it by central differences
    of :func:`flexarm.engine.dynamics.rnea` in v (step 1: exact for a quadratic) at ``q`` and raises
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
    th = joint_angles(model, theta)
    n, nq = model.n_links, model.nq
    q = np.zeros(nq)
    q[:n] = th
    if nq == n or not _has_gravity(model):
        return q
    z = np.zeros(nq)
    # the weight of the arm (N) sets the scale of the modal forces; the transverse gravity load
    # alone would be zero for a link that hangs straight along gravity
    weight = float(np.linalg.norm(model.gravity)) * (float(model.tip_mass.sum())
                                                     + sum(link.mass for link in model.spec.links))
    scale = max(weight, float(np.abs(gravity_forces(model, data, q)[n:]).max()))
    return newton_equilibrium(q, n, lambda qq: rnea(model, data, qq, z, z)[n:],
                              lambda qq: stiffness_matrix(model, qq, data)[0], scale, tol, max_iter)


def newton_equilibrium(q: np.ndarray, n: int, residual, stiffness, scale: float, tol: float,
                       max_iter: int) -> np.ndarray:
    """Newton on the elastic coordinates from q (nq,) until ``|residual(q)| <= tol scale``, with the
    tangent stiffness ``stiffness(q)`` (nq, nq) and step halving, for any engine; ``residual(q)``
    is the elastic rows of the static forces (N)."""
    scale = max(scale, 1e-300)
    r = residual(q)
    for _ in range(max_iter):
        if np.abs(r).max() <= tol * scale:
            return q
        Kt = stiffness(q)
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
    th = joint_angles(model, theta)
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
            from flexarm.engine.kinematics import section_y_max

            ym = section_y_max(model) if y_max is None else np.broadcast_to(
                np.asarray(y_max, dtype=float), (n,)).copy()
        for i in range(n):
            sl = model.elastic_slice(i)
            if sl.stop == sl.start:
                continue
            basis = model.bases[i]
            if name == "tip_deflection":
                C[i, sl] = _tip_deflection_row(model, q, i)
            else:
                sl = slice(sl.start, sl.start + basis.n)   # the root is the first segment's
                if not (np.isfinite(ym[i]) and ym[i] >= 0):
                    raise ModelError(f"link {i + 1}: root strain needs y_max: the link has no section; "
                                     "pass y_max= (m) or give the link a section")
                C[i, sl] = ym[i] * basis.shapes([0.0], 2)[:, 0]
        label = "w_tip" if name == "tip_deflection" else "strain"
        y_bar = C @ q
        if name == "tip_deflection":   # a segmented link's deflection is not linear in q_e
            cut = [i for i in range(n) if len(model.link_bodies[i]) > 1]
            y_bar[cut] = tip_deflections(model, q)[cut]
        return C, Z(n), [f"{label}{i + 1}" for i in range(n)], y_bar
    raise OptionError("outputs", repr(name), "expected some of: " + ", ".join(OUTPUTS))


def _tip_deflection_row(model: Model, q: np.ndarray, i: int) -> np.ndarray:
    """d w_i(l_i) / d q_e,i: ``phi_i(l_i)``; for a segmented link, the tip's motion normal to the
    first segment's root tangent (the root frame does not move with the link's own q_e)."""
    if len(model.link_bodies[i]) == 1:
        return model.integrals[i].phi_tip
    J = point_jacobian(model, q, i, float(model.spec.links[i].length))[:, model.elastic_slice(i)]
    phi = link_frames(model, q).angles[i]
    return -np.sin(phi) * J[0] + np.cos(phi) * J[1]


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
        import scipy.linalg   # deferred (start-up): only responses and linearisations need it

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
        """python-control ``StateSpace`` (see :func:`flexarm.linear.export.to_control`)."""
        from flexarm.linear import export   # the exporters: imported when one is used

        return export.to_control(self)

    def save_npz(self, path) -> None:
        from flexarm.linear import export

        export.save_npz(self, path)

    def save_mat(self, path) -> None:
        from flexarm.linear import export

        export.save_mat(self, path)


def output_groups(outputs, allowed: Sequence[str]) -> tuple:
    """The output group names (one name or a sequence; aliases resolved), each one of ``allowed``."""
    if isinstance(outputs, str):
        outputs = (outputs,)
    outs = tuple(_ALIASES.get(o, o) for o in outputs)
    for o in outs:
        _choice("outputs", o, allowed)
    return outs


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
    outs = output_groups(outputs, OUTPUTS)
    mu = _finite_mu(mu)
    data = _data(model, data)
    q = operating_point(model, theta, equilibrium, data)
    M = mass_matrix(model, data, q)
    Kt, Kg = stiffness_matrix(model, q, data)
    rows = [_output_rows(model, q, o, mu, y_max) for o in outs]
    z = np.zeros(model.nq)
    return assemble_linear_model(model, q, M, Kt, Kg, damping_matrix(model, q, data), rows,
                                 rnea(model, data, q, z, z), equilibrium, outs, mu)


def assemble_linear_model(model, q: np.ndarray, M: np.ndarray, Kt: np.ndarray, Kg: np.ndarray,
                          Dm: np.ndarray, rows: list, static: np.ndarray, equilibrium: str,
                          outs: tuple, mu: float) -> LinearModel:
    """The first-order model ``A = [[0, I], [-M^-1 K_t, -M^-1 D]]``, ``B = [[0], [M^-1 B_q]]`` and
    the output map from the output groups ``rows`` ((C_q, C_v, names, y_bar) each), for any engine
    (planar or spatial); ``static`` (nq,) is the inverse dynamics at rest at q."""
    n, nq = model.n_links, model.nq
    Bq = np.eye(nq, n)
    try:
        np.linalg.cholesky(M)     # M must be positive definite (NumPy: no SciPy at start-up)
    except np.linalg.LinAlgError:
        raise ModelError("linearize: " + _SINGULAR_M) from None
    MiK, MiD, MiB = np.split(np.linalg.solve(M, np.hstack([Kt, Dm, Bq])), [nq, 2 * nq], axis=1)
    A = np.block([[np.zeros((nq, nq)), np.eye(nq)], [-MiK, -MiD]])
    B = np.vstack([np.zeros((nq, n)), MiB])
    Cq = np.vstack([r[0] for r in rows]) if rows else np.zeros((0, nq))
    Cv = np.vstack([r[1] for r in rows]) if rows else np.zeros((0, nq))
    names = tuple(s for r in rows for s in r[2])
    ybar = np.concatenate([r[3] for r in rows]) if rows else np.zeros(0)
    return LinearModel(
        A=A, B=B, C=np.hstack([Cq, Cv]), D=np.zeros((len(names), n)),
        state_names=tuple(model.q_names) + tuple(f"{s}_dot" for s in model.q_names),
        input_names=tuple(f"tau{i + 1}" for i in range(n)), output_names=names,
        M=M, K=Kt, damping=Dm, K_gravity=Kg, input_matrix=Bq, C_q=Cq, C_v=Cv,
        q_bar=q, theta_rad=q[:n].copy(), tau_bar=static[:n].copy(), y_bar=ybar,
        residual=static[n:].copy(), equilibrium=equilibrium, outputs=outs, mu=mu,
        q_names=tuple(model.q_names))
