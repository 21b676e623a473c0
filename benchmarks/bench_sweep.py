"""CPU and wall time of 100,000 modal analyses of the Damaren arm on a local Dask cluster of 1
and of 2 workers (issue 16's target: at most 10 s on 2 cores, speed-up >= 1.7).

    .venv/bin/python benchmarks/bench_sweep.py [--points 100000] [--workers 1,2] [--repeats 2]

The points: theta1 x theta2 over a grid (frequencies, J_alpha, passivity margin at each). The
cluster starts, and every worker builds the model and loads the kernels, before the clock starts
(its seconds are printed apart). Wall time counts everything the sweep does (chunks, transfers,
the Parquet store). CPU time (time.process_time, which does not depend on what else a shared
machine runs) is given for the client and for each worker; the CPU critical path is the client's
CPU plus the busiest worker's, and its ratio between 1 and 2 workers is the speed-up the sweep
would show on otherwise idle cores.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time

from flexarm.arm.examples import load_example
from flexarm.studies.sweep import make_sweep
from flexarm.studies.sweep_run import _prepare_worker, run_sweep


def _cpu() -> float:
    return time.process_time()


def measure(points: int, workers: int, repeats: int) -> dict:
    from distributed import Client, LocalCluster

    sweep = make_sweep(load_example("damaren1998"),
                       [f"theta1=0:90deg:{points // 1000}", "theta2=1:179deg:1000"],
                       ["frequencies", "j_alpha", "passivity_margin"])
    started = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=40) as cluster, Client(cluster) as client:
        client.run(_prepare_worker, sweep)
        startup = time.perf_counter() - started
        walls, workers_cpu, client_cpu = [], [], []
        for _ in range(repeats):
            folder = tempfile.mkdtemp()
            before = client.run(_cpu)
            c0, t0 = time.process_time(), time.perf_counter()
            table = run_sweep(sweep, out=os.path.join(folder, "sweep.parquet"),
                              scheduler=cluster.scheduler_address)
            walls.append(time.perf_counter() - t0)
            client_cpu.append(time.process_time() - c0)
            after = client.run(_cpu)
            workers_cpu.append(sorted(after[w] - before[w] for w in after))
            assert len(table) == points and (table["status"] == "ok").all()
            shutil.rmtree(folder)
    best = min(range(repeats), key=lambda k: client_cpu[k] + workers_cpu[k][-1])
    return {"workers": workers, "startup_s": startup, "wall_s": min(walls),
            "client_cpu_s": client_cpu[best], "worker_cpu_s": workers_cpu[best]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    rows = [measure(args.points, int(w), args.repeats) for w in args.workers.split(",")]
    print(f"{args.points} modal analyses of the Damaren arm (min of {args.repeats}); load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(f"{'workers':>7} {'startup s':>10} {'wall s':>8} {'client CPU s':>13} {'worker CPU s':>20} "
          f"{'critical path s':>16} {'speed-up':>9}")
    path = [row["client_cpu_s"] + max(row["worker_cpu_s"]) for row in rows]
    for row, p in zip(rows, path):
        each = ", ".join(f"{c:.2f}" for c in row["worker_cpu_s"])
        print(f"{row['workers']:>7} {row['startup_s']:>10.2f} {row['wall_s']:>8.2f} "
              f"{row['client_cpu_s']:>13.2f} {each:>20} {p:>16.2f} {path[0] / p:>9.2f}")


if __name__ == "__main__":
    main()
