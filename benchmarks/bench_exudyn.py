"""flexarm beside Exudyn (a peer multibody code) on two cases (prints; not a test).

1. The spin-up beam.

Kane, Ryan & Banerjee's spin-up beam (docs: /work/shared/REFERENCES.md; l = 10 m, EI = 1.4e4,
EA = 2.8e7, rho A = 1.2 kg/m, hub angle prescribed to 6 rad/s in 15 s, 20 s simulated):

- flexarm: the assumed-mode model with geometric stiffening (3 clamped-free modes, the joint
  prescribed), default integrator settings (method 'auto', rtol 3e-6);
- Exudyn: geometrically exact 2D Reissner beams (ObjectBeamGeometricallyExact2D, 8 elements,
  its default implicit generalised-alpha at h = 0.01 s), the root node's position held and its
  rotation prescribed by coordinate constraints (the angle from a Python user function).

Accuracy: the tip's deflection transverse to the hub's frame, every 0.05 s, against a
converged reference, a tight flexarm run (8 modes, DP5 at rtol 1e-11) whose distance to
Exudyn's finer model (16 elements, h = 0.005 s) is printed too (the two formulations differ by
the beam's axial stretch and shear, which the assumed-mode model leaves out).

Times: the solver alone (CPU, in this process, warm) and the whole process warm (a fresh
Python that imports, builds and runs the case, with one BLAS thread for either code; wall and
CPU of the child, min of 2; flexarm's Numba cache filled by a first run). The machine is shared: ratios come from one run. The L
shape is also timed as the command ``flexarm simulate`` runs it (COMMAND: the console script's
process, which leaves without the interpreter's teardown; rows every 1 ms).

2. Damaren's L shape under flexarm's default joint PD (bundled damaren1998; cycloid 0 ->
(90, 90) deg in 5 s, 10 s simulated): the same two-link arm in Exudyn, each link a chain of
geometrically exact beams, joint 2 pinning link 2's root node to link 1's tip node, the rotors
and tip bodies on the end nodes, and the same PD law and feedforward (gains and rigid inverse
dynamics from flexarm, as a generic second-order object on the joint nodes). Before the motions
are compared, the conventions are checked three ways: the static sag of the straight arm,
joints held, under a small gravity (linear beam theory in closed form), the joints-locked
natural frequencies (beside the tests' independent finite-element model), and the joint angles
at the end (flexarm's theta_2 is measured from link 1's tip tangent). Accuracy: the end
effector's largest distance, every 10 ms, from a converged flexarm run (8 segments per link,
rtol 1e-9), to which Exudyn converges with elements.

Run: .venv/bin/python benchmarks/bench_exudyn.py      (needs the 'peer' extra: pip install exudyn)
"""

import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

LENGTH, EI, EA, RHO_A = 10.0, 1.4e4, 2.8e7, 1.2
RHO_I = RHO_A / 4e-4 * 2e-7          # rho I of the 4e-4 m^2, 2e-7 m^4 section
T_END, DT_OUT = 20.0, 0.05
SPIN_UP_BEAM = f"""
name = "spin-up beam"
[[link]]
length = {LENGTH}
EI = {EI}
mass = {RHO_A * LENGTH}
modes = MODES
"""


def hub_angle(t: float) -> float:
    """Kane, Ryan & Banerjee's spin-up law (rad)."""
    if t <= 15.0:
        return 0.4 * (t * t / 2 + (15 / (2 * np.pi)) ** 2 * (np.cos(2 * np.pi * t / 15) - 1))
    return 6.0 * t - 45.0


def flexarm_run(modes: int = 3, **options):
    """(t, tip deflection, solver CPU s) of flexarm's model."""
    from flexarm.arm.spec import loads_arm
    from flexarm.engine.model import build_model
    from flexarm.sim.simulate import simulate
    from flexarm.sim.trajectory import JointTrajectory

    model = build_model(loads_arm(SPIN_UP_BEAM.replace("MODES", str(modes))))
    spin = JointTrajectory("spinup", np.zeros(1), np.array([6.0]), 15.0)
    run = simulate(model, spin, t_end=T_END, dt_out=DT_OUT, prescribed=[0], **options)
    return run.t, transverse(run.tip_xy[:, 0], run.theta[:, 0]), run.meta["cpu_s"]


