"""Benchmark of the hybrid method on random maneuvers (issue 10): how many it certifies, and why not the rest.

A seeded random set of rest-to-rest maneuvers of the Manutec r3: angles drawn
uniformly within 0.7 of each angle bound (|q_i| <= 0.7 q_i,max), loads uniform
in 0 to 15 kg, |u| <= 7.5 V (every fourth maneuver at 6 V).  Each maneuver is
solved for minimum time, and for minimum energy at tf = 1.1 t_min (t_min from
the minimum-time outcome), by :func:`r3lib.hybrid.solve`.  Prints the count in
each outcome class (certified, and uncertified by the first reason), seconds per
maneuver, the largest gap between a certified tf and its finest collocation, and
whether the certified tf is within a uniform collocation's error estimate (tf on 161 points, and
its change from 81 points), and within that of a collocation whose grid holds the certified
switching times (tf on 321 such points, and its change from 161), warm-started from the certified
motion (on cruises, where IPOPT does not converge there, with the controls made unique by
tf + 1e-6 int sum u^2), and within that of an independent transcription on such a mesh, Radau IIA
with its bounds at every collocation point (tf on 80 elements, and its change from 40).

It also reports which minimum-time collocations meet an angle bound (issue 11), and how many of
those are certified.

Where minimum time is not certified, the outcome also holds the regularized problem (epsilon =
1e-3, :data:`r3lib.hybrid.REGULARIZATION_EPSILON`); the report counts how many of those are
certified and how wide their brackets of t_min are.

Every finished maneuver is appended to ``OUT/results.jsonl`` at once, and every finished check
written into its row; a rerun with the same arguments computes only the missing ones.

Run: ``.venv/bin/python benchmarks/maneuvers.py [--count 60] [--seed 1] [--out benchmarks/out/maneuvers]``.
"""
from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

import numpy as np

from r3lib.collocation import solve_collocation
from r3lib.collocation.aligned import AlignedCheck, aligned_check
from r3lib.errors import ConvergenceError
from r3lib.hybrid import PAPER_GRIDS, _paper_collocations, singular_attempts, solve
from r3lib.model import Q_MAX
from r3lib.problem import Problem

REASONS = (
    ("a control inside its bounds on an arc (singular arc, or a joint that does not fix tf)", "not a short arc"),
    ("IPOPT iteration limit on a refined mesh", "Maximum_Iterations_Exceeded"),
    ("angle bound", "angle"),
    ("touch point", "touch point"),
    ("control between its bounds (singular arc or unresolved cluster)", "lies between its bounds"),
    ("cluster of switches", "cluster of switches"),
    ("state equations do not fix the times", "do not fix the times"),
    ("events not resolved by the grid", "fall together"),
    ("Newton did not converge", "Newton"),
    ("verification failed", "violates the necessary conditions"),
    ("collocation failed", "collocation failed"),
)
"""Outcome classes of an uncertified maneuver: (label, a phrase of the last attempt's reason)."""


def maneuvers(count: int, seed: int) -> list[dict]:
    """The seeded random set."""
    rng = np.random.default_rng(seed)
    bound = 0.7 * np.array(Q_MAX)
    return [{"q0": rng.uniform(-bound, bound).round(3).tolist(), "qf": rng.uniform(-bound, bound).round(3).tolist(),
             "load": round(float(rng.uniform(0.0, 15.0)), 2), "umax": 6.0 if k % 4 == 3 else 7.5}
            for k in range(count)]


NO_SINGULAR_FIT = "no singular arc of u"
"""How the note of :func:`r3lib.indirect.singular_estimates.singular_guess_notes` begins."""

SINGULAR_REASONS = (
    ("next to a velocity bound or an end point", "start or end of a part"),
    ("its junction and another event in one grid interval", "fall together"),
    ("its control does not appear in d2W~/dt2 (higher order, or not determined by minimum time)",
     "does not appear in d2W"),
    ("Newton did not converge, and by the collocation's adjoints no singular arc fits (its control beyond "
     "2 u_max, or against the Legendre-Clebsch condition, at every node of an arc)", NO_SINGULAR_FIT),
    ("Newton did not converge", "ConvergenceError"),
    ("the singular control exceeds its bound", "exceeds its bound"),
    ("verification failed", "violates the necessary conditions"),
)
"""Why the singular-arc hypothesis (the default reader with singular arcs) failed: (label, phrase)."""


