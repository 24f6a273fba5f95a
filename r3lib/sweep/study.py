"""The numbers of chapter 7 from a sweep's rows (issue 13): counts, active velocity bounds, shadow prices,
the limiting joint.

Every function takes the typed rows of :func:`~r3lib.sweep.store.load_results`
and uses the rows with a result (status certified or uncertified); the counts
say how many are uncertified.  The shadow price of a parameter p is the
first-order change of the mean cycle time when p is raised by 10 %:
mean_k(0.1 p dtf_k/dp) / mean_k(tf_k), in percent.  The joint that limits a
maneuver is the one whose velocity bound has the largest elasticity
-(dtf/dvmax_j) vmax_j / tf; "none" when no elasticity reaches
:data:`LIMITING_ELASTICITY` (the motion is limited by the controls alone).
"""
from __future__ import annotations

from collections import Counter

import numpy as np

from ..model import QD_MAX, U_MAX
from .maneuvers import INPUT_COLUMNS
from .row import joint_structures
from .store import STATUSES

RESULT_STATUSES = ("certified", "uncertified")
"""Rows with a solution (the finest collocation for an uncertified one)."""

LIMITING_ELASTICITY = 1e-3
"""Below this elasticity (0.1 % of tf per 100 % of vmax_j) a velocity bound does not limit the motion."""

MOST_OF_THE_MOTION = 0.5
"""The paper's "during most parts of the motions": a velocity bound active over more than this share of tf."""

STEP = 0.1
"""The parameter change of the shadow prices: 10 %."""


def with_result(rows: list[dict], objective: str = "time") -> list[dict]:
    """The rows of ``objective`` that have a solution."""
    return [r for r in rows if r["objective"] == objective and r["status"] in RESULT_STATUSES]


def column(rows: list[dict], name: str) -> np.ndarray:
    """One numeric column as an array."""
    return np.array([r[name] for r in rows], dtype=float)


def counts(rows: list[dict]) -> dict[str, int]:
    """Rows per status, and the total."""
    c = Counter(r["status"] for r in rows)
    return {"total": len(rows), **{s: c.get(s, 0) for s in STATUSES}}


def active_summary(rows: list[dict]) -> list[dict]:
    """Per joint: the share of maneuvers on which its velocity bound is active at all, the mean
    share of tf it is active, the mean over those where it is, and the share of maneuvers where it
    is active over most of the motion (> :data:`MOST_OF_THE_MOTION` of tf)."""
    out = []
    for j in (1, 2, 3):
        share = column(rows, f"active_share_qd{j}")
        on = share > 0
        out.append({"joint": j, "maneuvers with the bound active": float(on.mean()),
                    "mean share of tf": float(share.mean()),
                    "mean share where active": float(share[on].mean()) if on.any() else 0.0,
                    "active over most of the motion": float((share > MOST_OF_THE_MOTION).mean())})
    return out


def elasticities(rows: list[dict]) -> np.ndarray:
    """(K, 3): -(dtf/dvmax_j) vmax_j / tf per maneuver and joint (relative shortening per relative raise)."""
    d = np.column_stack([column(rows, f"dtf_dvmax{j}") for j in (1, 2, 3)])
    return -d * np.array(QD_MAX) / column(rows, "tf")[:, None]


def limiting_joints(rows: list[dict]) -> list[str]:
    """Per maneuver: 'joint 1', 'joint 2', 'joint 3' (largest elasticity) or 'none'."""
    e = elasticities(rows)
    return ["none" if row.max() < LIMITING_ELASTICITY else f"joint {int(row.argmax()) + 1}" for row in e]


def shadow_prices(rows: list[dict]) -> dict[str, float]:
    """Percent change of the mean cycle time for a 10 % raise of vmax_1..3, u_max and the load
    (the load from its mean; first order, from the multipliers)."""
    tf = column(rows, "tf").mean()
    scales = {f"vmax{j}": (f"dtf_dvmax{j}", QD_MAX[j - 1]) for j in (1, 2, 3)}
    scales["umax"] = ("dtf_dumax", U_MAX)
    out = {name: float(100 * np.mean(STEP * scale * column(rows, col)) / tf) for name, (col, scale) in scales.items()}
    out["load"] = float(100 * np.mean(STEP * column(rows, "load") * column(rows, "dtf_dload")) / tf)
    return out


def load_effect(rows: list[dict]) -> dict[str, float]:
    """The least-squares line tf = a + b load [s, s/kg], and the mean multiplier dtf/dload [s/kg]."""
    b, a = np.polyfit(column(rows, "load"), column(rows, "tf"), 1)
    return {"intercept": float(a), "slope": float(b), "mean dtf_dload": float(column(rows, "dtf_dload").mean())}


def verdict(rows: list[dict]) -> dict:
    """The numbers behind the verdict on sec. 5's "the second link is the weakest", for all rows with a
    result and for the certified ones alone: how often each joint limits, how often qd2 is active
    over most of the motion, and the shadow prices."""
    out = {}
    for label, subset in (("all", rows), ("certified", [r for r in rows if r["certified"]])):
        if not subset:
            out[label] = None
            continue
        limit = Counter(limiting_joints(subset))
        out[label] = {"maneuvers": len(subset),
                      "limiting": {k: limit.get(k, 0) / len(subset) for k in ("joint 1", "joint 2", "joint 3", "none")},
                      "qd2 active over most of the motion": active_summary(subset)[1]["active over most of the motion"],
                      "shadow prices": shadow_prices(subset)}
    return out


SAME_TF = 1e-9
"""Two certified minimum times of one maneuver closer than this [s] are the same."""


def version_change(old: list[dict], new: list[dict]) -> dict:
    """What a second run (a newer r3lib, or the same on another machine) made of the maneuvers two
    stored sweeps share (matched by their inputs): how many each certified, the maneuvers certified
    only by the new one or only by the old one, and those both certified with minimum times that
    differ by more than :data:`SAME_TF`, as (inputs, old tf, new tf, old structure, new structure).  Two certified results of one maneuver
    are two extremals (solutions of the necessary conditions); the smaller tf is the better one."""
    inputs = {tuple(r[c] for c in INPUT_COLUMNS): r for r in old}
    pairs = [(inputs[key], r) for r in new if (key := tuple(r[c] for c in INPUT_COLUMNS)) in inputs]
    return {"shared": len(pairs),
            "certified old": sum(a["certified"] for a, _ in pairs),
            "certified new": sum(b["certified"] for _, b in pairs),
            "gained": sum(b["certified"] and not a["certified"] for a, b in pairs),
            "lost": sum(a["certified"] and not b["certified"] for a, b in pairs),
            "other extremal": [(tuple(a[c] for c in INPUT_COLUMNS), a["tf"], b["tf"], a["structure"], b["structure"])
                               for a, b in pairs if a["certified"] and b["certified"]
                               and abs(a["tf"] - b["tf"]) > SAME_TF]}


def differing_joints(old_structure: str, new_structure: str) -> list[int]:
    """The joints (1..3) whose arcs differ between two structure texts of one maneuver."""
    return [j + 1 for j, (a, b) in enumerate(zip(joint_structures(old_structure), joint_structures(new_structure)))
            if a != b]