def transverse(tip_xy: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """The tip's displacement normal to the hub's frame (m), (nt,)."""
    return -tip_xy[:, 0] * np.sin(angle) + tip_xy[:, 1] * np.cos(angle)


def exudyn_run(elements: int = 8, step: float = 0.01):
    """(t, tip deflection, solver CPU s) of Exudyn's geometrically exact beam."""
    import exudyn as exu
    from exudyn.itemInterface import (CoordinateConstraint, MarkerNodeCoordinate,
                                      NodePointGround, NodeRigidBody2D,
                                      ObjectBeamGeometricallyExact2D, SensorNode)

    mbs = exu.SystemContainer().AddSystem()
    nodes = [mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[LENGTH * i / elements, 0, 0]))
             for i in range(elements + 1)]
    for a, b in zip(nodes, nodes[1:]):
        mbs.AddObject(ObjectBeamGeometricallyExact2D(
            nodeNumbers=[a, b], length=LENGTH / elements, massPerLength=RHO_A,
            crossSectionInertia=RHO_I, bendingStiffness=EI, axialStiffness=EA,
            shearStiffness=EA))
    ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=mbs.AddNode(NodePointGround()),
                                                coordinate=0))
    for coordinate in range(3):   # x = y = 0 at the hub; the root's rotation prescribed
        root = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nodes[0], coordinate=coordinate))
        offset = (lambda mbs, t, item, value: hub_angle(t)) if coordinate == 2 else 0
        mbs.AddObject(CoordinateConstraint(markerNumbers=[ground, root],
                                           offsetUserFunction=offset))
    tip = mbs.AddSensor(SensorNode(nodeNumber=nodes[-1], storeInternal=True,
                                   outputVariableType=exu.OutputVariableType.Position))
    cpu = solve_exudyn(mbs, T_END, step, DT_OUT)
    rows = mbs.GetSensorStoredData(tip)
    angle = np.array([hub_angle(t) for t in rows[:, 0]])
    return rows[:, 0], transverse(rows[:, 1:3], angle), cpu



def solve_exudyn(mbs, t_end: float, step: float, dt_out: float, newton_rtol: float | None = None) -> float:
    """Assemble and run Exudyn's default implicit generalised-alpha at a fixed ``step`` (modified
    Newton; its relative tolerance ``newton_rtol`` where given), sensors every ``dt_out``;
    returns the solver's CPU time (s)."""
    import exudyn as exu

    mbs.Assemble()
    settings = exu.SimulationSettings()
    settings.timeIntegration.numberOfSteps = int(round(t_end / step))
    settings.timeIntegration.endTime = t_end
    settings.timeIntegration.verboseMode = 0
    settings.timeIntegration.newton.useModifiedNewton = True
    if newton_rtol is not None:
        settings.timeIntegration.newton.relativeTolerance = newton_rtol
    settings.solution.file.write = False
    settings.solution.sensors.writePeriod = dt_out
    started = time.process_time()
    mbs.SolveDynamic(settings)
    return time.process_time() - started


# --------------------------------------------------------------------------------------------
# Damaren's L shape under the default joint PD
# --------------------------------------------------------------------------------------------
# Damaren 1998 Table 1 (the bundled damaren1998): two identical links l = 0.5 m, EI = 1 N m^2,
# 0.1 kg, a 1 kg / 1e-3 kg m^2 body at each tip, a 1e-3 kg m^2 rotor at each joint (turning
# with the link it drives); horizontal plane. The manoeuvre of docs/simulation.md's defaults
# table: cycloid 0 -> (90, 90) deg in 5 s, 10 s simulated, flexarm's default joint PD (its gains
# and the rigid arm's inverse dynamics along the reference, the same in both codes)
D_LENGTH, D_EI, D_RHO_A = 0.5, 1.0, 0.2
D_TIP_MASS, D_TIP_INERTIA, D_ROTOR = 1.0, 1e-3, 1e-3
# Exudyn's Reissner beam also stretches and shears; flexarm's links do neither: EA = GA
# = 1e5 N puts those modes above 1 kHz (the static axial strain under the tip loads is below
# 1e-5), and rho I = 1e-9 kg m (a 0.1 mm thick strip) leaves out the section's rotary inertia as
# the Euler-Bernoulli links do
D_EA, D_RHO_I = 1e5, 1e-9
# Newton's relative tolerance: at Exudyn's default 1e-8 the stiff axial terms keep Newton from
# converging from 8 elements on, and the adaptive step falls to ~0.6 ms (17,000 steps for 2 s);
# at 1e-6 the 10 ms steps hold, and halving the step changes the end effector by 2e-5 m
NEWTON_RTOL = 1e-6
D_T_END, D_DT_OUT = 10.0, 0.01
D_TO_DEG = (90.0, 90.0)
D_GRAVITY_CHECK = 0.01          # m/s^2: a gravity small enough for the sag to stay linear
CONTROL_FILE = Path(tempfile.gettempdir()) / "flexarm_bench_exudyn_damaren.npz"