def classify(certified: bool, reason: str | None) -> str:
    """The outcome class: 'certified'; where the singular-arc hypothesis was tried, why it failed;
    else the class of the last attempt's reason (the default reader's, where the bridging reader
    came after it)."""
    if certified:
        return "certified"
    attempts = (reason or "").split("; ")
    singular = singular_attempts(attempts)
    plain_singular = [a for a in singular if "bridging" not in a.split(":")[0]]  # the default reader's
    if singular:
        noted = [a for a in singular if NO_SINGULAR_FIT in a]  # the adjoints fit no singular arc of one of them
        last = (noted or plain_singular or singular)[-1]
        word = next((label for label, phrase in SINGULAR_REASONS if phrase in last), last[:60])
        as_cruise = "read as cruises" in last.split(":")[0]  # beside two riding joints (r3lib.indirect.cruise)
        return ("singular arc read as a cruise beside two riding joints: " if as_cruise else "singular arc tried: ") + word
    plain = [a for a in attempts if "(" not in a.split(":")[0]]  # the default reader's word on the last mesh
    last = (plain or attempts)[-1]
    return next((label for label, phrase in REASONS if phrase in last), "other: " + last[:60])


def run_one(m: dict, objective: str, tf: float | None, fields=lambda outcome: {}) -> dict:
    """The row of maneuver ``m``: its outcome class, tf, reason; ``fields(outcome)`` adds more."""
    problem = Problem(m["q0"], m["qf"], objective=objective, tf=tf, load=m["load"], umax=m["umax"])
    start = time.perf_counter()
    try:
        outcome = solve(problem)
        row = {"class": classify(outcome.certified, outcome.reason), "tf": outcome.tf, "certified": outcome.certified,
               "collocation_tf": float(outcome.finest.tf),
               "objective_value": outcome.objective, "reason": outcome.reason, **fields(outcome)}
        if outcome.regularized is not None:
            reg = outcome.as_dict()["regularized"]
            row.update(regularized_certified=reg["certified"], t_min_bracket=reg.get("t_min_bracket"),
                       regularized_reason=reg.get("reason"))
    except (ConvergenceError, ValueError) as err:
        row = {"class": f"no result: {type(err).__name__}", "certified": False, "reason": str(err)}
    return {**m, "objective": objective, "seconds": time.perf_counter() - start, **row}


ANGLE_CONTACT = 1e-4
"""A collocation meets an angle bound where |q_i| >= q_i,max - ANGLE_CONTACT at a grid point (rad)."""


def angle_contact(m: dict) -> list[int]:
    """The joints (1-based) whose angle bound maneuver ``m``'s finest paper-grid collocation of
    minimum time meets (the grids solved again: each takes a second or less)."""
    problem = Problem(m["q0"], m["qf"], load=m["load"], umax=m["umax"])
    q = np.asarray(_paper_collocations(problem, PAPER_GRIDS, [])[-1].x)[:, :3]
    margin = (np.asarray(Q_MAX) - np.abs(q)).min(axis=0)
    return [j + 1 for j in range(3) if margin[j] < ANGLE_CONTACT]


def with_angle_contact(row: dict) -> dict:
    """A minimum-time row with ``angle_contact``, the joints of :func:`angle_contact`."""
    if row["objective"] != "time" or "angle_contact" in row:
        return row
    return {**row, "angle_contact": angle_contact(row)}


UNIFORM_GRIDS = (81, 161)
"""The uniform grids of the collocation error estimate of a certified minimum time."""


def uniform_error(problem: Problem, guess) -> tuple[float, float]:
    """tf on the finer grid of :data:`UNIFORM_GRIDS` and its error estimate, the change from the
    coarser one, |tf_161 - tf_81| (halving the spacing: for a converging sequence of order p >= 1
    the error of the finer tf is below the change).  The locally refined meshes of ``solve``
    do not give one: their last refinements change tf by much less than the error that remains
    elsewhere."""
    coarse = solve_collocation(problem, UNIFORM_GRIDS[0], guess=guess)
    fine = solve_collocation(problem, UNIFORM_GRIDS[1], guess=coarse)
    return float(fine.tf), abs(float(fine.tf) - float(coarse.tf))


