"""The controller of a simulation: feedforward, in-loop rigid inverse dynamics and one feedback
law, as a frozen description that :meth:`Controller.pack` hands to the compiled loop."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm.engine.layout import FLINK_COLUMNS, GLOB_SIZE, ILINK_COLUMNS
from flexarm.engine.model import Model, make_data
from flexarm.engine.spatial_model import SpatialModel
from flexarm.errors import OptionError
from flexarm.jit import short_hash
from flexarm.sim.closed_loop import FEEDBACKS, ControlArgs, RigidArm, feedback_law

__all__ = ["Controller", "FEEDBACKS", "arm_fingerprint"]


def arm_fingerprint(model: Model) -> str:
    """Names the rigid-body arm a controller was designed for: its name and a digest of what its
    gains and feedforward depend on (lengths, masses, tip bodies, motors, payload, gravity; not
    the modes, so that a controller designed on a model with fewer modes runs the full one)."""
    spec = model.spec
    rigid = [(l.length, l.mass, l.tip, l.motor) for l in spec.links] + [spec.payload, spec.gravity]
    digest = short_hash(repr(rigid))
    return f"{spec.name or 'an unnamed arm'} [{model.n_links} links, {digest}]"


@dataclass(frozen=True)
class Controller:
    """Joint torques ``tau = tau_ff(t) + feedback``.

    feedforward : (times (k,), torques (k, n)) table, linearly interpolated (zero if None).
    inverse_dynamics : a rigid Model (``flexarm.control.rigid_model``) whose inverse dynamics
        along the reference, with gravity, is added to the torque (Damaren's ``tau_inv``),
        evaluated in the compiled loop: exact and as smooth as the reference (a sampled table
        is only piecewise linear, which costs high-order integrators steps at tight tolerance).
    feedback : 'none', 'joint-pd' (``Kp (theta_d - theta) + Kd (theta_d' - theta')`` plus the
        gravity torque of the undeformed arm when ``gravity_compensation``), or 'mu-tip'
        (Damaren 1998 eq. 39: ``-J_theta(theta, 0)^T [Kd (rho_mu' - rho_d') + Kp (rho_mu - rho_d)]``
        with ``rho_mu = mu rho + (1 - mu) F(theta, 0)``).
    Kp, Kd : (n, n) joint-space gains for 'joint-pd'; (2, 2) Cartesian gains for 'mu-tip'
        ((3, 3) on a spatial arm: the end effector's 3-D position).
    kind : the name of the controller this is (what :func:`flexarm.control.make_controller`
        built: 'none', 'torque-table', 'feedforward', 'joint-pd', 'mu-tip'), for the records.
    gains : how Kp and Kd were chosen (``flexarm.control.Gains.record()``: Kp, Kd,
        bandwidth_hz, zeta, rule), for the records; None for no feedback.
    arm : :func:`arm_fingerprint` of the arm it was designed for ('' for any arm):
        ``simulate`` refuses to run it on another.
    """

    feedback: str = "none"
    Kp: np.ndarray | None = None
    Kd: np.ndarray | None = None
    mu: float = 1.0
    gravity_compensation: bool = True
    feedforward: tuple | None = None
    inverse_dynamics: Model | None = None
    kind: str = ""
    gains: dict | None = None
    arm: str = ""

    @property
    def name(self) -> str:
        """The controller's kind as the user chose it (``kind``; else the feedback law, or
        'feedforward' / 'torque-table' for an open loop with torques)."""
        if self.kind:
            return self.kind
        if self.feedback != "none":
            return self.feedback
        if self.inverse_dynamics is not None:
            return "feedforward"
        return "torque-table" if self.feedforward is not None else "none"

    @property
    def feedforward_kind(self) -> str:
        """'rigid-inverse-dynamics' (in the loop), 'table' (interpolated) or 'none'."""
        if self.inverse_dynamics is not None:
            return "rigid-inverse-dynamics" + (" + table" if self.feedforward is not None else "")
        return "table" if self.feedforward is not None else "none"

    def __post_init__(self):
        if self.feedback not in FEEDBACKS:
            raise OptionError("feedback", self.feedback, f"expected one of {', '.join(FEEDBACKS)}")
        rigid = self.inverse_dynamics
        if rigid is not None and not (isinstance(rigid, (Model, SpatialModel))
                                      and rigid.nq == rigid.n_links):
            raise OptionError("inverse_dynamics", type(rigid).__name__,
                              "expected a rigid Model (flexarm.control.rigid_model)")

    def law_arrays(self, n: int, cartesian: int = 2) -> tuple:
        """(feedback index, Kp, Kd, mu, gravity_compensation, table times, table torques) for
        an arm of n joints (``cartesian``: the size of the mu-tip output, 2 planar, 3 spatial)."""
        size = cartesian if self.feedback == "mu-tip" else n
        gains = [self._gain(name, gain, size) for name, gain in (("Kp", self.Kp), ("Kd", self.Kd))]
        if self.feedforward is None:
            ff_t, ff_tau = np.zeros(1), np.zeros((1, n))
        else:
            ff_t, ff_tau = self._table(n)
        rigid = self.inverse_dynamics
        if rigid is not None and rigid.n_links != n:
            raise OptionError("inverse_dynamics", f"{rigid.n_links} joints", f"expected {n}")
        return (FEEDBACKS.index(self.feedback), gains[0], gains[1], float(self.mu),
                bool(self.gravity_compensation), ff_t, ff_tau)

    def pack(self, n: int) -> ControlArgs:
        """The law as the compiled loop reads it, for an arm of n joints."""
        rigid = self.inverse_dynamics
        law = self.law_arrays(n)
        # without inverse dynamics a placeholder of the same types keeps one compiled loop
        arm = RigidArm(np.zeros((0, ILINK_COLUMNS), np.int64), np.zeros((0, FLINK_COLUMNS)),
                       np.zeros(0), np.zeros(GLOB_SIZE), np.zeros(0)) if rigid is None else \
            RigidArm(*rigid.kernel_args, make_data(rigid).work)
        return ControlArgs(feedback_law(law[0]), *law[1:], rigid is not None, arm)

    @staticmethod
    def _gain(name: str, gain, size: int) -> np.ndarray:
        expected = f"expected {size} finite gains (or a {size}x{size} matrix)"
        try:
            # C order: the generated controller law reads the gains as row-major arrays
            gain = np.zeros((size, size)) if gain is None else np.array(gain, float, order="C")
        except (TypeError, ValueError):
            raise OptionError(name, repr(gain), expected) from None
        if gain.ndim == 1 and gain.size == size:
            gain = np.diag(gain)
        if gain.shape != (size, size) or not np.all(np.isfinite(gain)):
            raise OptionError(name, gain.tolist(), expected)
        return gain

    def _table(self, n: int):
        expected = f"expected (times (k,), torques (k, {n})) with finite values, times increasing"
        try:
            times = np.asarray(self.feedforward[0], float).reshape(-1)
            torques = np.asarray(self.feedforward[1], float).reshape(times.size, n)
        except (TypeError, ValueError, IndexError):
            raise OptionError("feedforward", "table", expected) from None
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(torques))
                and np.all(np.diff(times) > 0)):
            raise OptionError("feedforward", "table", expected)
        return times, torques
