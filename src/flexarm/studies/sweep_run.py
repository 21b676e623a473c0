"""A sweep on Dask: chunks of points on the workers, results streamed into a Parquet dataset as
they finish, resumable, and safe against a worker that dies.

    table = run_sweep(sweep, out="study.parquet", workers=2)      # pandas DataFrame
    dataset = to_dataset(sweep, table)                            # xarray Dataset (grid designs)

The store ``FILE.parquet`` is a folder: ``_sweep.json`` (the sweep's token, its size) and one
``part-<session>-<first point>.parquet`` per finished chunk, each written atomically by the
client, never by a worker. A chunk lost with its worker is run again by Dask on another one and
written once, when it reaches the client; a run stopped half-way leaves whole parts only, and the
next run of the same sweep evaluates the points no part holds (``pandas.read_parquet(FILE)``
reads the folder as one table).
"""

from __future__ import annotations

import json
import os
from typing import Callable

import numpy as np

from flexarm.errors import OptionError
from flexarm.files import atomic_write
from flexarm.studies.sweep import Sweep, design_size, design_values, evaluate_columns

__all__ = ["run_sweep", "read_store", "to_dataset", "chunk_size_for", "evaluate_chunk", "MANIFEST"]

MANIFEST = "_sweep.json"
_MODAL_CHUNK = 25_000    # points per task at most, modal metrics (~0.35 s of compiled work)
_RUN_CHUNK = 1           # a simulation is task enough
_TASKS_PER_WORKER = 2    # the second chunk computes while the first is written