def with_uniform_error(row: dict) -> dict:
    """The row of a certified minimum time with ``uniform_tf`` and ``uniform_error`` (computed
    once, kept in the results file)."""
    if row["objective"] != "time" or not row["certified"] or "uniform_error" in row:
        return row
    problem = Problem(row["q0"], row["qf"], load=row["load"], umax=row["umax"])
    tf, error = uniform_error(problem, None)
    return {**row, "uniform_tf": tf, "uniform_error": error}


CHECK_KEYS = {"hermite-simpson": "aligned", "radau": "radau"}
"""The row keys' prefix of each event-aligned check (:mod:`r3lib.collocation.aligned`)."""

def aligned_fields(problem: Problem, shooting, method: str) -> dict:
    """The event-aligned check ``method`` as row fields (prefixed :data:`CHECK_KEYS`), or its failure."""
    key = CHECK_KEYS[method]
    try:
        c = aligned_check(problem, shooting, method)
    except ConvergenceError as err:
        return {f"{key}_failure": str(err)}
    fields = {f"{key}_tf": c.tf, f"{key}_error": c.estimate}
    return fields if c.failure is None else {**fields, f"{key}_failure_plain": c.failure, f"{key}_bias": c.bias}


def with_aligned_errors(row: dict) -> dict:
    """The row of a certified minimum time with both event-aligned checks (each computed once)."""
    missing = [m for m, key in CHECK_KEYS.items() if f"{key}_tf" not in row and f"{key}_failure" not in row]
    if row["objective"] != "time" or not row["certified"] or not missing:
        return row
    problem = Problem(row["q0"], row["qf"], load=row["load"], umax=row["umax"])
    shooting = solve(problem, regularize=False).result.shooting
    return {**row, **{k: v for m in missing for k, v in aligned_fields(problem, shooting, m).items()}}


def _key(row: dict) -> tuple[str, str]:
    return json.dumps([row["q0"], row["qf"], row["load"], row["umax"]]), row["objective"]


def load(path: Path) -> dict:
    done = {}
    if path.exists():
        for line in path.read_text().splitlines():
            row = json.loads(line)
            done[_key(row)] = row
    return done