def damaren_model(modes: int | None = None, segments: int = 1, gravity=(0.0, 0.0)):
    """flexarm's model of the bundled damaren1998, with the given modes and segments per link."""
    from flexarm.arm.examples import load_example
    from flexarm.engine.model import build_model

    spec = load_example("damaren1998")
    links = tuple(replace(link, segments=segments, modes=modes or link.modes)
                  for link in spec.links)
    return build_model(replace(spec, links=links, gravity=tuple(gravity)))


def damaren_plan(model, gains=None):
    """The L shape's plan (flexarm's default joint PD, or the given (Kp, Kd))."""
    from flexarm.control.plan import plan_run

    kp, kd = (None, None) if gains is None else gains
    return plan_run(model, profile="cycloidal", to=np.radians(D_TO_DEG), duration=5.0,
                    t_end=D_T_END, controller="joint-pd", kp=kp, kd=kd, dt_out=D_DT_OUT)


def damaren_control():
    """(Kp, Kd, times, f): the default joint PD's gains and its time-only part
    ``f = tau_inv + Kp theta_d + Kd theta_d'`` (every 1 ms), so that ``tau = f - Kp theta - Kd
    theta'``; written to CONTROL_FILE for Exudyn's process."""
    from flexarm.control.feedforward import reference_samples, rigid_inverse_dynamics

    plan = damaren_plan(damaren_model())
    Kp, Kd = plan.controller.Kp, plan.controller.Kd
    times = np.arange(0.0, D_T_END + 5e-4, 1e-3)
    theta, rate, _ = reference_samples(plan.trajectory, times)
    inverse = rigid_inverse_dynamics(damaren_model(), plan.trajectory, times)(times)
    f = inverse + theta @ Kp.T + rate @ Kd.T
    np.savez(CONTROL_FILE, Kp=Kp, Kd=Kd, times=times, f=f)
    return Kp, Kd, times, f


def damaren_flexarm(modes: int | None = None, segments: int = 1, **options):
    """(t, end effector (nt, 2), joints (nt, 2), solver CPU s) of flexarm under the default
    model's gains (more modes or segments change the locked mode the default gains follow)."""
    control = np.load(CONTROL_FILE)
    model = damaren_model(modes, segments)
    plan = damaren_plan(model, (control["Kp"], control["Kd"]))
    from flexarm.sim.simulate import simulate

    run = simulate(model, plan.trajectory, plan.controller, **dict(plan.settings, **options))
    return run.t, run.end_effector_xy, run.theta, run.meta["cpu_s"]


