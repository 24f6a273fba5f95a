"""Running a sweep on Dask (issue 13): a local cluster by default, a running scheduler when asked.

:func:`dask_client` opens a ``distributed.Client``: on a ``LocalCluster`` of
single-threaded worker processes (one per core unless told), or connected to
a scheduler address (workers started with ``dask scheduler`` and ``dask
worker``).  :func:`run_sweep` maps :func:`~r3lib.sweep.row.solve_maneuver` over
the maneuvers not yet in the store and writes each row in this process as soon
as its future completes.  Scheduling, moving tasks off dead workers and giving
up on a task are Dask's: a future that ends in an error (e.g. ``KilledWorker``)
becomes a row with status ``lost``, which a rerun computes again.
"""
from __future__ import annotations

import contextlib
import os
import sys
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from .maneuvers import Maneuver
from .row import solve_maneuver
from .store import ResultStore


@dataclass
class SweepReport:
    """What a run of a sweep did: maneuvers asked for, skipped (already stored), computed, by status."""

    total: int
    skipped: int
    statuses: Counter = field(default_factory=Counter)
    seconds: float = 0.0
    workers: int = 0

    @property
    def computed(self) -> int:
        return sum(self.statuses.values())

    def summary(self) -> str:
        """One line for the terminal."""
        counts = ", ".join(f"{n} {s}" for s, n in sorted(self.statuses.items())) or "nothing to compute"
        return (f"sweep: {self.total} maneuvers, {self.skipped} already in the store, {self.computed} computed "
                f"({counts}) in {self.seconds:.1f} s on {self.workers} workers")


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None) -> Iterator:
    """A ``distributed.Client``: connected to ``scheduler`` (an address such as
    ``tcp://HOST:PORT``), or on a LocalCluster of ``workers`` single-threaded worker processes
    (default: one per core).  Closes the client (and the cluster it started) on exit."""
    from distributed import Client, LocalCluster  # imported here: only the sweep needs Dask

    if scheduler is not None:
        if workers is not None:
            raise ValueError("--workers and --scheduler exclude each other: the scheduler's workers do the work")
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as err:
            raise ValueError(f"--scheduler {scheduler}: cannot connect ({err})") from None
        with client:
            yield client
        return
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        yield client


def _progress_bar(total: int, enabled: bool):
    """A tqdm bar on stderr (done, failed, time to go), or None."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, file=sys.stderr, unit="maneuver", dynamic_ncols=True, postfix="failed 0")


def _lost_row(maneuver: Maneuver, objective: str, future) -> dict:
    """The row of a task that returned no row (Dask gave up on it)."""
    err = future.exception() if future.status == "error" else RuntimeError(f"future {future.status}")
    return {"key": maneuver.key(objective), **maneuver.as_row(), "objective": objective, "status": "lost",
            "certified": False, "error": f"{type(err).__name__}: {err}"}


def pending(maneuvers: list[Maneuver], objective: str, store: ResultStore) -> dict[str, Maneuver]:
    """The maneuvers to compute, by key: not yet in the store, each key once."""
    out = {}
    for m in maneuvers:
        key = m.key(objective)
        if not store.done(key):
            out.setdefault(key, m)
    return out


def run_sweep(client, maneuvers: list[Maneuver], objective: str, out: str | Path,
              progress: bool = True) -> SweepReport:
    """Solve the maneuvers not yet in ``out/results.csv`` on the Dask ``client``; write each row
    as its future completes.  Raises ValueError for a foreign or corrupt results file (before
    anything is computed)."""
    from distributed import as_completed

    start = time.perf_counter()
    store = ResultStore(out)
    todo = pending(maneuvers, objective, store)
    report = SweepReport(len(maneuvers), len(maneuvers) - len(todo),
                         workers=len(client.scheduler_info(n_workers=-1)["workers"]))
    keys = list(todo)
    futures = client.map(solve_maneuver, [todo[k] for k in keys], objective=objective,
                         key=[f"r3-sweep-{objective}-{k}" for k in keys])
    by_future = dict(zip((f.key for f in futures), keys))
    bar = _progress_bar(len(keys), progress)
    for future in as_completed(futures):
        key = by_future.pop(future.key)
        row = future.result() if future.status == "finished" else _lost_row(todo[key], objective, future)
        store.append(row)
        report.statuses[row["status"]] += 1
        future.release()
        if bar is not None:
            bar.set_postfix_str(f"failed {report.statuses['failed'] + report.statuses['lost']}, "
                                f"uncertified {report.statuses['uncertified']}", refresh=False)
            bar.update(1)
    if bar is not None:
        bar.close()
    report.seconds = time.perf_counter() - start
    return report