def arguments_and_results(doc: str, count: int, out: str) -> tuple[argparse.Namespace, Path, dict]:
    """A benchmark script's arguments ``--count``, ``--seed`` and ``--out`` (defaults ``count`` and
    ``out``), its results file ``OUT/results.jsonl`` and the rows already in it (:func:`load`)."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--count", type=int, default=count)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path(out))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "results.jsonl"
    return args, path, load(path)


def main() -> None:
    args, path, done = arguments_and_results(__doc__, 60, "benchmarks/out/maneuvers")
    rows = []
    for k, m in enumerate(maneuvers(args.count, args.seed)):
        key = json.dumps([m["q0"], m["qf"], m["load"], m["umax"]])
        for objective in ("time", "energy"):
            if (key, objective) not in done:
                t_min = done[(key, "time")].get("tf") if objective == "energy" else None
                if objective == "energy" and t_min is None:
                    continue  # no minimum time, no energy problem
                row = run_one(m, objective, None if t_min is None else 1.1 * t_min)
                with path.open("a") as fh:
                    fh.write(json.dumps(row) + "\n")
                done[(key, objective)] = row
                print(f"{k:3d} {objective:6s} {row['class']:40s} {row['seconds']:6.1f} s", flush=True)
            rows.append(done[(key, objective)])
    checked = []
    for row in rows:
        checked.append(with_aligned_errors(with_uniform_error(with_angle_contact(row))))
        if checked[-1] != row:  # keep each check at once: rewrite the file with it (atomically)
            done[_key(row)] = checked[-1]
            tmp = path.with_suffix(".tmp")
            tmp.write_text("".join(json.dumps(r) + "\n" for r in done.values()))
            tmp.replace(path)
    report(checked)


def report(rows: list[dict]) -> None:
    for objective in ("time", "energy"):
        mine = [r for r in rows if r["objective"] == objective]
        print(f"\n== {objective}: {len(mine)} maneuvers ==")
        classes = [classify(r["certified"], r["reason"]) if "tf" in r else r["class"] for r in mine]
        for label, n in Counter(classes).most_common():
            print(f"{n:4d}  {label}")
        seconds = np.array([r["seconds"] for r in mine])
        print(f"seconds per maneuver: median {np.median(seconds):.1f}, max {seconds.max():.1f}")
        gaps = [abs(r["collocation_tf"] - r["tf"]) / r["tf"] for r in mine if r["certified"] and objective == "time"]
        if gaps:
            print(f"largest relative gap certified tf vs finest collocation: {max(gaps):.2e}")
        contact = [r for r in mine if r.get("angle_contact")]
        if objective == "time":
            print(f"collocation meets an angle bound: {len(contact)} maneuvers, "
                  f"{sum(r['certified'] for r in contact)} certified"
                  + "".join(f"; {k} (joints {r['angle_contact']}): {r['class']}"
                            for k, r in enumerate(mine) if r.get("angle_contact") and not r["certified"]))
        judged = [r for r in mine if r["certified"] and "uniform_error" in r]
        if judged:
            within = sum(abs(r["uniform_tf"] - r["tf"]) <= r["uniform_error"] for r in judged)
            ratio = max(abs(r["uniform_tf"] - r["tf"]) / r["uniform_error"] for r in judged)
            print(f"certified tf within the uniform collocation's error estimate |tf_161 - tf_81| of tf_161: "
                  f"{within} of {len(judged)} (largest gap / estimate {ratio:.2f})")
        for method, what in (("hermite-simpson", "event-aligned Hermite-Simpson collocation's estimate "
                                                 "|tf_321 - tf_161| of tf_321"),
                             ("radau", "event-aligned Radau IIA collocation's estimate |tf_80 - tf_40| of tf_80")):
            aligned_report(mine, method, what)
        regularized_report([r for r in mine if not r["certified"] and "regularized_certified" in r])


def aligned_report(rows: list[dict], method: str, what: str) -> None:
    """How many certified tf lie within the event-aligned check ``method``'s estimate; for Radau also
    within 8 significant digits where the estimate is smaller (:meth:`AlignedCheck.agrees`)."""
    key = CHECK_KEYS[method]
    aligned = [r for r in rows if r["certified"] and f"{key}_tf" in r]
    if not aligned:
        return
    ratios = [as_check(r, method).ratio() for r in aligned]
    floor = f"; within the estimate or 8 significant digits: {sum(as_check(r, method).agrees() for r in aligned)}" \
        if method == "radau" else ""
    print(f"certified tf within the {what}: {sum(v <= 1 for v in ratios)} of {len(aligned)} (largest gap / estimate "
          f"{max(ratios):.2f}; {sum(f'{key}_bias' in r for r in aligned)} of them regularized, IPOPT failed on "
          f"{sum(f'{key}_failure' in r for r in rows)}{floor})")


def as_check(row: dict, method: str) -> AlignedCheck:
    """The aligned check ``method`` of a row, read back from its fields (:func:`aligned_fields`)."""
    key = CHECK_KEYS[method]
    return AlignedCheck(method, row["tf"], row[f"{key}_tf"], row[f"{key}_error"], row.get(f"{key}_bias", 0.0))


def regularized_report(rows: list[dict]) -> None:
    """The uncertified minimum-time maneuvers' regularized motions (epsilon = 1e-3): how many are
    certified, the relative width of their brackets of t_min, and whether the bracket holds the
    finest minimum-time collocation's tf."""
    if not rows:
        return
    brackets = [r for r in rows if r["regularized_certified"]]
    print(f"uncertified with a certified regularized motion: {len(brackets)} of {len(rows)}")
    if brackets:
        widths = np.array([(hi - lo) / hi for lo, hi in (r["t_min_bracket"] for r in brackets)])
        above = np.array([hi / r["collocation_tf"] - 1 for r, (lo, hi) in ((r, r["t_min_bracket"]) for r in brackets)])
        inside = sum(lo <= r["collocation_tf"] <= hi for r, (lo, hi) in ((r, r["t_min_bracket"]) for r in brackets))
        print(f"  relative bracket width: median {np.median(widths):.2e}, max {widths.max():.2e}; "
              f"tf(epsilon) above the collocation's tf: median {np.median(above):.2e}, max {above.max():.2e}; "
              f"bracket holds the collocation's tf: {inside} of {len(brackets)}")


if __name__ == "__main__":
    main()
