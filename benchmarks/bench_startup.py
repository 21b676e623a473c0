"""First run and start-up of ``flexarm simulate`` as a user measures it (prints figures; not a test).

    .venv/bin/python benchmarks/bench_startup.py [--warm-only] [--repeats N] [--compile-profile]

The case is the command line's default (joint PD, method 'auto') on Damaren's L shape::

    flexarm simulate damaren1998 --trajectory cycloidal --to 90,90deg --duration 5 --t-end 10

1. **First run**: one process with an empty Numba cache (NUMBA_CACHE_DIR set to a fresh
   folder): wall and CPU seconds of the whole process, compilation included; once with Radau
   compiled in the same process (the CPU figure is then all the compiling) and once as
   ``flexarm simulate`` does it, with Radau compiled by a process forked aside (its CPU is not
   in the figure; the wall time is what a user waits on a machine with a core free).
2. **Warm process** (the cache filled by 1 and the native libraries its end built aside), min
   of N processes, once with the native libraries (what ``flexarm simulate`` does) and once
   with Numba's disk cache (FLEXARM_NATIVE=0): CPU and wall of the whole process, and the CPU
   time (``time.process_time``, from the process's start) at which the integration starts
   (the progress callback's first call, after the compiled code is loaded), split into phases
   (Python, the command line's modules, NumPy, flexarm's simulate modules, the first kernel
   call, then planning and loading the compiled code).
3. **Loads**: each native library or cached kernel a warm process loads, and the CPU
   milliseconds its load takes (min over N processes).
4. **Light commands**: CPU of ``flexarm check damaren1998`` and ``flexarm --help`` (min of N;
   neither loads Numba).
5. **Imports**: the modules of a warm ``flexarm simulate`` with the most import time of their
   own (``python -X importtime``, min of N processes, native libraries), and the CPU spent
   making data classes (``dataclasses`` compiles some six methods per class as it is made: a
   large part of flexarm's own import time).
6. **Compile profile** (``--compile-profile`` alone): one first run (Radau aside) with Numba's
   compile events timed in CPU seconds: each top-level compiled function (called from Python,
   with all it compiles), and the functions with the most CPU of their own (typing, lowering
   and LLVM of that function, less what it compiles inside; ``xN``: N specialisations).

Python compiles flexarm's sources to bytecode in every process where ``PYTHONDONTWRITEBYTECODE``
is set and no ``__pycache__`` exists (about 0.1 s of the start-up); an ordinary install writes
the bytecode once. The figures are for the environment the script runs in.

On a machine shared with other jobs, CPU seconds are the figure to compare (wall clock waits
for the other jobs); CPU seconds at the first integration step is the start-up.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

CASE = ["simulate", "damaren1998", "--trajectory", "cycloidal", "--to", "90,90deg",
        "--duration", "5", "--t-end", "10", "--json"]

# the child: the flexarm program (the console script's run()), with the progress callback timed at its first call (and,
# given "serial", Radau compiled in this process instead of aside: the whole compiling's CPU)
CHILD = """
import sys, time
from flexarm.cli.main import run
import flexarm.cli.simulate as command
import flexarm.sim.simulate as library
if sys.argv.pop(1) == "serial":
    library.compile_radau_aside = lambda *args: False
printer = command.progress_printer
def timed_printer(*a, **k):
    inner = printer(*a, **k)
    def progress(fraction):
        if fraction == 0.0 and not hasattr(progress, "at"):
            progress.at = time.process_time()
            sys.stderr.write(f"@start-cpu {progress.at:.4f}\\n")
        inner(fraction)
    return progress
