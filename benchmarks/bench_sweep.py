"""Wall and CPU time of 100,000 modal analyses of the Damaren arm on a local Dask cluster of 1
and of 2 workers (issue 16's target: at most 10 s on 2 cores, speed-up >= 1.7).

    .venv/bin/python benchmarks/bench_sweep.py [--points 100000] [--workers 1,2] [--repeats 5]

The points: theta1 x theta2 over a grid (frequencies, J_alpha, passivity margin at each), into a
Parquet store. Both clusters start, every worker builds the model and loads the kernels, and
one sweep runs on each, before any clock starts (those seconds are printed apart). The repeats alternate between the
cluster sizes, so that a change in what else the machine runs falls on both alike; each figure
is the median over the repeats, with the 1-minute load average seen during them.

Wall time counts everything the sweep does (design, chunks, transfers, the store, the table).
On a shared machine it depends on the other work; CPU time (time.process_time) does not. It is
printed per process: the client (which holds the local scheduler), each worker, and the
workers' nannies together (psutil). Two
speed-ups from CPU times:

* critical path: client CPU + the busiest worker's, as if none of the client's work overlapped
  the workers' (a lower bound on the speed-up idle cores would show);
* two cores: the wall time two otherwise idle cores would need, max(busiest worker, all CPU / 2)
  (the client's and nannies' work overlaps the workers', as it does: the client writes parts
  while they compute).

'cores' is the CPU the sweep's processes got per wall second. Where the kernel groups processes
by session for fair sharing (Linux's autogroup, /proc/sys/kernel/sched_autogroup_enabled) and
other sessions keep the cores busy, a session gets about the same share whatever its number of
processes: then 'cores' stays the same for 1 and 2 workers, and so does the wall time.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time

from flexarm.arm.examples import load_example
from flexarm.studies.sweep import make_sweep
from flexarm.studies.sweep_run import _prepare_worker, local_cluster, run_sweep


def _cpu() -> float:
    return time.process_time()


def _children_cpu() -> float:
    """CPU seconds of this process's children so far (the clusters' nannies and workers)."""
    import psutil

    return sum(sum(child.cpu_times()[:2]) for child in psutil.Process().children(recursive=True))


def _sweep(points: int):
    return make_sweep(load_example("damaren1998"),
                      [f"theta1=0:90deg:{points // 1000}", "theta2=1:179deg:1000"],
                      ["frequencies", "j_alpha", "passivity_margin"])


def _once(sweep, client, address: str, points: int) -> dict:
    """One sweep on the cluster at ``address``: wall, client CPU, each worker's CPU, load."""
    folder = tempfile.mkdtemp()
    try:
        before = client.run(_cpu)
        load, children = os.getloadavg()[0], _children_cpu()
        c0, t0 = time.process_time(), time.perf_counter()
        table = run_sweep(sweep, out=os.path.join(folder, "sweep.parquet"), scheduler=address)
        wall = time.perf_counter() - t0
        client_cpu = time.process_time() - c0
        children = _children_cpu() - children
        after = client.run(_cpu)
    finally:
        shutil.rmtree(folder)
    assert len(table) == points and (table["status"] == "ok").all()
    workers = sorted(after[w] - before[w] for w in after)
    return {"wall": wall, "client": client_cpu, "workers": workers,
            "nannies": max(0.0, children - sum(workers)), "load": max(load, os.getloadavg()[0])}


def _summary(workers: int, startup: float, runs: list) -> dict:
    median = statistics.median
    each = [median(run["workers"][k] for run in runs) for k in range(workers)]
    client = median(run["client"] for run in runs)
    nannies = median(run["nannies"] for run in runs)
    return {"workers": workers, "startup": startup, "wall": median(run["wall"] for run in runs),
            "client": client, "each": each, "nannies": nannies, "path": client + max(each),
            "cores": median((run["client"] + run["nannies"] + sum(run["workers"])) / run["wall"] for run in runs),
            "two_cores": max(max(each), (client + nannies + sum(each)) / 2),
            "load": (min(run["load"] for run in runs), max(run["load"] for run in runs))}


def measure(points: int, sizes: list, repeats: int) -> list:
    from distributed import Client

    sweep = _sweep(points)
    clusters, startup = {}, {}
    try:
        for workers in sizes:
            started = time.perf_counter()
            cluster = local_cluster(workers)     # as run_sweep makes it
            client = Client(cluster)
            clusters[workers] = (cluster, client)
            client.run(_prepare_worker, sweep)
            _once(sweep, client, cluster.scheduler_address, points)   # first-time imports, untimed
            startup[workers] = time.perf_counter() - started
        runs = {workers: [] for workers in sizes}
        for _ in range(repeats):
            for workers, (cluster, client) in clusters.items():
                runs[workers].append(_once(sweep, client, cluster.scheduler_address, points))
    finally:
        for cluster, client in clusters.values():
            client.close()
            cluster.close()
    return [_summary(workers, startup[workers], runs[workers]) for workers in sizes]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rows = measure(args.points, [int(w) for w in args.workers.split(",")], args.repeats)
    print(f"{args.points} modal analyses of the Damaren arm, median of {args.repeats} (alternating); "
          f"{os.cpu_count()} CPUs")
    print(f"{'workers':>7} {'load':>9} {'startup s':>9} {'wall s':>7} {'cores':>5} {'client CPU s':>12} "
          f"{'worker CPU s':>14} {'nannies s':>9} {'path s':>7} {'2-core s':>8} | speed-up: {'wall':>5} "
          f"{'path':>5} {'2-core':>6}")
    base = rows[0]
    for row in rows:
        each = ", ".join(f"{c:.2f}" for c in row["each"])
        print(f"{row['workers']:>7} {row['load'][0]:>4.1f}-{row['load'][1]:<4.1f} {row['startup']:>9.2f} "
              f"{row['wall']:>7.2f} {row['cores']:>5.2f} {row['client']:>12.2f} {each:>14} {row['nannies']:>9.2f} {row['path']:>7.2f} "
              f"{row['two_cores']:>8.2f} | {'':>9} {base['wall'] / row['wall']:>5.2f} "
              f"{base['path'] / row['path']:>5.2f} {base['two_cores'] / row['two_cores']:>6.2f}")


if __name__ == "__main__":
    main()