def _exudyn_arm(elements: int, locked: bool = False, gravity: float = 0.0):
    """Exudyn's Damaren arm: each link ``elements`` geometrically exact 2D beams along x, the
    bodies on the root and tip nodes, joint 1 pins link 1's root node to the ground and joint 2
    pins link 2's root node to link 1's tip node (their rotations free: theta_2 is link 2's
    root rotation less link 1's tip rotation, flexarm's convention, joint 2 on link 1's tip
    tangent). ``locked``: both rotations held too. ``gravity`` (m/s^2, -y) as nodal loads.
    Returns (system container, mbs, (root 1, tip 1, root 2, tip 2) node numbers)."""
    import exudyn as exu
    from exudyn.itemInterface import (CoordinateConstraint, LoadCoordinate, MarkerNodeCoordinate,
                                      NodePointGround, NodeRigidBody2D, ObjectRigidBody2D,
                                      ObjectBeamGeometricallyExact2D)

    container = exu.SystemContainer()
    mbs = container.AddSystem()
    piece = D_LENGTH / elements
    links = []
    for i in range(2):
        nodes = [mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[i * D_LENGTH + k * piece, 0, 0]))
                 for k in range(elements + 1)]
        for a, b in zip(nodes, nodes[1:]):
            mbs.AddObject(ObjectBeamGeometricallyExact2D(
                nodeNumbers=[a, b], length=piece, massPerLength=D_RHO_A, crossSectionInertia=D_RHO_I,
                bendingStiffness=D_EI, axialStiffness=D_EA, shearStiffness=D_EA))
        links.append(nodes)
    ends = (links[0][0], links[0][-1], links[1][0], links[1][-1])
    bodies = ((0.0, D_ROTOR), (D_TIP_MASS, D_TIP_INERTIA), (0.0, D_ROTOR), (D_TIP_MASS, D_TIP_INERTIA))
    for node, (mass, inertia) in zip(ends, bodies):
        mbs.AddObject(ObjectRigidBody2D(mass=mass, inertia=inertia, nodeNumber=node))

    def marker(node, coordinate):
        return mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=coordinate))

    ground = marker(mbs.AddNode(NodePointGround()), 0)
    held = (0, 1, 2) if locked else (0, 1)
    for coordinate in held:
        mbs.AddObject(CoordinateConstraint(markerNumbers=[ground, marker(ends[0], coordinate)]))
        mbs.AddObject(CoordinateConstraint(markerNumbers=[marker(ends[1], coordinate),
                                                          marker(ends[2], coordinate)]))
    for nodes in links if gravity else ():
        for k, node in enumerate(nodes):
            mass = piece * D_RHO_A * (0.5 if k in (0, elements) else 1.0)
            mass += D_TIP_MASS if k == elements else 0.0
            mbs.AddLoad(LoadCoordinate(markerNumber=marker(node, 1), load=-mass * gravity))
    return container, mbs, ends


def _add_joint_pd(mbs, ends, Kp, Kd, times, f):
    """The joint PD ``tau = f(t) - Kp theta - Kd theta'`` as a generic second-order object on
    the three nodes (root 1, tip 1, root 2): theta = S q with theta_1 = q[2], theta_2 = q[8] - q[5],
    stiffness S^T Kp S and damping S^T Kd S (implicit in Exudyn's Newton), force S^T f(t)."""
    from exudyn.itemInterface import ObjectGenericODE2

    S = np.zeros((2, 9))
    S[0, 2], S[1, 8], S[1, 5] = 1.0, 1.0, -1.0

    def force(mbs, t, item, q, q_t):
        return list(S.T @ np.array([np.interp(t, times, f[:, 0]), np.interp(t, times, f[:, 1])]))

    mbs.AddObject(ObjectGenericODE2(nodeNumbers=list(ends[:3]), massMatrix=np.zeros((9, 9)),
                                    stiffnessMatrix=S.T @ Kp @ S, dampingMatrix=S.T @ Kd @ S,
                                    forceUserFunction=force))


def damaren_exudyn(elements: int = 4, step: float = 0.01):
    """(t, end effector (nt, 2), joints (nt, 2), solver CPU s) of Exudyn's model under the same
    joint PD (read from CONTROL_FILE), implicit generalised-alpha at a fixed step."""
    import exudyn as exu
    from exudyn.itemInterface import SensorNode

    control = np.load(CONTROL_FILE)
    container, mbs, ends = _exudyn_arm(elements)
    _add_joint_pd(mbs, ends, control["Kp"], control["Kd"], control["times"], control["f"])
    kinds = [exu.OutputVariableType.Coordinates] * 3 + [exu.OutputVariableType.Position]
    sensors = [mbs.AddSensor(SensorNode(nodeNumber=node, storeInternal=True, outputVariableType=kind))
               for node, kind in zip(ends, kinds)]
    cpu = solve_exudyn(mbs, D_T_END, step, D_DT_OUT, NEWTON_RTOL)
    root1, tip1, root2, tip2 = (mbs.GetSensorStoredData(s) for s in sensors)
    joints = np.column_stack([root1[:, 3], root2[:, 3] - tip1[:, 3]])   # (t, x, y, phi) rows
    return tip2[:, 0], tip2[:, 1:3], joints, cpu


