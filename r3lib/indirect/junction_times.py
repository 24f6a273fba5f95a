"""Sub-grid estimates of the switching points read off a collocation (paper sec. 3.4, Table 2).

:mod:`r3lib.indirect.reader` reads the arcs at grid points (Table 2's convention: the first grid
point on a bound, off it, off the old control bound); these estimates, from the grid values next to
a junction, start Newton closer to the solution.
"""
from __future__ import annotations

import numpy as np

from .structure import Arc


def touch_time(t: np.ndarray, values: np.ndarray, k: int) -> float:
    """Sub-grid estimate of a touch point at grid point k: the vertex of the parabola through
    |qd| (or |q|) at k - 1, k, k + 1, kept inside [t[k-1], t[k+1]]."""
    (a, b, _) = np.polyfit(t[k - 1 : k + 2], np.abs(values[k - 1 : k + 2]), 2)
    return float(np.clip(-b / (2 * a), t[k - 1], t[k + 1])) if a < 0 else float(t[k])


def refined_time(sol, before: Arc, after: Arc) -> float:
    """A sub-grid estimate of a switching point from the grid values next to it.

    Entry into a velocity bound: the last grid point before it, extrapolated
    linearly to the bound; exit: the first grid point after it, extrapolated
    back to the bound; switch: the zero of the piecewise linear control.  The
    estimate stays within the grid interval of the Table 2 estimate.
    """
    t = np.asarray(sol.t)
    j = before.joint - 1
    k = int(np.argmin(np.abs(t - after.start)))
    if "angle-bound" in (before.kind, after.kind) or {before.kind, after.kind} == {"velocity-bound", "held"}:
        return float(t[k])  # (hold, release: where u_i reaches or leaves its bound, which rings)
    if "singular" in (before.kind, after.kind) and "velocity-bound" not in (before.kind, after.kind):
        if abs(t[k] - after.start) > 1e-9 * t[-1]:  # a bang arc at t = 0 or tf the reader put mid-interval
            return float(after.start)
        return float(t[k])  # Table 2's time: the collocation control rings there
    if "free" in (before.kind, after.kind):
        return _free_junction_time(sol, before, after, int(np.searchsorted(t, after.start)))
    if before.kind == after.kind == "control-bound":
        u = sol.u[:, j]
        for i in range(max(k - 1, 0), min(k + 1, len(t) - 1)):
            if u[i] * before.side > 0 >= u[i + 1] * before.side:
                return float(t[i] + (t[i + 1] - t[i]) * u[i] / (u[i] - u[i + 1]))
        return float(t[k])
    qd = np.abs(sol.x[:, 3 + j])
    bound = sol.problem.qd_max[j]
    if after.kind in ("velocity-bound", "held") and k >= 2:
        gap, slope = bound - qd[k - 1], (qd[k - 1] - qd[k - 2]) / (t[k - 1] - t[k - 2])
        return float(t[k - 1] + np.clip(gap / slope if slope > 0 else 0.0, 0.0, t[k] - t[k - 1]))
    if before.kind in ("velocity-bound", "held") and k + 1 < len(t):
        gap, slope = bound - qd[k], (qd[k] - qd[k + 1]) / (t[k + 1] - t[k])
        return float(t[k] - np.clip(gap / slope if slope > 0 else 0.0, 0.0, t[k] - t[k - 1]))
    return float(t[k])


def _free_junction_time(sol, before: Arc, after: Arc, k: int) -> float:
    """Sub-grid estimate of a junction of a free arc (energy, power), grid index k of Table 2's time.

    The control is continuous there.  Free <-> saturated: the free control
    extrapolated linearly from the two grid points on the free side to +-u_max,
    kept strictly inside the grid interval before t[k] (1 % of it off its ends).
    Free <-> velocity bound (a tangential junction, qd_i has a double contact):
    the middle of that interval.
    """
    t = np.asarray(sol.t)
    h = t[k] - t[k - 1]
    mid = float(t[k] - 0.5 * h)
    bang = before if before.kind == "control-bound" else after if after.kind == "control-bound" else None
    if bang is None:
        return mid
    u = sol.u[:, before.joint - 1] * bang.side
    umax = sol.problem.umax
    i0, i1 = (k, k + 1) if before is bang else (k - 2, k - 1)  # two free grid points next to the junction
    if i0 < 0 or i1 >= len(t) or u[i1] == u[i0]:
        return mid
    slope = (u[i1] - u[i0]) / (t[i1] - t[i0])
    crossing = t[i0] + (umax - u[i0]) / slope
    return float(np.clip(crossing, t[k - 1] + 0.01 * h, t[k] - 0.01 * h))