command.progress_printer = timed_printer
run()
"""

# the start-up's phases, CPU seconds from the process's start (min over processes)
PHASES = """
import time
marks = [time.process_time()]
import flexarm.cli.main
marks.append(time.process_time())
import numpy
marks.append(time.process_time())
import flexarm.cli.simulate, flexarm.control.plan, flexarm.sim.simulate
marks.append(time.process_time())
import os
if os.environ.get("FLEXARM_NATIVE") == "0":     # a kernel through Numba's dispatcher
    import numpy as np
    from flexarm.engine.tables import interval_of
    interval_of(np.zeros(2), 2, 0.5)
else:                                           # the native libraries' manifest read
    from flexarm import native
    native.entries()
marks.append(time.process_time())
print(*marks)
"""
PHASE_NAMES = ("Python's start", "flexarm.cli.main (argparse, the commands' parsers)", "numpy",
               "flexarm's simulate modules",
               "the first kernel call (native: reading the manifest; through Numba: its "
               "import, first dispatch and a cache load)")

# the child that times each kernel's load from the disk cache or its native library (printed at
# exit, on stderr)
LOADS = """
import atexit, os, sys, time
loads = []
if os.environ.get("FLEXARM_NATIVE") == "0":
    import numba.core.caching as caching
    load = caching.Cache._load_overload
    def timed(self, sig, context):
        started = time.process_time()
        loaded = load(self, sig, context)
        loads.append((self._cache_file._index_name.split("-")[0], time.process_time() - started,
                      loaded is not None))
        return loaded
    caching.Cache._load_overload = timed
else:
    import flexarm.native as native
    load = native._load
    def timed(key):
        started = time.process_time()
        loaded = load(key)
        loads.append((".".join(eval(key)[:2]).split("flexarm.")[-1], time.process_time() - started,
                      loaded is not None))
        return loaded
    native._load = timed
atexit.register(lambda: sys.stderr.write("".join(
    f"@load {name} {seconds:.5f} {hit}\\n" for name, seconds, hit in loads)))
from flexarm.cli.main import run
run()
"""
LIGHT_COMMANDS = (["check", "damaren1998"], ["--help"])
WAIT_FOR_NATIVE = "from flexarm.native import wait_for_builds; assert wait_for_builds()"


# the child of the compile profile: Numba's compile events, CPU seconds, nested
PROFILE = """
import sys, time, collections
from numba.core import event
stack, rows = [], []
class Timer(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        stack.append([f.__module__ + "." + f.__qualname__, time.process_time(), 0.0])
    def on_end(self, ev):
        name, start, inner = stack.pop()
        spent = time.process_time() - start
        if stack:
            stack[-1][2] += spent
        rows.append((name, spent, spent - inner, len(stack)))
event.register("numba:compile", Timer())
import contextlib, io
from flexarm.cli.main import main
started = time.process_time()
with contextlib.redirect_stdout(io.StringIO()):   # the run's own summary
    try:
        main(sys.argv[1:])
    except SystemExit:
        pass
print(f"process CPU {time.process_time():.1f} s, of which the command {time.process_time() - started:.1f} s;"
      f" {len(rows)} compiles of {len({r[0] for r in rows})} functions")
print("top-level compiled functions (CPU s, with what they compile):")
for name, spent, own, depth in rows:
    if depth == 0:
        print(f"  {spent:6.2f}  {name}")
own = collections.defaultdict(lambda: [0, 0.0])
for name, spent, mine, depth in rows:
    own[name][0] += 1
    own[name][1] += mine
print("most CPU of their own (s):")
for name, (count, mine) in sorted(own.items(), key=lambda item: -item[1][1])[:15]:
    print(f"  {mine:6.2f}  x{count}  {name}")
"""


def compile_profile() -> None:
    """Print the compile profile of one first run (an empty cache, Radau compiled aside)."""
    folder = tempfile.mkdtemp(prefix="flexarm-numba-")
    try:
        done = subprocess.run([sys.executable, "-c", PROFILE, *CASE],
                              env=dict(os.environ, NUMBA_CACHE_DIR=folder), capture_output=True,
                              text=True, check=True)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    print(done.stdout, end="")


def phases(env: dict, repeats: int) -> list[float]:
    """The CPU seconds of each of PHASE_NAMES, min over ``repeats`` processes."""
    runs = []
    for _ in range(repeats):
        done = subprocess.run([sys.executable, "-c", PHASES], env=env, capture_output=True,
                              text=True, check=True)
        marks = [float(mark) for mark in done.stdout.split()]
        runs.append([marks[0]] + [b - a for a, b in zip(marks, marks[1:])])
    return [min(column) for column in zip(*runs)]


def run_process(env: dict, serial: bool = False) -> dict:
    """One ``flexarm simulate`` process: wall, CPU (user + sys of the process; a compiler
    forked aside is not counted), CPU at the start of the integration, and the run's JSON
    summary."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", CHILD, "serial" if serial else "aside", *CASE],
                          env=env, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    start_cpu = next(float(line.split()[1]) for line in done.stderr.splitlines()
                     if line.startswith("@start-cpu"))
    return {"wall": wall, "cpu": cpu, "start_cpu": start_cpu, "summary": json.loads(done.stdout)}