def damaren_sag_beam_theory(gravity: float) -> tuple[float, float]:
    """(link 1 tip, end effector) sag (m, downwards) of the straight arm with its joints held,
    from linear beam theory: link 1 a cantilever under its own weight, the tip load of its body,
    link 2 and link 2's body, and link 2's moment; link 2 a cantilever on link 1's tip tangent."""
    l, q = D_LENGTH, D_RHO_A * gravity
    tip_force = (2 * D_TIP_MASS + D_RHO_A * l) * gravity
    tip_moment = (D_RHO_A * l * l / 2 + D_TIP_MASS * l) * gravity
    sag1 = (tip_force * l ** 3 / 3 + tip_moment * l ** 2 / 2 + q * l ** 4 / 8) / D_EI
    slope1 = (tip_force * l ** 2 / 2 + tip_moment * l + q * l ** 3 / 6) / D_EI
    sag2 = (D_TIP_MASS * gravity * l ** 3 / 3 + q * l ** 4 / 8) / D_EI
    return sag1, sag1 + slope1 * l + sag2


def damaren_sag_flexarm(gravity: float, modes: int | None = None, segments: int = 1):
    """(link 1 tip, end effector) sag (m) of flexarm's static equilibrium, joints at 0."""
    from flexarm.engine.kinematics import tip_positions
    from flexarm.linear import static_equilibrium

    model = damaren_model(modes, segments, gravity=(0.0, -gravity))
    tips = tip_positions(model, static_equilibrium(model, np.zeros(2)))
    return -tips[0, 1], -tips[1, 1]


def damaren_sag_exudyn(gravity: float, elements: int):
    """(link 1 tip, end effector) sag (m) of Exudyn's static solution, joints locked at 0."""
    import exudyn as exu

    container, mbs, ends = _exudyn_arm(elements, locked=True, gravity=gravity)
    mbs.Assemble()
    settings = exu.SimulationSettings()
    settings.staticSolver.verboseMode = 0
    settings.solution.file.write = False
    mbs.SolveStatic(settings)
    return tuple(-mbs.GetNodeOutput(ends[k], exu.OutputVariableType.Position)[1] for k in (1, 3))


def damaren_frequencies_exudyn(elements: int, count: int = 2) -> np.ndarray:
    """The lowest joints-locked natural frequencies (Hz) of Exudyn's arm, straight."""
    container, mbs, ends = _exudyn_arm(elements, locked=True)
    mbs.Assemble()
    return np.asarray(mbs.ComputeODE2Eigenvalues(convert2Frequencies=True)[0][:count])


def damaren_frequencies_flexarm(modes: int | None = None, segments: int = 1, count: int = 2):
    """flexarm's lowest joints-locked natural frequencies (Hz), straight."""
    from flexarm.linear.modal import modes as vibration_modes

    model = damaren_model(modes, segments)
    return vibration_modes(model, np.zeros(2), joints="locked").frequencies_hz[:count]


def damaren_frequencies_fe(count: int = 2) -> np.ndarray:
    """The same from the tests' independent Euler-Bernoulli finite-element model (48 Hermite
    elements per link, tests/reference/fe_frame.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from reference.fe_frame import arm_frequencies_hz

    link = dict(length=D_LENGTH, EI=D_EI, mass=D_RHO_A * D_LENGTH, tip_mass=D_TIP_MASS,
                tip_inertia=D_TIP_INERTIA, rotor_inertia=D_ROTOR, gear_ratio=1.0)
    return arm_frequencies_hz([link, link], np.zeros(2), "locked", elements=48)[:count]


def whole_process(*case: str, repeats: int = 2) -> tuple[float, float]:
    """(wall s, CPU s) of a fresh Python running one case (PROCESSES), min of ``repeats``; a
    first process before, and the native libraries it leaves to build aside (flexarm.native)."""
    argv = [sys.executable, __file__, "--process", *case]
    settle(argv)
    return child_times(argv, repeats)


def settle(argv: list) -> None:
    """Run ``argv`` once and wait for the native libraries its end starts building."""
    from flexarm.native import wait_for_builds

    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
    wait_for_builds()


COMMAND = ["simulate", "damaren1998", "--trajectory", "cycloidal", "--to", "90,90deg",
           "--duration", "5", "--t-end", "10", "--json"]
"""The L shape as ``flexarm simulate`` runs it (its defaults: 1 segment, rows every 1 ms)."""


def child_times(argv: list, repeats: int = 2) -> tuple[float, float]:
    """(wall s, CPU s) of the process ``argv``, min of ``repeats``. Every child, flexarm's and
    Exudyn's, runs with one BLAS thread (OPENBLAS_NUM_THREADS=1, what the ``flexarm`` program
    sets for itself): OpenBLAS's idle threads would add about 0.1 s of CPU to each."""
    walls, cpus = [], []
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL,
                       env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
        walls.append(time.perf_counter() - started)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return min(walls), min(cpus)


