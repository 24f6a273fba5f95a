"""Throughput of ``python -m r3lib sweep`` (issue 13): maneuvers per second with 1 and 2 Dask workers.

The same seeded random maneuvers are solved twice through :func:`r3lib.sweep.run_sweep`, on a
LocalCluster of one and of two single-threaded worker processes, each time into a fresh results
store.  Prints per run: the cluster's start, the sweep's wall time, maneuvers per second, the
solve time summed over the rows (measured inside the workers), and the rest of worker time
(wall x workers - solve time: Dask's scheduling and transfers, each worker's first import and
model load, and workers idle at the end while the last maneuvers run); then the ratio of the
two throughputs.

Run: ``.venv/bin/python benchmarks/sweep.py [--count 8] [--seed 3]``.  On a machine with other
load the two-worker figure measures that load too: see the note printed with the table.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

from tabulate import tabulate

from r3lib.sweep import dask_client, load_results, random_maneuvers, run_sweep


def measure(maneuvers: list, workers: int) -> dict:
    """One sweep on a fresh LocalCluster with ``workers`` workers into a fresh store."""
    start = time.perf_counter()
    with dask_client(workers=workers) as client, tempfile.TemporaryDirectory() as out:
        started = time.perf_counter() - start
        report = run_sweep(client, maneuvers, "time", out, progress=False)
        rows = load_results(out)
    solve = sum(r["seconds"] for r in rows)
    wall = report.seconds
    return {"workers": workers, "cluster start [s]": started, "sweep wall [s]": wall,
            "maneuvers/s": len(rows) / wall, "solve time, sum [s]": solve,
            "rest of worker time [s]": workers * wall - solve,
            "worker utilization": solve / (workers * wall),
            "statuses": ", ".join(f"{n} {s}" for s, n in sorted(report.statuses.items()))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=8)
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    maneuvers = random_maneuvers(args.count, args.seed)
    rows = [measure(maneuvers, k) for k in (1, 2)]
    print(tabulate(rows, headers="keys", floatfmt=".3g"))
    print(f"\nspeed-up 2 workers / 1 worker: {rows[1]['maneuvers/s'] / rows[0]['maneuvers/s']:.2f} "
          f"({args.count} maneuvers, seed {args.seed}, {os.cpu_count()} cores; load average now "
          f"{os.getloadavg()[0]:.1f}, other processes share the cores)")


if __name__ == "__main__":
    main()