def cache_loads(env: dict, repeats: int) -> list[tuple[str, float, bool]]:
    """(kernel, CPU s of its load, whether it was a hit) in load order, min over processes."""
    runs = []
    for _ in range(repeats):
        done = subprocess.run([sys.executable, "-c", LOADS, *CASE], env=env, capture_output=True,
                              text=True, check=True)
        runs.append([line.split()[1:] for line in done.stderr.splitlines()
                     if line.startswith("@load")])
    return [(name, min(float(run[i][1]) for run in runs), hit == "True")
            for i, (name, _, hit) in enumerate(runs[0])]


def light_command(env: dict, argv: list[str], repeats: int) -> float:
    """CPU s of one ``flexarm`` command (the console script's run()), min over processes."""
    cpus = []
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([sys.executable, "-c", "from flexarm.cli.main import run; run()", *argv],
                       env=env, capture_output=True, check=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append((after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime))
    return min(cpus)


# the child that times the making of data classes (printed at exit, on stderr)
DATACLASSES = """
import atexit, dataclasses, sys, time
made = []
process = dataclasses._process_class
def timed(cls, *args, **kwargs):
    started = time.process_time()
    done = process(cls, *args, **kwargs)
    made.append(time.process_time() - started)
    return done
dataclasses._process_class = timed
atexit.register(lambda: sys.stderr.write(f"@dataclasses {len(made)} {sum(made):.5f}\\n"))
from flexarm.cli.main import run
run()
"""


def import_times(env: dict, repeats: int, top: int = 15) -> list[tuple[int, str]]:
    """The ``top`` largest own import times (us, min over ``repeats`` processes) of the case's
    modules: ``(us, module)``."""
    best: dict[str, int] = {}
    for _ in range(repeats):
        done = subprocess.run([sys.executable, "-X", "importtime", "-c", CHILD, "aside", *CASE],
                              env=env, capture_output=True, text=True, check=True)
        for line in done.stderr.splitlines():
            if line.startswith("import time:") and "|" in line and "cumulative" not in line:
                own, _, name = (part.strip() for part in line[len("import time:"):].split("|"))
                best[name] = min(best.get(name, int(own)), int(own))
    return sorted(((us, name) for name, us in best.items()), reverse=True)[:top]


def dataclass_cost(env: dict, repeats: int) -> tuple[int, float]:
    """(data classes made, CPU s making them; min over ``repeats`` processes) in the case."""
    runs = []
    for _ in range(repeats):
        done = subprocess.run([sys.executable, "-c", DATACLASSES, *CASE], env=env,
                              capture_output=True, text=True, check=True)
        line = next(line for line in done.stderr.splitlines() if line.startswith("@dataclasses"))
        runs.append((int(line.split()[1]), float(line.split()[2])))
    return min(runs, key=lambda run: run[1])


def wait_for_native(env: dict) -> float:
    """Run the case once (so that its libraries are wanted), then wait until the builder it
    starts as it ends has finished; the wall seconds waited."""
    run_process(dict(env, FLEXARM_NATIVE="1"))
    started = time.perf_counter()
    subprocess.run([sys.executable, "-c", WAIT_FOR_NATIVE], env=dict(env, FLEXARM_NATIVE="1"),
                   check=True)
    return time.perf_counter() - started


def warm_processes(env: dict, label: str, repeats: int) -> None:
    """The warm process's figures, its phases and what it loads, with ``label``'s compiled code."""
    warm = [run_process(env) for _ in range(repeats)]
    best = min(warm, key=lambda run: run["cpu"])
    print(f"warm process ({label}), min of {repeats}: CPU {best['cpu']:.3f} s "
          f"(wall {min(r['wall'] for r in warm):.3f} s); integration starts at "
          f"{min(r['start_cpu'] for r in warm):.3f} s CPU; solver "
          f"wall {min(r['summary']['wall_s'] for r in warm) * 1e3:.1f} ms, "
          f"{best['summary']['steps']} steps")
    split = phases(env, repeats)
    print("  before integrating, CPU s (min of each phase): " + ", ".join(
        f"{name} {seconds:.3f}" for name, seconds in zip(PHASE_NAMES, split))
          + f"; then planning and loading the compiled code "
            f"{min(r['start_cpu'] for r in warm) - sum(split):.3f}")
    loads = cache_loads(env, repeats)
    print(f"  kernels loaded, CPU ms (min of {repeats}), "
          f"{sum(seconds for _, seconds, _ in loads) * 1e3:.1f} in all:")
    for name, seconds, hit in loads:
        print(f"    {seconds * 1e3:6.1f}  {name}" + ("" if hit else "  (not built or cached)"))


def main(argv: list[str]) -> int:
    repeats = int(argv[argv.index("--repeats") + 1]) if "--repeats" in argv else 5
    cache = os.environ.get("NUMBA_CACHE_DIR")
    print(f"case: flexarm {' '.join(CASE)}")
    if "--compile-profile" in argv:
        compile_profile()
        return 0
    made = []
    if "--warm-only" not in argv:
        for serial in (True, False):
            made.append(tempfile.mkdtemp(prefix="flexarm-numba-"))
            first = run_process(dict(os.environ, NUMBA_CACHE_DIR=made[-1]), serial)
            how = "Radau in the same process" if serial else "Radau compiled aside"
            print(f"first run (empty cache, {how}): wall {first['wall']:.1f} s, process CPU "
                  f"{first['cpu']:.1f} s, integration started at {first['start_cpu']:.1f} s "
                  f"CPU; compiling {first['summary']['jit_s']:.1f} s wall")
        cache = made[-1]
    if not cache:
        sys.exit("--warm-only needs NUMBA_CACHE_DIR: a cache folder the case has filled")
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    print(f"native libraries built aside after the first run: ready {wait_for_native(env):.1f} s "
          f"wall after it")
    for native, label in (("1", "native libraries"), ("0", "Numba's disk cache")):
        warm_processes(dict(env, FLEXARM_NATIVE=native), label, repeats)
    for argv in LIGHT_COMMANDS:
        print(f"flexarm {' '.join(argv)}: CPU {light_command(env, argv, repeats):.3f} s "
              f"(min of {repeats})")
    native_env = dict(env, FLEXARM_NATIVE="1")
    print(f"largest own import times of the warm case, native libraries (ms, min of {repeats}):")
    for us, name in import_times(native_env, repeats):
        print(f"  {us / 1e3:8.1f}  {name}")
    count, seconds = dataclass_cost(native_env, repeats)
    print(f"data classes made by the warm case: {count}, {seconds * 1e3:.1f} ms of CPU "
          f"(min of {repeats})")
    for folder in made:
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