# what a child process runs: name -> (function, its one integer argument's keyword)
PROCESSES = {"flexarm": (flexarm_run, "modes"), "exudyn": (exudyn_run, "elements"),
             "damaren-flexarm": (damaren_flexarm, "segments"),
             "damaren-exudyn": (damaren_exudyn, "elements")}


def error_against(reference, run) -> float:
    """Largest |deflection - reference| on the common 0.05 s rows (m)."""
    t_ref, v_ref = reference[:2]
    return float(np.abs(np.interp(t_ref, run[0], run[1]) - v_ref).max())


def end_effector_error(reference, run) -> float:
    """Largest distance (m) of run's end effector from the reference's, on the reference's rows
    (Exudyn's sensor rows are interpolated: their times are not exactly the 10 ms grid)."""
    xy = np.column_stack([np.interp(reference[0], run[0], run[1][:, k]) for k in range(2)])
    return float(np.linalg.norm(xy - reference[1], axis=1).max())


def print_rows(rows, t_end: float, error_name: str) -> None:
    """One line per model: accuracy, solver CPU and whole-process times."""
    print(f"{'model':>36} {error_name:>10} {'solver CPU s':>13} {'x real':>7} "
          f"{'process wall s':>15} {'process CPU s':>14} {'x real':>7}")
    for label, error, solver, (wall, cpu) in rows:
        print(f"{label:>36} {error:10.1e} {solver:13.4f} {t_end / solver:7.0f} {wall:15.2f} "
              f"{cpu:14.2f} {t_end / cpu:7.1f}")


def print_ratio(ours, theirs, what: str) -> None:
    """flexarm's speed-up over Exudyn between two rows of print_rows."""
    (_, _, a, (wall_a, cpu_a)), (_, _, b, (wall_b, cpu_b)) = ours, theirs
    print(f"flexarm faster ({what}): solver {b / a:.1f}x, whole process {wall_b / wall_a:.2f}x "
          f"(wall), {cpu_b / cpu_a:.2f}x (CPU)")


def spin_up_case() -> None:
    """The spin-up beam: reference, accuracy and times."""
    print(f"== spin-up beam, {T_END:g} s")
    reference = flexarm_run(modes=8, method="dopri5", rtol=1e-11, atol=1e-13)
    fine = exudyn_run(elements=16, step=0.005)
    print(f"reference: flexarm 8 modes, DP5 rtol 1e-11: peak tip deflection "
          f"{np.abs(reference[1]).max():.4f} m; Exudyn 16 elements, h = 5 ms, differs by "
          f"{error_against(reference, fine):.1e} m")
    flexarm_run()                          # fills the Numba cache
    ours, theirs = flexarm_run(), exudyn_run()
    rows = [("flexarm (3 modes, defaults)", error_against(reference, ours), ours[2],
             whole_process("flexarm", "3")),
            ("Exudyn (8 GE beams, h = 10 ms)", error_against(reference, theirs), theirs[2],
             whole_process("exudyn", "8"))]
    print_rows(rows, T_END, "tip err m")
    print_ratio(*rows, "3 modes against 8 elements")


