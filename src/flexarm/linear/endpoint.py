"""Damaren's endpoint-node measure: task Jacobians, J_alpha (eq. 33), Lemma 1, the §5 arm
(:func:`damaren_arm`) and vectorised J_alpha sweeps (Figs. 2-5)."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable, NamedTuple

import numpy as np
from flexarm.jit import njit

from flexarm.engine.dynamics import mass_matrix
from flexarm.errors import ModelError, OptionError
from flexarm.engine.kinematics import end_effector_jacobians, link_frames
from flexarm.engine.inputs import joint_angles
from flexarm.engine.model import Model, build_model, make_data
from flexarm.engine.mass_matrix import mass_matrix_kernel
from flexarm.arm.spec import ArmSpec, Link, Motor, TipBody
from flexarm.linear._common import _SINGULAR_M, STILL, _choice, _data, _eig
from flexarm.linear.state_space import operating_point

SWEEP_PARAMETERS = ("mass_ratio", "tip_inertia_ratio", "rotor_inertia_ratio")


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
    return lemma1_matrix(mass_matrix(model, data, q), *task_jacobians(model, q, angle), normalized)


def lemma1_matrix(M: np.ndarray, Jt: np.ndarray, Je: np.ndarray, normalized: bool) -> np.ndarray:
    """``M_thth J_theta^-1 J_e - M_thetae`` from M (nq, nq) and the square task Jacobians, for any
    engine (see :func:`lemma1_residual`)."""
    n = Jt.shape[1]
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
    for body in model.bodies:
        i = body.link
        if i < 0 or not body.n_modes:
            continue
        cols = slice(body.q_offset - n, body.q_offset + body.n_modes - n)
        pt, dpt = body.integrals.phi_tip, body.integrals.dphi_tip
        # the body's tip (a segment's: (segment + 1) segment lengths along the straight link)
        tip = (origins[:, i + 1] if body.segment == len(model.link_bodies[i]) - 1 else
               origins[:, i] + (body.segment + 1) * body.length * np.stack([c[:, i], s[:, i]], axis=1))
        r2 = end - tip                                                # (B, 2)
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
    """The arm with the swept quantity set on every link (tip inertia: ``inertia`` about every
    axis, a spatial ``inertia_matrix`` replaced)."""
    links = []
    for link in spec.links:
        tip = link.tip or TipBody()
        motor = link.motor or Motor()
        mt = tip.mass
        if parameter == "mass_ratio":
            tip = replace(tip, mass=float(value) * link.mass)
        elif parameter == "tip_inertia_ratio":
            tip = replace(tip, inertia=float(value) * mt * link.length**2, inertia_matrix=None)
        else:
            motor = replace(motor, rotor_inertia=float(value) * mt * link.length**2)
        links.append(replace(link, tip=tip, motor=motor))
    return replace(spec, links=tuple(links))


class SweepEngine(NamedTuple):
    """What a J_alpha sweep needs from an engine (planar: :func:`_planar_engine`; spatial:
    :func:`flexarm.linear.spatial_modes.spatial_sweep_engine`).

    build(spec) -> model; mass_matrix(model, q (nq,)) -> (nq, nq);
    mass_matrices(model, Q (B, nq)) -> (B, nq, nq); jacobians(model, thetas (B, n)) ->
    ``(J_theta (B, r, n), J_e (B, r, nq - n))`` at ``(theta_b, q_e = 0)``.
    """

    build: Callable
    mass_matrix: Callable
    mass_matrices: Callable
    jacobians: Callable


def _planar_engine(geometric_stiffening: bool, motor_model: str, angle: bool | None, n: int) -> SweepEngine:
    """The planar engine: compiled mass matrices, the vectorised rigid Jacobians of eq. 19."""
    use_angle = (n >= 3) if angle is None else bool(angle)

    def masses(model, Q):
        Ms = np.empty((Q.shape[0], model.nq, model.nq))
        _mass_matrices(*model.kernel_args, np.zeros(model.work_size), np.ascontiguousarray(Q), Ms)
        return Ms

    return SweepEngine(build=lambda spec: build_model(spec, geometric_stiffening, motor_model),
                       mass_matrix=lambda model, q: mass_matrix(model, make_data(model), q),
                       mass_matrices=masses,
                       jacobians=lambda model, thetas: _rigid_jacobians(model, thetas, use_angle))


def _sweep_engine(spec: ArmSpec, geometric_stiffening: bool, motor_model: str, angle, task) -> SweepEngine:
    """The planar engine, or the spatial one for ``space = 'spatial'`` (``task``: its J_alpha rows)."""
    if spec.space != "spatial":
        if task is not None:
            raise OptionError("task", repr(task), "None for a planar arm (its task follows its number "
                              "of links; angle= adds or drops the angle row)")
        return _planar_engine(geometric_stiffening, motor_model, angle, spec.n_links)
    if angle is not None:
        raise OptionError("angle", repr(angle), "None for a spatial arm (its J_alpha rows are task=)")
    from flexarm.linear.spatial_modes import spatial_sweep_engine   # deferred: it imports this module

    return spatial_sweep_engine(geometric_stiffening, motor_model, "position" if task is None else task)


def _sweep_parameter(spec: ArmSpec, parameter) -> int | None:
    """The joint index (0-based) of a ``'thetaK'`` sweep, None for a body parameter."""
    names = tuple(f"theta{k + 1}" for k in range(spec.n_links))
    if isinstance(parameter, str) and parameter.startswith("theta") and parameter[5:].isdigit():
        if parameter not in names:
            raise OptionError("parameter", repr(parameter), f"expected theta1..theta{spec.n_links}")
        return names.index(parameter)
    _choice("parameter", parameter, SWEEP_PARAMETERS + names)
    return None


def jalpha_sweep(spec: ArmSpec, parameter: str, values, theta=None, motor_model: str = "complete",
                 geometric_stiffening: bool = True, angle: bool | None = None, task=None) -> JAlphaSweep:
    """J_alpha (eq. 33) and unconstrained frequencies along a sweep, vectorised, planar or spatial.

    Parameters
    ----------
    spec : ArmSpec
        The base arm (e.g. :func:`damaren_arm`); a ``space = 'spatial'`` arm is analysed by the
        spatial engine (docs/spatial.md section 11).
    parameter : str
        ``'mass_ratio'``: every link's tip mass set to ``value x`` its link mass (Fig. 2);
        ``'tip_inertia_ratio'``: tip inertias ``value x m_t l^2`` (Fig. 4; about every axis on a
        spatial arm); ``'rotor_inertia_ratio'``: rotor inertias ``value x m_t l^2`` of each link's
        own motor, m_t, l of that link (Fig. 5); ``'theta1'``, ``'theta2'``, ...: that joint angle
        in rad (Fig. 3).
    values : array_like (B,)
    theta : array_like (n,), optional
        Configuration (default ``spec.initial_theta``); for a theta sweep, the other joints.
    angle : bool, optional
        Planar arms: the angle row of :func:`task_jacobians` on or off.
    task : str or sequence of str, optional
        Spatial arms: the end-effector rows of J_alpha (default ``'position'``; ``'pose'`` or
        names from ``x, y, z, rx, ry, rz``: :func:`flexarm.linear.spatial_modes.task_rows`).

    Notes
    -----
    As Damaren's eq. 5 (and :func:`endpoint_node_measure`), the stiffness is the elastic K: the
    arm's gravity is not part of the measure. The mass matrix at q_e = 0 is affine in tip masses,
    tip inertias and rotor inertias when the mode shapes do not depend on them, so a parameter
    sweep builds the model twice (checked at a third value) and forms ``M(p) = M(0) + p (M(1) -
    M(0))`` for all B values at once; a 'clamped-tip' basis depends on the tip body, so that
    sweep rebuilds per value (~2 ms each). A theta sweep evaluates M with the compiled kernel per
    configuration. Then one batched Cholesky + eigh solves every eigenproblem. A mode the joints
    do not move (its ``|J_theta theta_a|`` below 1e-9 of the largest at that point: a spatial
    link's bending across its joints' plane) has J_alpha = inf, as in :func:`modes`.
    """
    t0 = time.perf_counter()
    values = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
    if not np.all(np.isfinite(values)):
        raise OptionError("values", "non-finite", "expected finite sweep values")
    joint = _sweep_parameter(spec, parameter)
    engine = _sweep_engine(spec, geometric_stiffening, motor_model, angle, task)
    base = engine.build(spec)
    n, nq = base.n_links, base.nq
    th = joint_angles(base, theta)
    thetas = np.repeat(th[None], values.size, axis=0)
    Jt = Je = None
    if joint is not None:
        thetas[:, joint] = values
        Q = np.zeros((values.size, nq))
        Q[:, :n] = thetas
        Ms, K, method = engine.mass_matrices(base, Q), np.asarray(base.K), "kernel"
    else:
        Ms, K, method, Jt, Je = _body_sweep(spec, engine, parameter, values, th, nq)
    try:
        w, V = _batched_modes(Ms, K, n)
    except np.linalg.LinAlgError:
        raise ModelError("jalpha_sweep: a mass matrix along the sweep is not positive definite; "
                         + _SINGULAR_M) from None
    if Jt is None:
        Jt, Je = engine.jacobians(base, thetas)
    freqs = np.sqrt(np.clip(w[:, n:], 0.0, None)) / (2 * np.pi)
    return JAlphaSweep(parameter=parameter, values=values, theta_rad=thetas, frequencies_hz=freqs,
                       j_alpha=_batched_jalpha(Jt, Je, V[:, :, n:], n),
                       elapsed_s=time.perf_counter() - t0, method=method)


def _body_sweep(spec: ArmSpec, engine: SweepEngine, parameter: str, values: np.ndarray,
                th: np.ndarray, nq: int) -> tuple:
    """``(M (B, nq, nq), K, method, J_theta, J_e)`` of a tip-mass, tip-inertia or rotor sweep at
    theta: affine in the parameter (J's None: the base arm's), or rebuilt per value."""
    q = np.zeros(nq)
    q[:th.size] = th
    # a 'clamped-tip' basis is built for the tip body: M is then not affine in m_t, J_t
    if not any(link.modes and link.mode_kind == "clamped-tip" for link in spec.links):
        mods = [engine.build(_sweep_spec(spec, parameter, p)) for p in (0.0, 1.0, 0.5)]
        Mp = [engine.mass_matrix(m, q) for m in mods]
        dM = Mp[1] - Mp[0]
        if np.abs(Mp[0] + 0.5 * dM - Mp[2]).max() <= 1e-10 * np.abs(Mp[1]).max():
            return Mp[0][None] + values[:, None, None] * dM[None], np.asarray(mods[0].K), "affine", None, None
    # the basis (so K, J_e and M) changes with the parameter: one model per value
    models = [engine.build(_sweep_spec(spec, parameter, p)) for p in values]
    jacobians = [engine.jacobians(m, th[None]) for m in models]
    return (np.stack([engine.mass_matrix(m, q) for m in models]), np.stack([m.K for m in models]),
            "rebuild", np.concatenate([j[0] for j in jacobians]), np.concatenate([j[1] for j in jacobians]))


def _batched_jalpha(Jt: np.ndarray, Je: np.ndarray, V: np.ndarray, n: int) -> np.ndarray:
    """Eq. 33 for each point b and vibration mode a: J (B, r, n), (B, r, nq - n); V (B, nq, m);
    inf where the joints do not move the mode (see :data:`flexarm.linear._common.STILL`)."""
    b = Jt @ V[:, :n]
    rigid = np.linalg.norm(b, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ja = np.linalg.norm(b + Je @ V[:, n:], axis=1) / rigid
    ja[rigid <= STILL * rigid.max(axis=1, keepdims=True)] = np.inf
    return ja
