"""Benchmark of the hybrid method on random maneuvers that meet an angle bound (issue 11).

``benchmarks/maneuvers.py`` draws its angles within 0.7 of each bound, and its collocations seldom
reach an angle bound (1 of 60 with seed 1).  This set draws rest-to-rest maneuvers over nearly the
whole range, |q_i| <= 0.95 q_i,max, loads uniform in 0 to 15 kg and |u| <= 7.5 V (every fourth at
6 V), and keeps those whose collocation on the paper's grids comes within ``ANGLE_CONTACT`` (of
``benchmarks/maneuvers.py``) of an angle bound at a grid point, in the order drawn, until it has
``--count`` of them.  Each is solved for minimum time by :func:`r3lib.hybrid.solve` (which solves
the paper's grids once more).  Prints the outcome classes (those of
``benchmarks/maneuvers.py``), which joints meet their angle bound, the angle events of the certified
structures, and seconds per maneuver.

Every finished maneuver is appended to ``OUT/results.jsonl`` at once (the drawn maneuvers that do
not meet a bound too, with ``"contact": false``); a rerun computes only the missing ones.

Run: ``.venv/bin/python benchmarks/angle_bounds.py [--count 20] [--seed 1] [--out benchmarks/out/angle_bounds]``.
"""
from __future__ import annotations

import json
from collections import Counter

import numpy as np

from maneuvers import _key, angle_contact, arguments_and_results, classify, run_one
from r3lib.model import Q_MAX

RANGE = 0.95
"""Angles are drawn within RANGE of each bound: |q_i| <= RANGE q_i,max."""


def drawn(seed: int):
    """The seeded random maneuvers, without end."""
    rng = np.random.default_rng(seed)
    bound = RANGE * np.array(Q_MAX)
    k = 0
    while True:
        yield {"q0": rng.uniform(-bound, bound).round(3).tolist(), "qf": rng.uniform(-bound, bound).round(3).tolist(),
               "load": round(float(rng.uniform(0.0, 15.0)), 2), "umax": 6.0 if k % 4 == 3 else 7.5}
        k += 1


def angle_events(outcome) -> dict:
    """The angle-bound arcs and touch points of a certified structure: (joint, start, end) and
    (joint, time)."""
    if not outcome.certified:
        return {}
    structure = outcome.result.shooting.structure
    arcs = [(j, a.start, a.end) for j in (1, 2, 3) for a in structure.joint_arcs(j) if a.kind == "angle-bound"]
    touches = [(s.joint, s.time) for s in structure.touches if s.kind == "angle"]
    return {"angle_arcs": arcs, "angle_touches": touches}


def main() -> None:
    args, path, done = arguments_and_results(__doc__, 20, "benchmarks/out/angle_bounds")
    rows = []
    for m in drawn(args.seed):
        key = _key({**m, "objective": "time"})
        if key not in done:
            joints = angle_contact(m)
            row = {**m, "objective": "time", "contact": bool(joints), "joints": joints}
            if joints:
                row.update(run_one(m, "time", None, angle_events))
                print(f"{len(rows):3d} joints {joints} {row['class']:40s} {row['seconds']:6.1f} s", flush=True)
            with path.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            done[key] = row
        if done[key]["contact"]:
            rows.append(done[key])
        if len(rows) == args.count:
            break
    report(rows, sum(1 for r in done.values() if not r["contact"]))


def report(rows: list[dict], without: int) -> None:
    print(f"\n== {len(rows)} minimum-time maneuvers whose collocation meets an angle bound "
          f"({without} drawn maneuvers did not) ==")
    for label, n in Counter(classify(r["certified"], r["reason"]) for r in rows).most_common():
        print(f"{n:4d}  {label}")
    for joint, n in sorted(Counter(j for r in rows for j in r["joints"]).items()):
        print(f"joint {joint}'s angle bound met in {n}")
    certified = [r for r in rows if r["certified"]]
    print(f"certified with an angle-bound arc: {sum(bool(r['angle_arcs']) for r in certified)}, "
          f"with an angle touch point: {sum(bool(r['angle_touches']) for r in certified)}, "
          f"with neither (the bound is not active in the refined solution): "
          f"{sum(not r['angle_arcs'] and not r['angle_touches'] for r in certified)}")
    seconds = np.array([r["seconds"] for r in rows])
    print(f"seconds per maneuver: median {np.median(seconds):.1f}, max {seconds.max():.1f}")


if __name__ == "__main__":
    main()