def damaren_checks() -> None:
    """Conventions before motions: static sag, locked frequencies, both against theory."""
    g = D_GRAVITY_CHECK
    print(f"static sag of the straight arm, joints held, gravity {g:g} m/s^2 "
          f"(link 1 tip, end effector, mm):")
    sags = [("beam theory (closed form)", damaren_sag_beam_theory(g)),
            ("flexarm 2 modes (default)", damaren_sag_flexarm(g)),
            ("flexarm 3 modes x 4 segments", damaren_sag_flexarm(g, 3, 4))]
    sags += [(f"Exudyn {n} elements", damaren_sag_exudyn(g, n)) for n in (4, 8, 16)]
    for label, (sag1, sag2) in sags:
        print(f"  {label:>30}: {1e3 * sag1:.5f}  {1e3 * sag2:.5f}")
    print("joints-locked natural frequencies of the straight arm (Hz):")
    frequencies = [("finite elements (tests/reference)", damaren_frequencies_fe()),
                   ("flexarm 2 modes (default)", damaren_frequencies_flexarm()),
                   ("flexarm 3 modes x 4 segments", damaren_frequencies_flexarm(3, 4))]
    frequencies += [(f"Exudyn {n} elements", damaren_frequencies_exudyn(n)) for n in (4, 8, 16)]
    for label, values in frequencies:
        print(f"  {label:>33}: " + "  ".join(f"{f:.5f}" for f in values))


def damaren_case() -> None:
    """Damaren's L shape under the default joint PD: checks, convergence, accuracy and times."""
    print(f"== Damaren L shape, default joint PD, {D_T_END:g} s")
    Kp, Kd, _, _ = damaren_control()
    print(f"gains (flexarm's default for the arm): Kp = {np.round(Kp, 4).tolist()} N m/rad, "
          f"Kd = {np.round(Kd, 4).tolist()} N m s/rad")
    damaren_checks()
    reference = damaren_flexarm(segments=8, method="dopri5", rtol=1e-9, atol=1e-12)
    print(f"reference: flexarm 2 modes x 8 segments, DP5 rtol 1e-9; joints at 10 s "
          f"{np.degrees(reference[2][-1]).round(4).tolist()} deg")
    print("convergence (end-effector error against the reference, m; solver CPU s):")
    for segments in (1, 2, 4):
        run = damaren_flexarm(segments=segments)
        print(f"  flexarm {segments} segment(s), defaults: {end_effector_error(reference, run):.2e}"
              f"  {run[3]:.3f}")
    for elements, step in ((2, 0.01), (4, 0.01), (8, 0.01), (8, 0.005), (16, 0.01)):
        run = damaren_exudyn(elements, step)
        print(f"  Exudyn {elements} elements, h = {1e3 * step:g} ms: "
              f"{end_effector_error(reference, run):.2e}  {run[3]:.3f}; joints at 10 s "
              f"{np.degrees(run[2][-1]).round(4).tolist()} deg")
    cases = [("flexarm (1 segment, defaults)", damaren_flexarm(), ("damaren-flexarm", "1")),
             ("flexarm (2 segments, defaults)", damaren_flexarm(segments=2),
              ("damaren-flexarm", "2")),
             ("Exudyn (4 GE beams, h = 10 ms)", damaren_exudyn(4), ("damaren-exudyn", "4")),
             ("Exudyn (8 GE beams, h = 10 ms)", damaren_exudyn(8), ("damaren-exudyn", "8"))]
    rows = [(label, end_effector_error(reference, run), run[3], whole_process(*case))
            for label, run, case in cases]
    print_rows(rows, D_T_END, "EE err m")
    print_ratio(rows[1], rows[3], "2 segments against 8 elements, nearest in accuracy")
    print_ratio(rows[0], rows[2], "the defaults: 1 segment against 4 elements")
    command = [sys.executable, "-c", "from flexarm.cli.main import run; run()", *COMMAND]
    settle(command)
    wall, cpu = child_times(command)
    print(f"the command, flexarm {' '.join(COMMAND)}: whole process wall {wall:.2f} s, CPU "
          f"{cpu:.2f} s ({D_T_END / cpu:.1f}x real time); against Exudyn 4 / 8 elements "
          f"{rows[2][3][1] / cpu:.2f}x / {rows[3][3][1] / cpu:.2f}x (CPU)")


def main() -> None:
    try:
        import exudyn
    except ImportError:
        print("bench_exudyn: Exudyn is not installed (pip install 'flexarm[peer]'); skipped")
        return
    print(f"Exudyn {exudyn.__version__}; CPU times are time.process_time, processes warm "
          f"(flexarm's Numba cache filled and its native libraries built), min of 2")
    spin_up_case()
    damaren_case()


if __name__ == "__main__":
    if "--process" in sys.argv:
        function, keyword = PROCESSES[sys.argv[-2]]
        function(**{keyword: int(sys.argv[-1])})
    else:
        main()
