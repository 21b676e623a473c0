"""Feedback gains: Damaren's mu-tip PD (1998 eq. 39) and joint PD, scaled by the arm's inertia.

Damaren section 5 prints ``K_p = (4 rad/s)^2 M_thth(theta_d, 0)``, ``K_d = (8 rad/s) M_thth(theta_d,
0)``, but in eq. 39 the gains multiply a Cartesian error ``rho_mu - rho_d`` (m) and the result is
mapped by ``J_theta^T`` to joint torques, so the consistent inertia is the task-space one of
eq. 36, ``M_rhorho = J_theta^-T M_thth J_theta^-1`` (kg). Then, linearised about theta_d,
``J_theta^T K_p J_theta = (4 rad/s)^2 M_thth``: the rigid closed loop is
``M_thth (dtheta'' + 8 dtheta' + 16 dtheta) = 0``, critically damped at 4 rad/s in every joint
direction. ``inertia='task'`` (default) is that reading, ``inertia='joint'`` the literal one. The
algebra and the numbers are in docs/control.md.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from flexarm.engine.dynamics import mass_matrix
from flexarm.errors import ModelError, OptionError
from flexarm.engine.kinematics import end_effector_jacobians
from flexarm.engine.model import Model, make_data
from flexarm.linear.modal import mode_frequencies_hz
from flexarm.linear.state_space import stiffness_matrix

__all__ = ["Gains", "INERTIAS", "joint_inertia", "task_inertia", "mu_tip_gains", "default_mu",
           "fastest_decaying_mu",
           "mu_tip_closed_loop_growth", "DAMAREN_MU", "MU_CANDIDATES", "joint_pd_gains",
           "default_joint_pd_gains", "joint_stiffness", "rigid_closed_loop_poles",
           "MODE_FRACTION", "MAX_DEFAULT_BANDWIDTH_HZ", "DEFAULT_ZETA", "DAMAREN_RATE",
           "divergence_rate", "default_mu_tip_rate", "GRAVITY_MARGIN",
           "gravity_frequency", "joint_pd_decay_rate", "GRAVITY_BANDWIDTHS", "ZETA_CANDIDATES"]

INERTIAS = ("task", "joint")

# the default joint PD: bandwidth at this fraction of the first joints-locked flexible mode at
# the gain configuration, at most MAX_DEFAULT_BANDWIDTH_HZ (also the bandwidth of a rigid arm),
# damping ratio DEFAULT_ZETA. Measured on the bundled arms (docs/control.md): half the locked
# mode keeps Damaren's section 5 cycloid at 15 % link bending (2 Hz: 43 %) and cuts the residual
# vibration eightfold; at zeta 0.7 to 1 the results differ by less than a tenth
MODE_FRACTION = 0.5
MAX_DEFAULT_BANDWIDTH_HZ = 2.0
DEFAULT_ZETA = 0.7

# ... and at least GRAVITY_MARGIN x the arm's gravity frequency at the gain configuration (the
# rate at which the undeformed arm would fall from there with its joints free): a PD whose
# stiffness w^2 M does not dominate gravity's destabilising stiffness -dg/dtheta loses the arm.
# Morris & Madani's arm (docs/control.md): gravity frequency 0.52 Hz at (90, 90) deg and 0.72 Hz
# at (45, 45) deg; under half its locked mode (0.30 and 0.20 Hz) it fell to (-42, -9) deg after
# Damaren's cycloid and swung over on the 45 deg quintic; it holds from 0.7 and 1.0 Hz on (a
# margin of 1.35-1.4); twice the gravity frequency is 1.04 and 1.44 Hz
GRAVITY_MARGIN = 2.0
"""Both gravity rules, joint PD's (the gravity frequency) and mu-tip's (the falling rate sigma)."""

# Where gravity lifts a flexible arm's joint PD above MODE_FRACTION x its locked mode, the joints
# are stiffer than the links and zeta 0.7 no longer reaches the first flexible mode (Morris's arm
# at 2 x its gravity frequency, 1.44 Hz at (45, 45) deg against a 0.40 Hz locked mode: the linearised
# loop's slowest pole decays at 0.10 1/s, a damping ratio of 0.047 on the 0.35 Hz mode). There
# the pair (bandwidth GRAVITY_BANDWIDTHS x the gravity frequency, zeta of ZETA_CANDIDATES) whose
# linearised closed loop, flexible links included, decays fastest is taken: on Morris's arm
# 1.5 x and zeta 0.7 at (90, 90) deg (1.30 1/s, was 0.72), 1.5 x and zeta 1 at (45, 45) deg
# (0.33 1/s, was 0.10). 1.5 x still clears the 1.35-1.4 x at which the arm was lost
GRAVITY_BANDWIDTHS = (1.5, GRAVITY_MARGIN, 2.5, 3.0)
ZETA_CANDIDATES = (DEFAULT_ZETA, 1.0, 1.5, 2.0, 3.0)

# the default mu of the mu-tip PD: the one of MU_CANDIDATES whose linearised closed loop at the
# gain configuration decays fastest (on Damaren's arm his 0.96). Near mu = 1
# the mu-tip output sees the links' non-collocated tip motion: on arms whose payload does not
# dominate the links' mass (bascetta_prototype, mast_arm) the loop is unstable at every gain
# (docs/control.md, section 4b); mu = 0 is the rigid tip, collocated through J_theta^T
DAMAREN_MU = 0.96

# the default rates of the mu-tip gains: Damaren's Kp = (4 rad/s)^2 M, Kd = (8 rad/s) M, raised to
# GRAVITY_MARGIN x the rate sigma at which the free arm falls away from the gain
# configuration under gravity (its linearised open loop's largest real pole): the rigid loop
# M (s^2 + 2 k s + k^2 - sigma^2) = 0 is stable only for k > sigma, and k = 2 sigma keeps 87 % of
# its rate (docs/control.md, section 4c: Morris's vertical arm, sigma = 4.6 rad/s at 30, 30 deg)
DAMAREN_RATE = 4.0
MU_CANDIDATES = (DAMAREN_MU, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0)


@dataclass(frozen=True)
class Gains:
    """A pair of gain matrices (``Kp, Kd = gains`` unpacks them).

    kind: 'mu-tip' (2 x 2 Cartesian, N/m and N s/m) or 'joint-pd' (n x n, N m/rad, N m s/rad);
    inertia: the inertia matrix they were scaled by; theta: the configuration (rad).
    """

    Kp: np.ndarray
    Kd: np.ndarray
    kind: str
    inertia: str
    theta: np.ndarray
    bandwidth_hz: float | None = None
    zeta: float | None = None
    rule: str = ""

    def __iter__(self):
        return iter((self.Kp, self.Kd))

    def record(self) -> dict:
        """The gains and how they were chosen, for a run's records (JSON-ready)."""
        return {"Kp": np.asarray(self.Kp).tolist(), "Kd": np.asarray(self.Kd).tolist(),
                "bandwidth_hz": self.bandwidth_hz, "zeta": self.zeta,
                "theta_rad": np.asarray(self.theta).tolist(), "rule": self.rule}


