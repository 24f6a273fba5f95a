"""Runs of grid points where a collocation state is on its bound, and the structure reader's tolerances.

:mod:`r3lib.indirect.reader` reads the switching structure from these runs (state constraints
are read from the states, never from the oscillating controls, Remark 4);
:mod:`r3lib.indirect.cruise` reads its cruises from them too.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import StructureError


@dataclass(frozen=True)
class Tolerances:
    """Tolerances of :func:`read_structure`.

    state : relative distance to a state bound that counts as on it (IPOPT
        leaves qd about 1e-7 inside an active bound).
    gap_points, gap_depth : interior grid points of a constrained arc where the
        collocation state leaves the bound (the oscillation of Remark 4) are
        bridged if there are at most ``gap_points`` in a row and none is farther
        than ``gap_depth`` (relative) from the bound.
    control : relative distance to u_max that counts as saturated.
    angle_touch : read a minimum-time q_i on its angle bound at up to this many consecutive
        grid points as a touch point (an 'angle-touch' event at the point nearest the bound);
        a longer run is an angle-bound arc.
    singular : read a minimum-time control that lies inside its bounds at two or more
        consecutive grid points as a singular arc (else that is refused); single saturated
        grid points between such runs are bridged (the collocation's control rings on a
        singular arc, as it oscillates on a constrained one, Remark 4).
    cruise : if > 0 (minimum time), read a velocity-bound arc of joint c as a cruise
        (:mod:`r3lib.indirect.cruise`) where, on its inner grid points, every other joint's
        switching function estimate stays below ``cruise`` times its largest magnitude over
        the motion: the other joints get a ``cruise`` arc over the same interval.
    held : read a minimum-time velocity-bound run on which the joint's own control is saturated
        as a held arc, kept by the control of another joint (:mod:`r3lib.indirect.held`).
    free_bounds : (with ``cruise``) read the free joints' own velocity bounds as long cruises
        allow: a cruise goes on where all three joints are on their bounds at once, a stretch
        of small switching functions that reaches past the riding joints' exit is cut to their
        bound, and a free joint's velocity bound at the single grid point next to a cruise is a
        velocity-bound arc that ends where the cruise starts (or starts where it ends) rather
        than part of the free motion.  Tried on the last mesh only
        (:data:`r3lib.indirect.hypotheses.FREE_BOUNDS_TOLERANCES`).
    """

    state: float = 1e-5
    gap_points: int = 2
    gap_depth: float = 0.05
    control: float = 1e-3
    angle_touch: int = 3
    singular: bool = False
    cruise: float = 0.0
    held: bool = False
    free_bounds: bool = False


BRIDGING_TOLERANCES = Tolerances(gap_points=8, gap_depth=1e-3)
"""Second try of the structure reader (the trade-off, :mod:`r3lib.hybrid`): close to the minimum time
the collocation's qd leaves an active bound by 1e-5 to 3e-4 (relative) for up to 5 grid points
in a row (Remark 4), which the default reader takes for two arcs with a free arc between."""


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [i, k] (inclusive) of consecutive True entries."""
    runs, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if not m and start is not None:
            runs.append((start, i - 1))
            start = None
    if start is not None:
        runs.append((start, len(mask) - 1))
    return runs


def _bridge(runs: list[tuple[int, int]], closeness: np.ndarray, tol: Tolerances) -> list[tuple[int, int]]:
    """Merge runs separated by short shallow gaps (Remark 4 oscillations)."""
    merged: list[tuple[int, int]] = []
    for run in runs:
        if merged:
            gap = range(merged[-1][1] + 1, run[0])
            if len(gap) <= tol.gap_points and all(closeness[k] <= tol.gap_depth for k in gap):
                merged[-1] = (merged[-1][0], run[1])
                continue
        merged.append(run)
    return merged


def constrained_runs(values: np.ndarray, bound: float, tol: Tolerances, what: str,
                     t: np.ndarray | None = None, touches: bool = False,
                     touch_points: int = 1) -> list[tuple[int, int, int]]:
    """Grid-index ranges (first, last, side) where |values| is on ``bound``.

    A bound met at a single grid point (at up to ``touch_points`` consecutive ones) is a
    touch point: returned as (k, k, side), k the point nearest the bound, if ``touches``;
    at a single grid point without ``touches`` a StructureError.  Raises StructureError for
    a bound met at the first or last grid point (the end points are fixed inside).
    """
    dist = (bound - np.abs(values)) / bound
    out = []
    for side in (1, -1):
        on = (dist <= tol.state) & (np.sign(values) == side)
        closeness = np.where(np.sign(values) == side, dist, np.inf)
        for a, b in _bridge(true_runs(on), closeness, tol):
            if a == b and not (touches and 0 < a < len(values) - 1):
                raise StructureError(f"{what} touches its bound at a single grid point {a}: a touch point",
                                     () if t is None else (t[a],))
            if a == 0 or b == len(values) - 1:
                raise StructureError(f"{what} is on its bound at an end point of the motion",
                                     () if t is None else (t[a], t[b]))
            if touches and b - a < touch_points:
                a = b = a + int(np.argmax(np.abs(values[a : b + 1])))
            out.append((a, b, side))
    return sorted(out)