def chunk_size_for(sweep: Sweep, total: int, workers: int) -> int:
    """Points per task: two chunks per worker (the first result is written while the second
    computes, and little is lost with a worker), each long enough to hide the scheduler's few
    ms per task; one point per simulation."""
    if sweep.simulates:
        return _RUN_CHUNK
    return int(max(1, min(_MODAL_CHUNK, -(-total // (_TASKS_PER_WORKER * max(workers, 1))))))


def evaluate_chunk(sweep: Sweep, index):
    """The task: the design's points ``index (N,)`` evaluated where it runs (their parameter
    values computed there, the models kept between chunks), as a pyarrow Table with the columns
    of :func:`flexarm.studies.sweep.evaluate_columns` (a compact, cheap transfer)."""
    import pyarrow as pa

    columns = evaluate_columns(sweep, index, design_values(sweep, index))
    return pa.table({name: pa.array(column, type=pa.string()) if column.dtype == object else column
                     for name, column in columns.items()})


def _prepare_worker(sweep: Sweep) -> int:
    """Build the sweep's first model on this worker and run one point (kernels and pyarrow
    loaded, model cached for the chunks to come); returns the worker's process id."""
    evaluate_chunk(sweep, np.zeros(1, dtype=np.int64))
    return os.getpid()


def _open_store(sweep: Sweep, out: str, total: int) -> tuple[np.ndarray, int]:
    """Create or reopen the store: (points already done, this session's number)."""
    if os.path.exists(out) and not os.path.isdir(out):
        raise OptionError("out", out, "expected a Parquet folder (or a new name), not a file")
    manifest_path = os.path.join(out, MANIFEST)
    if os.path.isdir(out) and os.path.exists(manifest_path):
        with open(manifest_path) as handle:
            manifest = json.load(handle)
        if manifest.get("token") != sweep.token or manifest.get("points") != total:
            raise OptionError("out", out, "holds another sweep (other arm, parameters, metrics or "
                              "options); choose a new name or remove it")
    elif os.path.isdir(out) and os.listdir(out):
        raise OptionError("out", out, "is a folder that is not a sweep's store; choose a new name")
    os.makedirs(out, exist_ok=True)
    names = _parts(out)
    sessions = [0] + [int(name.split("-")[1]) for name in names]
    done = np.concatenate([np.zeros(0, dtype=np.int64)] + [_read_points(os.path.join(out, name)) for name in names])
    manifest = {"token": sweep.token, "points": total, "arm": sweep.arm_name,
                "parameters": list(sweep.names), "metrics": list(sweep.metrics)}
    atomic_write(manifest_path, lambda tmp: _write_json(tmp, manifest), option="out")
    return done, max(sessions) + 1


def _write_json(path: str, value) -> None:
    with open(path, "w") as handle:
        json.dump(value, handle, indent=1)


def _parts(out: str) -> list:
    return sorted(name for name in os.listdir(out) if name.startswith("part-") and name.endswith(".parquet"))


def _read_points(path: str) -> np.ndarray:
    import pyarrow.parquet as pq

    return pq.read_table(path, columns=["point"]).column("point").to_numpy()


def _write_part(out: str, session: int, table) -> None:
    """One finished chunk (a pyarrow Table) as a part of the store. Only the text columns are
    dictionary-encoded and nothing is compressed: metrics are floats that neither shrinks (the
    part is 4 % larger, and written five times faster)."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    first = int(pc.min(table.column("point")).as_py())
    path = os.path.join(out, f"part-{session:04d}-{first:09d}.parquet")
    atomic_write(path, lambda tmp: pq.write_table(table, tmp, use_dictionary=["status", "message"],
                                                  compression="none"),
                 option="out")


def _read_tables(out: str, before: int | None = None) -> list:
    import pyarrow.parquet as pq

    return [pq.read_table(os.path.join(out, name)) for name in _parts(out)
            if before is None or int(name.split("-")[1]) < before]


def _frame(tables: list):
    """pyarrow Tables of finished points -> one DataFrame indexed by point, sorted."""
    import pandas as pd
    import pyarrow as pa

    if not tables:
        return pd.DataFrame()
    tables = sorted(tables, key=lambda table: table.column("point")[0].as_py() if table.num_rows else -1)
    # permissive: a part written by pandas holds large_string text columns
    frame = pa.concat_tables(tables, promote_options="permissive").to_pandas().set_index("point")
    return frame if frame.index.is_monotonic_increasing else frame.sort_index()


def read_store(out: str, before: int | None = None):
    """The finished points of a store (of its sessions before ``before``, if given), one row per
    point, sorted (a DataFrame indexed by point)."""
    return _frame(_read_tables(out, before))


def run_sweep(sweep: Sweep, out: str | None = None, scheduler: str | None = None,
              workers: int | None = None, chunk: int | None = None,
              progress: Callable[[int, int], None] | None = None):
    """Evaluate every point of ``sweep`` on Dask; returns the table (DataFrame, index 'point').

    Parameters
    ----------
    out : str, optional
        Parquet store (folder) the results stream into; an existing store of the same sweep is
        resumed: only the points it lacks are evaluated.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); default: a local cluster of
        ``workers`` single-threaded processes (default: the CPUs this process may use).
    chunk : int, optional
        Points per task (default :func:`chunk_size_for`).
    progress : callable(done, total), optional
        Called as chunks finish (and once at the start).
    """
    total = design_size(sweep)
    done, session = _open_store(sweep, out, total) if out is not None else (np.zeros(0, dtype=np.int64), 1)
    todo = np.ones(total, dtype=bool)
    todo[done] = False
    remaining = np.flatnonzero(todo)
    if progress is not None:
        progress(total - remaining.size, total)
    first = evaluate_chunk(sweep, remaining[:1])    # compiled (or loaded) here once, not per worker
    tables = []            # this session's results, as they arrive
    if remaining.size:
        with _client(scheduler, workers) as client:
            n_workers = max(1, len(client.scheduler_info().get("workers", {})) or (workers or 1))
            size = chunk or chunk_size_for(sweep, remaining.size, n_workers)
            tables = _run_chunks(client, sweep, remaining, size, out, session, progress,
                                 total - remaining.size, total)
    if out is not None and done.size:     # the earlier sessions' points, from their parts
        tables += _read_tables(out, before=session)
    return _frame(tables or [first.slice(0, 0)])


def _run_chunks(client, sweep, remaining, size, out, session, progress, done, total) -> list:
    """Submit the chunks and take each result as it arrives: written to the store ``out`` (if
    given) while the workers compute the others; returns the results (pyarrow Tables)."""
    from distributed import as_completed

    shared = client.scatter(sweep, broadcast=True)
    client.run(_prepare_worker, sweep)
    futures = [client.submit(evaluate_chunk, shared, remaining[k:k + size], pure=False)
               for k in range(0, remaining.size, size)]
    tables = []
    for future in as_completed(futures):
        table = future.result()
        future.release()
        if out is not None:
            _write_part(out, session, table)
        tables.append(table)
        done += table.num_rows
        if progress is not None:
            progress(done, total)
    return tables


QUIET_DASK = {"distributed.worker.profile.enabled": False,
              "distributed.admin.tick.interval": "1s",
              "distributed.admin.system-monitor.interval": "1s"}
"""Dask settings of a local cluster: no statistical profiler on the workers, the event-loop and
system monitors once a second (defaults 10 ms, 20 ms, 0.5 s). On 2 cores this cuts the
cluster's own CPU, which the sweep's processes share, from about 0.09 to 0.04 s per second
(client, nannies and 2 workers, idle)."""


def local_cluster(workers: int):
    """A local Dask cluster of ``workers`` single-threaded processes, with :data:`QUIET_DASK`."""
    import dask
    from distributed import LocalCluster

    with dask.config.set(QUIET_DASK):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            dashboard_address=":0", silence_logs=40)


class _client:
    """A Dask client on ``scheduler`` or on a new local cluster (closed on exit)."""

    def __init__(self, scheduler: str | None, workers: int | None):
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer))
                                    or not 1 <= workers <= 1024):
            raise OptionError("workers", repr(workers), "expected a number of worker processes 1..1024")
        self.scheduler, self.workers = scheduler, workers
        self.cluster = None

    def __enter__(self):
        from flexarm.linear.export import MissingDependencyError

        try:
            from distributed import Client
        except ImportError:
            raise MissingDependencyError("a sweep runs on Dask: pip install 'flexarm[sweep]'") from None
        if self.scheduler is not None:
            try:
                self.client = Client(self.scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise OptionError("scheduler", self.scheduler, f"expected a running Dask scheduler "
                                  f"({type(exc).__name__})") from None
            return self.client
        self.cluster = local_cluster(self.workers or len(os.sched_getaffinity(0)))
        self.client = Client(self.cluster)
        return self.client

    def __exit__(self, *exc) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def to_dataset(sweep: Sweep, table):
    """The table of a grid sweep as an xarray Dataset: one dimension per swept parameter (more
    than one value), one variable per metric column."""
    from flexarm.linear.export import MissingDependencyError

    try:
        import xarray  # noqa: F401
    except ImportError:
        raise MissingDependencyError("to_dataset needs xarray: pip install 'flexarm[sweep]'") from None
    if sweep.design != "grid":
        raise OptionError("design", sweep.design, "a Dataset needs a grid design (a Latin "
                          "hypercube stays a table)")
    dims = [p.name for p in sweep.parameters if len(p.values) > 1]
    return table.reset_index().set_index(dims).drop(columns=["point"]).to_xarray()
