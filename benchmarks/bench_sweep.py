"""CPU and wall time of 100,000 modal analyses of the Damaren arm on a local Dask cluster of 1
and of 2 workers (issue 16's target: at most 10 s on 2 cores, speed-up >= 1.7).

    .venv/bin/python benchmarks/bench_sweep.py [--points 100000] [--workers 1,2] [--repeats 2]

The points: theta1 x theta2 over a grid (frequencies, J_alpha, passivity margin at each). The
cluster starts, and every worker builds the model and loads the kernels, before the clock starts
(its seconds are printed apart). Wall time counts everything the sweep does (chunks, transfers,
the Parquet store); CPU time is summed over the workers' processes (time.process_time), the
figure that does not depend on what else the shared machine runs.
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
        walls, cpus = [], []
        for _ in range(repeats):
            folder = tempfile.mkdtemp()
            cpu0 = sum(client.run(_cpu).values())
            t0 = time.perf_counter()
            table = run_sweep(sweep, out=os.path.join(folder, "sweep.parquet"),
                              scheduler=cluster.scheduler_address)
            walls.append(time.perf_counter() - t0)
            cpus.append(sum(client.run(_cpu).values()) - cpu0)
            assert len(table) == points and (table["status"] == "ok").all()
            shutil.rmtree(folder)
    return {"workers": workers, "startup_s": startup, "wall_s": min(walls), "worker_cpu_s": min(cpus)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    rows = [measure(args.points, int(w), args.repeats) for w in args.workers.split(",")]
    print(f"{args.points} modal analyses of the Damaren arm (min of {args.repeats})")
    print(f"{'workers':>7} {'startup s':>10} {'wall s':>8} {'worker CPU s':>13} {'speed-up':>9}")
    for row in rows:
        print(f"{row['workers']:>7} {row['startup_s']:>10.2f} {row['wall_s']:>8.2f} "
              f"{row['worker_cpu_s']:>13.2f} {rows[0]['wall_s'] / row['wall_s']:>9.2f}")


if __name__ == "__main__":
    main()
