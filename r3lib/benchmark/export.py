"""``python -m r3lib export DIR``: write the benchmark set (issue 14).

Per case ``NAME.json`` (the problem, the values, the certificate) and
``NAME.csv`` (the dense trajectory); ``index.json`` lists the cases and the
maneuvers that are not in the set (with the reason); ``README.md`` describes
the format (:mod:`r3lib.benchmark.readme`).
"""
from __future__ import annotations

import csv
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..version import __version__
from .check import check_against
from .cases import Case, Refusal, case_builders, compute_cases
from .readme import readme_text

FORMAT_VERSION = "1.0"
"""Version of the files' layout; readers should refuse a major version they do not know."""

CSV_COLUMNS = ("t", "q1", "q2", "q3", "qd1", "qd2", "qd3", "u1", "u2", "u3",
               "lambda1", "lambda2", "lambda3", "lambda4", "lambda5", "lambda6")
"""Columns of NAME.csv: s, rad, rad/s, V, adjoints."""


def problem_dict(case: Case) -> dict:
    """The problem of a case as JSON: boundary values, load, bounds, objective, prescribed tf."""
    p = case.problem
    return {
        "q0": list(p.q0), "qf": list(p.qf), "qd0": [0.0] * 3, "qdf": [0.0] * 3,
        "load": p.load, "umax": p.umax,
        "bounds": {"u": [p.umax] * 3,
                   "q": None if p.q_max is None else p.q_max.tolist(),
                   "qd": None if p.qd_max is None else p.qd_max.tolist()},
        "objective": p.objective,
        "tf": p.tf,
    }


def case_dict(case: Case, seconds: float) -> dict:
    """NAME.json of a case."""
    return {
        "format_version": FORMAT_VERSION,
        "r3lib_version": __version__,
        "name": case.name,
        "description": case.description,
        "problem": problem_dict(case),
        "tf": case.values["tf"],
        "objective_values": dict(case.values),
        "optimum": case.optimum,
        "certified": case.certified,
        **case.facts,
        "csv": {"file": f"{case.name}.csv", "rows": len(case.t), "columns": list(CSV_COLUMNS),
                "junction_rows": int(np.sum(np.diff(case.t) == 0))},
        "compute_seconds": seconds,
    }


def write_csv(case: Case, path: Path) -> None:
    """NAME.csv: one row per dense-output point, full double precision."""
    data = np.column_stack([case.t, case.x, case.u, case.adjoints])
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(CSV_COLUMNS)
        writer.writerows([[repr(float(v)) for v in row] for row in data])


def self_check(entry: dict, csv_path: Path) -> dict:
    """The checker on the case's own CSV (controls piecewise linear between rows)."""
    report = check_against(entry, csv_path)
    keys = ("gap", "terminal_error", "feasible")
    return {**{k: report[k] for k in keys},
            "max_bound_violation": {k: None if v is None else v["relative"]
                                    for k, v in report["max_bound_violation"].items()},
            "max_state_difference": max(v["max_abs"] for v in report["state_difference"].values())}


def index_dict(entries: list[dict], refused: list[Refusal]) -> dict:
    """index.json: the cases (name, objective, optimum, certified, files) and the refused maneuvers."""
    return {
        "format_version": FORMAT_VERSION,
        "r3lib_version": __version__,
        "cases": [{"name": e["name"], "description": e["description"], "objective": e["problem"]["objective"],
                   "optimum": e["optimum"], "certified": e["certified"], "json": f"{e['name']}.json",
                   "csv": e["csv"]["file"], "compute_seconds": e["compute_seconds"]} for e in entries],
        "certified": [e["name"] for e in entries if e["certified"]],
        "refused": [{"name": r.name, "description": r.description, "reason": r.reason} for r in refused],
    }


def _write_json(data: dict, path: Path) -> None:
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def export(directory, names=None, progress: Callable[[str], None] | None = None) -> dict:
    """Compute the cases ``names`` (default all) and write the set into ``directory``; returns the index."""
    folder = Path(directory)
    known = list(case_builders())
    names = known if names is None else list(names)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown case(s) {', '.join(unknown)}: the set has {', '.join(known)}")
    folder.mkdir(parents=True, exist_ok=True)
    entries, refused = [], []
    for name in names:
        start = time.perf_counter()
        cases, refusals = compute_cases([name], progress)
        seconds = time.perf_counter() - start
        refused += refusals
        for case in cases:
            entry = case_dict(case, seconds)
            write_csv(case, folder / f"{case.name}.csv")
            entry["self_check"] = self_check(entry, folder / f"{case.name}.csv")
            _write_json(entry, folder / f"{case.name}.json")
            entries.append(entry)
    index = index_dict(entries, refused)
    _write_json(index, folder / "index.json")
    (folder / "README.md").write_text(readme_text(index, entries), encoding="utf-8")
    return index
