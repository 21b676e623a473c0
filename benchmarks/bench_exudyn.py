"""flexarm beside Exudyn (a peer multibody code) on the spin-up beam (prints; not a test).

Kane, Ryan & Banerjee's spin-up beam (docs: /work/shared/REFERENCES.md; l = 10 m, EI = 1.4e4,
EA = 2.8e7, rho A = 1.2 kg/m, hub angle prescribed to 6 rad/s in 15 s, 20 s simulated):

- flexarm: the assumed-mode model with geometric stiffening (3 clamped-free modes, the joint
  prescribed), default integrator settings (method 'auto', rtol 1e-6);
- Exudyn: geometrically exact 2D Reissner beams (ObjectBeamGeometricallyExact2D, 8 elements,
  its default implicit generalised-alpha at h = 0.01 s), the root node's position held and its
  rotation prescribed by coordinate constraints (the angle from a Python user function).

Accuracy: the tip's deflection transverse to the hub's frame, every 0.05 s, against a
converged reference, a tight flexarm run (8 modes, DP5 at rtol 1e-11) whose distance to
Exudyn's finer model (16 elements, h = 0.005 s) is printed too (the two formulations differ by
the beam's axial stretch and shear, which the assumed-mode model leaves out).

Times: the solver alone (CPU, in this process, warm) and the whole process warm (a fresh
Python that imports, builds and runs the case; wall and CPU of the child, min of 2; flexarm's
Numba cache filled by a first run). The machine is shared: ratios come from one run.

Run: .venv/bin/python benchmarks/bench_exudyn.py      (needs the 'peer' extra: pip install exudyn)
"""

import resource
import subprocess
import sys
import time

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
    mbs.Assemble()
    settings = exu.SimulationSettings()
    settings.timeIntegration.numberOfSteps = int(round(T_END / step))
    settings.timeIntegration.endTime = T_END
    settings.timeIntegration.verboseMode = 0
    settings.timeIntegration.newton.useModifiedNewton = True
    settings.solution.file.write = False
    settings.solution.sensors.writePeriod = DT_OUT
    started = time.process_time()
    mbs.SolveDynamic(settings)
    cpu = time.process_time() - started
    rows = mbs.GetSensorStoredData(tip)
    angle = np.array([hub_angle(t) for t in rows[:, 0]])
    return rows[:, 0], transverse(rows[:, 1:3], angle), cpu


def whole_process(which: str, repeats: int = 2) -> tuple[float, float]:
    """(wall s, CPU s) of a fresh Python running one case, min of ``repeats``."""
    walls, cpus = [], []
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        subprocess.run([sys.executable, __file__, "--process", which], check=True)
        walls.append(time.perf_counter() - started)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return min(walls), min(cpus)


def error_against(reference, run) -> float:
    """Largest |deflection - reference| on the common 0.05 s rows (m)."""
    t_ref, v_ref = reference[:2]
    return float(np.abs(np.interp(t_ref, run[0], run[1]) - v_ref).max())


def main() -> None:
    try:
        import exudyn
    except ImportError:
        print("bench_exudyn: Exudyn is not installed (pip install 'flexarm[peer]'); skipped")
        return
    print(f"spin-up beam, {T_END:g} s; Exudyn {exudyn.__version__}")
    reference = flexarm_run(modes=8, method="dopri5", rtol=1e-11, atol=1e-13)
    fine = exudyn_run(elements=16, step=0.005)
    print(f"reference: flexarm 8 modes, DP5 rtol 1e-11: peak tip deflection "
          f"{np.abs(reference[1]).max():.4f} m; Exudyn 16 elements, h = 5 ms, differs by "
          f"{error_against(reference, fine):.1e} m")
    flexarm_run()                          # fills the Numba cache
    ours, theirs = flexarm_run(), exudyn_run()
    rows = [("flexarm (3 modes, defaults)", ours, whole_process("flexarm")),
            ("Exudyn (8 GE beams, h = 10 ms)", theirs, whole_process("exudyn"))]
    print(f"{'model':>32} {'tip err m':>10} {'solver CPU s':>13} {'x real':>7} "
          f"{'process wall s':>15} {'process CPU s':>14} {'x real':>7}")
    for label, run, (wall, cpu) in rows:
        print(f"{label:>32} {error_against(reference, run):10.1e} {run[2]:13.4f} "
              f"{T_END / run[2]:7.0f} {wall:15.2f} {cpu:14.2f} {T_END / wall:7.0f}")
    (_, a, (wall_a, cpu_a)), (_, b, (wall_b, cpu_b)) = rows
    print(f"flexarm faster by: solver {b[2] / a[2]:.0f}x, whole process {wall_b / wall_a:.1f}x "
          f"(wall), {cpu_b / cpu_a:.1f}x (CPU)")


if __name__ == "__main__":
    if "--process" in sys.argv:
        (flexarm_run if sys.argv[-1] == "flexarm" else exudyn_run)()
    else:
        main()
