"""Every closed list of choices flexarm accepts, in one place, importable without loading the
engine (so the command line can offer them in its help and still start fast)."""

from __future__ import annotations

__all__ = ["MODE_KINDS", "JOINT_KINDS", "JOINT_UNITS", "JOINT_EFFORT_UNITS", "MOTOR_MODELS",
           "PROFILES", "METHODS", "FEEDBACKS", "CONTROLLER_KINDS", "SHAPER_KINDS", "START_STATES",
           "ENGINES", "FEEDFORWARD_KINDS", "MODAL_METRICS", "RUN_METRICS", "SWEEP_METRICS", "DESIGNS",
           "REPRODUCE_TARGETS", "SPACES", "EQUILIBRIA", "SPATIAL_TASKS"]

MODE_KINDS = ("clamped-free", "clamped-tip", "pinned-free", "linear")
"""Assumed-mode bases of a link (:func:`flexarm.link.beam.make_basis`)."""

JOINT_KINDS = ("revolute", "prismatic")
"""Joints of a link (docs/arm-file.md): a revolute joint turns the link (coordinate in rad), a
prismatic joint slides it along the x axis of the frame it is mounted on (coordinate in m)."""

JOINT_UNITS = {"revolute": "rad", "prismatic": "m"}
"""The unit of each joint kind's coordinate."""

JOINT_EFFORT_UNITS = {"revolute": "N m", "prismatic": "N"}
"""The unit of each joint kind's effort: a torque for a revolute joint, a force for a slide."""

SPACES = ("planar", "spatial")
"""What an arm file describes: a planar arm (the default) or a spatial one (docs/spatial.md)."""

EQUILIBRIA = ("undeformed", "gravity")
"""Operating points of a linearisation: the undeformed arm (q_e = 0), or its static deflection
under gravity at fixed joint coordinates."""

SPATIAL_TASKS = ("position", "pose")
"""End-effector tasks of a spatial arm's J_alpha: the tip position, or its position and rotation."""

MOTOR_MODELS = ("complete", "approximate")
"""Rotor models: gyroscopic coupling kept (complete) or Bascetta's approximation."""

PROFILES = ("quintic", "step", "cycloidal", "spinup", "table", "hold")
"""Joint reference profiles (:class:`flexarm.sim.trajectory.JointTrajectory`)."""

METHODS = ("auto", "dopri5", "radau", "bdf")
"""Integrators of :func:`flexarm.sim.simulate.simulate` ('auto': Dormand-Prince that switches to
Radau where it detects stiffness, the default)."""

ENGINES = ("engine", "generated")
"""Forward dynamics of the closed loop: the engine's recursive kernels, or the arm's generated C
(:mod:`flexarm.codegen`)."""

FEEDBACKS = ("none", "joint-pd", "mu-tip")
"""Feedback laws compiled into the closed loop (:mod:`flexarm.sim.closed_loop`)."""

CONTROLLER_KINDS = ("none", "torque-table", "feedforward", "joint-pd", "mu-tip")
"""Controllers :func:`flexarm.control.make_controller` builds."""

FEEDFORWARD_KINDS = ("rigid", "none")
"""Feedforward of the joint-pd and mu-tip controllers: the rigid arm's inverse dynamics along the
reference (Damaren section 5), or none (the plain PD other codes run: the reference enters only
through its angles and rates in the feedback)."""

SHAPER_KINDS = ("zv", "zvd", "ei")
"""Input shapers (:mod:`flexarm.control.shaping`)."""

START_STATES = ("equilibrium", "undeformed")
"""Where a simulated arm starts: its static equilibrium under gravity, or undeformed links."""

MODAL_METRICS = ("frequencies", "j_alpha", "passivity_margin")
"""Sweep metrics of a modal analysis at each point (:mod:`flexarm.studies.sweep`)."""

RUN_METRICS = ("peak_tip_deflection", "final_error", "energy_error", "settling_time")
"""Sweep metrics of a simulated manoeuvre at each point (:mod:`flexarm.studies.sweep`)."""

SWEEP_METRICS = MODAL_METRICS + RUN_METRICS

DESIGNS = ("grid", "lhs")
"""Sweep designs: the full grid of every parameter's values, or a Latin hypercube sample."""

REPRODUCE_TARGETS = ("morris1995", "damaren1998", "bascetta", "all")
"""The seed papers ``flexarm reproduce`` redraws (:mod:`flexarm.studies.reproduce`)."""