def _theta(model: Model, theta) -> np.ndarray:
    n = model.n_links
    try:
        arr = np.atleast_1d(np.asarray(theta, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise ModelError(f"theta: expected {n} joint coordinates (rad, or m for a slide), got {type(theta).__name__}") from None
    if arr.size != n or not np.all(np.isfinite(arr)):
        raise ModelError(f"theta = {np.asarray(theta).tolist()!r}: expected {n} finite joint coordinates (rad, or m for a slide)")
    return arr


def _undeformed(model: Model, theta) -> np.ndarray:
    q = np.zeros(model.nq)
    q[: model.n_links] = _theta(model, theta)
    return q


def joint_inertia(model: Model, theta) -> np.ndarray:
    """``M_thth(theta, 0)`` (n, n): the joint block of the mass matrix of the undeformed arm (equal
    to the rigid arm's mass matrix; rotor inertias included)."""
    n = model.n_links
    return mass_matrix(model, make_data(model), _undeformed(model, theta))[:n, :n]


def task_inertia(model: Model, theta) -> np.ndarray:
    """Damaren eq. 36's ``M_rhorho = J_theta^-T M_thth J_theta^-1`` at (theta, 0), (2, 2), in kg.

    Computed as ``(J_theta M_thth^-1 J_theta^T)^-1`` (Khatib's operational-space inertia), which
    is the same matrix for a square J_theta and extends it to redundant arms (n > 2).
    """
    q = _undeformed(model, theta)
    if model.n_links < 2:
        raise ModelError("task-space inertia needs at least two joints (a planar end-effector "
                         "position has two coordinates)")
    n = model.n_links
    M = mass_matrix(model, make_data(model), q)[:n, :n]
    J, _ = end_effector_jacobians(model, q)
    A = J @ np.linalg.solve(M, J.T)
    s = np.linalg.svd(J, compute_uv=False)
    if s[-1] <= 1e-9 * max(s[0], 1e-300):
        raise ModelError(f"theta = {np.degrees(q[:n]).round(6).tolist()} deg: J_theta is singular "
                         "(straight or folded arm); the task-space inertia is undefined there")
    return np.linalg.inv(0.5 * (A + A.T))


def divergence_rate(model: Model, theta) -> float:
    """sigma (1/s): how fast the free arm (no torque) falls away from the undeformed arm at
    theta, the largest real part of its linearised open loop's poles (0 when none is
    positive: no gravity, or a hanging arm)."""
    from flexarm.linear.state_space import linearize

    poles = np.linalg.eigvals(linearize(model, _theta(model, theta)).A)
    return max(0.0, float(np.max(poles.real)))


def default_mu_tip_rate(model: Model, theta) -> tuple[float, str]:
    """(k, rule): the rate of the default mu-tip gains ``K_p = k^2 M``, ``K_d = 2 k M``:
    Damaren's 4 rad/s, or ``GRAVITY_MARGIN x sigma`` (:func:`divergence_rate`) where
    gravity makes the arm fall faster than 4 / GRAVITY_MARGIN 1/s at theta."""
    sigma = divergence_rate(model, theta)
    if GRAVITY_MARGIN * sigma <= DAMAREN_RATE:
        return DAMAREN_RATE, f"Damaren's {DAMAREN_RATE:g} rad/s"
    rate = GRAVITY_MARGIN * sigma
    return rate, (f"{GRAVITY_MARGIN:g} x the rate {sigma:.4g} 1/s at which gravity makes "
                  f"the free arm fall at theta (above Damaren's {DAMAREN_RATE:g} rad/s)")


def mu_tip_gains(model: Model, theta_d, kp_rate: float | None = None, kd_rate: float | None = None,
                 inertia: str = "task") -> Gains:
    """Damaren section 5 gains for the mu-tip PD of eq. 39.

    ``K_p = kp_rate^2 M``, ``K_d = kd_rate M`` with ``M = M_rhorho(theta_d, 0)`` (``inertia='task'``,
    the dimensionally consistent reading, default) or ``M = M_thth(theta_d, 0)`` (``'joint'``, the
    paper's typography; two-link arms only). Rates in rad/s; ``kp_rate`` None:
    :func:`default_mu_tip_rate` (the paper's 4, raised where gravity makes the arm fall faster);
    ``kd_rate`` None: twice kp_rate (the paper's 8 for 4: critical damping).
    """
    if inertia not in INERTIAS:
        raise OptionError("inertia", repr(inertia), f"expected one of {', '.join(INERTIAS)}")
    why = "given"
    if kp_rate is None:
        kp_rate, why = default_mu_tip_rate(model, theta_d)
    kd_rate = 2.0 * kp_rate if kd_rate is None else kd_rate
    for name, val in (("kp_rate", kp_rate), ("kd_rate", kd_rate)):
        if not (np.isfinite(val) and val >= 0):
            raise OptionError(name, val, "expected a finite rate >= 0 rad/s")
    theta = _theta(model, theta_d)
    if inertia == "task":
        M = task_inertia(model, theta)
    else:
        if model.n_links != 2:
            raise OptionError("inertia", "'joint'", "the literal M_thth reading needs a two-link arm "
                              "(the gains are 2 x 2 Cartesian)")
        M = joint_inertia(model, theta)
    return Gains(kp_rate ** 2 * M, kd_rate * M, "mu-tip", inertia, theta,
                 rule=f"Damaren section 5: Kp = ({kp_rate:.4g} rad/s)^2 M, Kd = {kd_rate:.4g} rad/s M, "
                      f"M = the {inertia}-space inertia at theta; rate: {why}")


def mu_tip_closed_loop_growth(model: Model, theta, Kp, Kd, mu: float) -> float:
    """The largest real part (1/s) of the poles of the mu-tip PD's closed loop, linearised about
    the undeformed arm at theta (joint and elastic states, gravity's stiffness included):

        x' = (A - B J_theta^T [K_p C_mu, K_d C_mu]) x,   C_mu = [J_theta, mu J_e]

    (Damaren eq. 39 with rho_mu = rigid tip + mu x elastic tip displacement). Negative: stable."""
    return mu_tip_growth(model, theta, Kp, Kd)(mu)


def mu_tip_growth(model: Model, theta, Kp, Kd):
    """``growth(mu)``: :func:`mu_tip_closed_loop_growth` for any mu, from one linearisation (only
    the output C_mu depends on mu: its columns are the end effector's, the elastic ones times
    mu)."""
    from flexarm.linear.state_space import linearize

    lin = linearize(model, theta, outputs=("end_effector",))
    n = model.n_links
    J_theta, J_e = lin.C_q[:, :n], lin.C_q[:, n:]
    Kp, Kd = np.asarray(Kp), np.asarray(Kd)

    def growth(mu: float) -> float:
        C_mu = np.hstack([J_theta, mu * J_e])
        feedback = np.hstack([Kp @ C_mu, Kd @ C_mu])
        return float(np.max(np.linalg.eigvals(lin.A - lin.B @ J_theta.T @ feedback).real))
    return growth


def default_mu(model: Model, theta, Kp, Kd) -> tuple[float, str]:
    """(mu, rule): the mu of ``MU_CANDIDATES`` whose linearised mu-tip loop with gains (Kp, Kd) at
    theta decays fastest (:func:`mu_tip_closed_loop_growth` least; :func:`fastest_decaying_mu`).
    On Damaren's arm that is his 0.96."""
    return fastest_decaying_mu(mu_tip_growth(model, _theta(model, theta), Kp, Kd))


def fastest_decaying_mu(growth) -> tuple[float, str]:
    """(mu, rule): the mu of ``MU_CANDIDATES`` with the least ``growth(mu)``, the largest pole
    real part (1/s) of a linearised mu-tip loop (the largest mu on a tie, as the candidates run
    from Damaren's down); the rule says when no candidate makes the loop stable. Shared by the
    planar and spatial defaults, which differ only in the loop they linearise."""
    growths = {mu: growth(mu) for mu in MU_CANDIDATES}
    best = min(MU_CANDIDATES, key=growths.get)
    rule = (f"mu = {best:g} of {MU_CANDIDATES[-1]:g}..{DAMAREN_MU:g}: the fastest-decaying "
            f"linearised loop at theta (largest pole real part {growths[best]:.3g} 1/s; "
            f"{growths[DAMAREN_MU]:.3g} 1/s at Damaren's {DAMAREN_MU:g})")
    if growths[best] >= 0:
        rule += "; no mu makes it stable with these gains: raise them"
    return best, rule


def joint_pd_gains(model: Model, theta, bandwidth_hz: float = 1.0, zeta: float = 1.0,
                   diagonal: bool = False) -> Gains:
    """Joint PD gains ``K_p = w^2 M_thth(theta, 0)``, ``K_d = 2 zeta w M_thth(theta, 0)``,
    ``w = 2 pi bandwidth_hz``: the rigid closed loop ``dtheta'' + 2 zeta w dtheta' + w^2 dtheta = 0``
    at theta. ``diagonal=True`` keeps only the diagonal of M_thth (decentralised joint loops)."""
    if not (np.isfinite(bandwidth_hz) and bandwidth_hz > 0):
        raise OptionError("bandwidth_hz", bandwidth_hz, "expected a finite bandwidth > 0 Hz")
    if not (np.isfinite(zeta) and zeta >= 0):
        raise OptionError("zeta", zeta, "expected a finite damping ratio >= 0")
    theta = _theta(model, theta)
    M = joint_inertia(model, theta)
    if diagonal:
        M = np.diag(np.diag(M))
    w = 2.0 * np.pi * float(bandwidth_hz)
    return Gains(w * w * M, 2.0 * zeta * w * M, "joint-pd", "joint-diagonal" if diagonal else "joint",
                 theta, float(bandwidth_hz), float(zeta),
                 f"Kp = w^2 M_thth, Kd = 2 zeta w M_thth at theta, w = 2 pi {bandwidth_hz:.4g} Hz")


def gravity_frequency(model: Model, theta) -> float:
    """The undeformed arm's gravity frequency at theta (Hz): ``sqrt(max eig(-M_thth^-1 dg/dtheta))
    / 2 pi`` (the rate at which it falls from theta with its joints free; 0 where gravity is
    absent or holds it there, as for an arm hanging down). ``dg/dtheta`` is the joint block of
    :func:`flexarm.linear.stiffness_matrix`'s gravity part."""
    n = model.n_links
    q = _undeformed(model, theta)
    gravity_stiffness = stiffness_matrix(model, q)[1][:n, :n]
    rate = np.linalg.eigvals(np.linalg.solve(joint_inertia(model, q[:n]), -gravity_stiffness)).real
    return float(np.sqrt(max(rate.max(), 0.0)) / (2.0 * np.pi))


def joint_pd_decay_rate(model: Model, theta, Kp, Kd, lin=None) -> float:
    """How fast (1/s) the joint PD ``tau = -Kp dtheta - Kd dtheta'`` brings the arm back to
    rest at theta: minus the largest real part of the poles of the closed loop linearised about
    the static equilibrium under gravity, flexible links included,

        x' = (A - B [Kp S, Kd S]) x,      S: the joint rows of q

    (``lin``: ``flexarm.linear.linearize(model, theta, equilibrium='gravity')``, built when
    None). Negative: the loop is unstable there."""
    from flexarm.linear.state_space import linearize

    if lin is None:
        lin = linearize(model, _theta(model, theta), equilibrium="gravity")
    n, nq = model.n_links, model.nq
    feedback = np.zeros((n, 2 * nq))
    feedback[:, :n], feedback[:, nq: nq + n] = Kp, Kd
    return -float(np.max(np.linalg.eigvals(lin.A - lin.B @ feedback).real))


def _fastest_gravity_pair(model: Model, theta, falling: float, zeta: float | None):
    """(bandwidth Hz, zeta, decay 1/s): of GRAVITY_BANDWIDTHS x falling and ZETA_CANDIDATES (or
    the given zeta), the pair whose linearised loop decays fastest (joint_pd_decay_rate)."""
    from flexarm.linear.state_space import linearize

    lin = linearize(model, theta, equilibrium="gravity")
    zetas = ZETA_CANDIDATES if zeta is None else (zeta,)
    pairs = [(factor * falling, z) for factor in GRAVITY_BANDWIDTHS for z in zetas]
    decay = [joint_pd_decay_rate(model, theta, *joint_pd_gains(model, theta, f, z), lin=lin)
             for f, z in pairs]
    best = int(np.argmax(decay))
    return (*pairs[best], decay[best])


def default_joint_pd_gains(model: Model, theta, bandwidth_hz: float | None = None,
                           zeta: float | None = None) -> Gains:
    """Joint PD gains that respect the arm: :func:`joint_pd_gains` with, where not given, the
    bandwidth at ``MODE_FRACTION`` of the first joints-locked flexible mode at theta (at most
    ``MAX_DEFAULT_BANDWIDTH_HZ``, which is also the bandwidth of an arm without flexible modes)
    and ``zeta = DEFAULT_ZETA``; where gravity needs more (``GRAVITY_MARGIN`` x
    :func:`gravity_frequency` above that bandwidth): for a rigid arm, that; for a flexible one,
    the pair of ``GRAVITY_BANDWIDTHS`` x the gravity frequency and ``ZETA_CANDIDATES`` whose
    linearised loop decays fastest (:func:`joint_pd_decay_rate`).

    A joint PD much faster than the locked mode clamps the joints: the links then ring at that
    mode with nothing to damp them (Damaren's arm, locked mode 0.35 Hz, under 2 Hz bends by 43 %
    and rings 0.4 m after the move). An octave below it the joints follow the links' motion and
    their damping reaches the modes. But under gravity the PD's stiffness must also dominate
    gravity's destabilising stiffness, or the arm falls (Morris & Madani's); the damping that
    then reaches the links is found from the linearised loop. ``Gains.rule`` says which of
    these applied.
    """
    theta = _theta(model, theta)
    if bandwidth_hz is not None:
        return joint_pd_gains(model, theta, bandwidth_hz, DEFAULT_ZETA if zeta is None else zeta)
    locked = mode_frequencies_hz(model, theta, joints="locked") if model.nq > model.n_links \
        else np.zeros(0)
    if locked.size == 0:
        bandwidth_hz = MAX_DEFAULT_BANDWIDTH_HZ
        rule = f"no flexible modes: {MAX_DEFAULT_BANDWIDTH_HZ:g} Hz"
    else:
        bandwidth_hz = min(MODE_FRACTION * locked[0], MAX_DEFAULT_BANDWIDTH_HZ)
        rule = (f"bandwidth = min({MODE_FRACTION:g} x the first joints-locked mode "
                f"{locked[0]:.4g} Hz, {MAX_DEFAULT_BANDWIDTH_HZ:g} Hz) at the gain configuration")
    chosen_zeta = DEFAULT_ZETA if zeta is None else zeta
    falling = gravity_frequency(model, theta)
    if GRAVITY_MARGIN * falling > bandwidth_hz and locked.size == 0:
        bandwidth_hz = GRAVITY_MARGIN * falling
        rule = (f"bandwidth = {GRAVITY_MARGIN:g} x the gravity frequency {falling:.4g} Hz at the "
                f"gain configuration, above [{rule}]: a slower PD loses the arm to gravity")
    elif GRAVITY_MARGIN * falling > bandwidth_hz:
        bandwidth_hz, chosen_zeta, decay = _fastest_gravity_pair(model, theta, falling, zeta)
        rule = (f"bandwidth = {bandwidth_hz / falling:g} x the gravity frequency {falling:.4g} Hz"
                f" and zeta = {chosen_zeta:g}: of {', '.join(f'{m:g}' for m in GRAVITY_BANDWIDTHS)}"
                f" x and zeta {', '.join(f'{z:g}' for z in (ZETA_CANDIDATES if zeta is None else (zeta,)))},"
                f" the pair whose closed loop linearised at the gain configuration (flexible "
                f"links included) decays fastest ({decay:.3g} 1/s), above [{rule}]: a slower PD "
                f"loses the arm to gravity, and a stiffer one clamps the joints so that their "
                f"damping does not reach the links")
    gains = joint_pd_gains(model, theta, bandwidth_hz, chosen_zeta)
    return replace(gains, rule=f"{rule}; {gains.rule}")


def joint_stiffness(model: Model, theta, gains: Gains) -> tuple[np.ndarray, np.ndarray]:
    """Linearised joint-space stiffness and damping ``(J^T K_p J, J^T K_d J)`` a mu-tip PD puts on the
    undeformed arm at theta (for joint PD gains: ``(K_p, K_d)`` themselves)."""
    if gains.kind != "mu-tip":
        return np.asarray(gains.Kp), np.asarray(gains.Kd)
    J, _ = end_effector_jacobians(model, _undeformed(model, theta))
    return J.T @ gains.Kp @ J, J.T @ gains.Kd @ J


def rigid_closed_loop_poles(model: Model, theta, gains: Gains) -> np.ndarray:
    """Poles (rad/s, complex, sorted by magnitude) of the rigid arm under the PD at theta:
    ``M_thth s^2 + K_d,joint s + K_p,joint = 0`` with the stiffness of :func:`joint_stiffness`."""
    M = joint_inertia(model, theta)
    Kp, Kd = joint_stiffness(model, theta, gains)
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Kp, -Minv @ Kd]])
    poles = np.linalg.eigvals(A)
    return poles[np.argsort(np.abs(poles), kind="stable")]
