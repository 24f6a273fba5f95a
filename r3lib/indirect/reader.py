"""Reading the switching structure off a collocation solution (paper sec. 3.4, Table 2, Fig. 4).

:func:`read_structure` reads state constraints from the states (and the bound
multipliers), never from the controls, which oscillate on constrained arcs
(Remark 4).  It refuses (:class:`~r3lib.errors.StructureError`, with the times
where it met the trouble) what it cannot classify: switches closer than the
grid resolves, controls between their bounds in a time optimal motion
(singular arcs), events of two joints in one grid interval.  A velocity bound
met at a single grid point of a minimum-time solution is a touch point; so is an
angle bound met at up to ``Tolerances.angle_touch`` consecutive grid points (the mesh
cannot tell such a run from a short boundary arc: the touch hypothesis is tried first, a
reader with ``angle_touch = 1`` reads the run as an angle-bound arc next,
:data:`r3lib.indirect.hypotheses.ANGLE_ARC_TOLERANCES`, and the verification judges); a longer run is an
angle-bound arc (its junction times at the first grid points on and off the bound).
``Structure.grid_times`` are the estimated switching times in Table 2's
convention: the first grid point on the bound (entry), the first grid point
off it (exit), the first grid point off the old control bound (switch); the
arcs themselves carry sub-grid refinements of these (:func:`~r3lib.indirect.junction_times.refined_time`),
which start Newton closer to the solution.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import StructureError
from .cruise import cruise_runs
from .held import held_runs, with_held_runs
from .junction_times import refined_time, touch_time
from .grid_runs import BRIDGING_TOLERANCES, Tolerances, constrained_runs, true_runs  # noqa: F401 (the API)
from .structure import TOUCH_KINDS, Arc, Structure, Touch


def _check_separation(runs: list[tuple[int, int, int]], what: str) -> None:
    for (a0, b0, _), (a1, b1, _) in zip(runs[:-1], runs[1:]):
        if a1 - b0 <= 1:
            raise StructureError(f"{what}: constrained arcs at grid points {b0} and {a1} are not separated")


def _control_segments(t, u, umax, lo, hi, t_end, tol: Tolerances, joint: int, objective: str,
                      touches: tuple[int, ...] = ()) -> list[Arc]:
    """Arcs of control u_j from t[lo] to t_end, read from the controls at grid points lo..hi
    (a part of the motion where joint j is not on a state constraint; ``touches``: grid indices
    of its touch points)."""
    sat = np.where(np.abs(u) >= umax * (1 - tol.control), np.sign(u), 0).astype(int)
    if objective == "time":
        if tol.singular:
            edges = (int(np.sign(u[0])), int(np.sign(u[-1])))
            return _singular_segments(t, _bang_through_touches(sat, touches), lo, hi, t_end, joint, len(t) - 1, edges)
        return _bang_segments(t, sat, lo, hi, t_end, joint)
    return _saturation_segments(t, sat, lo, hi, t_end, joint)


def _bang_segments(t, sat, lo, hi, t_end, joint) -> list[Arc]:
    """Bang-bang arcs of a time optimal control: saturated except at isolated grid points."""
    idx = range(lo, hi + 1)
    inner = [k for k in idx if sat[k] == 0 and lo < k < hi]
    pairs = [(k0, k1) for k0, k1 in zip(inner[:-1], inner[1:]) if k1 == k0 + 1]
    if pairs:
        k0, k1 = pairs[0]
        raise StructureError(
            f"u{joint} lies between its bounds at consecutive grid points t = {t[k0]:.4g}, {t[k1]:.4g}: "
            "a singular arc or a cluster of switches the grid does not resolve",
            sorted({t[k] for pair in pairs for k in pair}),
        )
    signs = [(k, sat[k]) for k in idx if sat[k] != 0]
    if not signs:
        raise StructureError(f"u{joint} never reaches a bound on [{t[lo]:.4g}, {t_end:.4g}]", (t[lo], t_end))
    arcs, start, side, prev_k, clusters = [], t[lo], signs[0][1], signs[0][0], []
    for k, s in signs[1:]:
        if s != side:
            switch_k = prev_k + 1  # first grid point off the old bound (Table 2's convention)
            if arcs and switch_k - _index(t, arcs[-1].end) <= 2:
                clusters += [arcs[-1].end, t[switch_k]]
            arcs.append(Arc("control-bound", joint, start, t[switch_k], side))
            start, side = t[switch_k], s
        prev_k = k
    if clusters:
        raise StructureError(f"u{joint} switches twice within two grid intervals near t = {clusters[1]:.4g}: "
                             "a cluster of switches", clusters)
    return _ending_inside(arcs, "control-bound", joint, start, t_end, side, t)


def _ending_inside(arcs: list[Arc], kind: str, joint: int, start: float, t_end: float, side: int, t) -> list[Arc]:
    """``arcs`` and the last one [start, t_end]; where that has no length (a switch at the final grid
    point), it starts in the middle of the last grid interval instead."""
    if start >= t_end:
        start = 0.5 * (t[-2] + t[-1])
        if not arcs:  # nothing before it on this segment (its other points went to a cruise)
            raise StructureError(f"u{joint} switches in the last grid interval of a segment next to a cruise: "
                                 "not resolved by the grid", (t[-2], t[-1]))
        last = arcs.pop()
        if last.start >= start:
            raise StructureError(f"u{joint} switches twice in the last grid interval: a cluster of switches",
                                 (t[-2], t[-1]))
        arcs.append(Arc(last.kind, last.joint, last.start, start, last.side))
    arcs.append(Arc(kind, joint, start, t_end, side))
    return arcs


def _bang_through_touches(sat: np.ndarray, touches) -> np.ndarray:
    """A touch point keeps the bang control on both sides (the law does not change there): the
    unsaturated grid points at and next to it take the sign of the saturated point before them."""
    sat = sat.copy()
    for a, b in true_runs(sat == 0):
        if a > 0 and any(a - 1 <= k <= b for k in touches):  # the run holds k or starts right after it
            sat[a : b + 1] = sat[a - 1]
    return sat


SINGULAR = 2
"""Label of a grid point on a singular arc in :func:`_singular_segments`."""


def _singular_segments(t, sat, lo, hi, t_end, joint, last: int, edges: tuple[int, int] = (0, 0)) -> list[Arc]:
    """Bang and singular arcs of a time optimal control at grid points lo..hi.

    Runs of two or more unsaturated grid points are singular arcs, joined across single
    saturated points (ringing); a single unsaturated point is a bang-bang switch.  Each arc
    starts at its first grid point (Table 2's convention).  A singular arc may start or end at a
    velocity-bound arc (the part starts after grid point 0 or ends before ``last``).  At t = 0
    (tf) it would have to meet W~_j = dW~_j/dt = 0 with no junction time to spare, one condition
    too many: there it gets a bang arc of half the first (last) grid interval before (after) it,
    on the side of the control at that end point (``edges``, the signs of u_j at t = 0 and tf),
    whose length Newton finds; with a control of zero there it is refused.
    """
    labels = np.array(sat[lo : hi + 1], dtype=int)
    for a, b in true_runs(labels == 0):
        if b > a:
            labels[a : b + 1] = SINGULAR
    for a, b in true_runs(labels != SINGULAR):
        if a == b and 0 < a < len(labels) - 1:
            labels[a] = SINGULAR
    for k in range(len(labels) - 2, -1, -1):  # an isolated unsaturated point takes the label after it
        if labels[k] == 0:
            labels[k] = labels[k + 1]
    if labels[-1] == 0 and len(labels) > 1:  # ... or, at the end of the part, the one before it
        labels[-1] = labels[-2]
    if labels[-1] == 0:
        raise StructureError(f"u{joint} never reaches a bound on [{t[lo]:.4g}, {t_end:.4g}]", (t[lo], t_end))
    at_ends = (labels[0] == SINGULAR and lo == 0, labels[-1] == SINGULAR and hi == last)
    if any(end and side == 0 for end, side in zip(at_ends, edges)):
        where = t[lo] if at_ends[0] and edges[0] == 0 else t_end
        raise StructureError(f"u{joint} lies inside its bounds at t = {where:.4g}, the start or end of the motion, "
                             "with no sign there for the bang arc before (after) a singular arc", (where,))
    arcs, start = [], t[lo]
    runs = _label_runs(labels)
    for (a, _), nxt in zip(runs, runs[1:] + [None]):
        kind, side = ("singular", 0) if labels[a] == SINGULAR else ("control-bound", int(labels[a]))
        if nxt is None:
            arcs = _ending_inside(arcs, kind, joint, start, t_end, side, t)
            break
        arcs.append(Arc(kind, joint, start, t[lo + nxt[0]], side))
        start = t[lo + nxt[0]]
    if at_ends[0]:
        cut = 0.5 * (t[0] + t[1])
        arcs[:1] = [Arc("control-bound", joint, 0.0, cut, edges[0]), replace(arcs[0], start=cut)]
    if at_ends[1]:
        cut = 0.5 * (t[-2] + t[-1])
        arcs[-1:] = [replace(arcs[-1], end=cut), Arc("control-bound", joint, cut, t_end, edges[1])]
    return arcs


def _label_runs(labels: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges of equal consecutive labels."""
    cuts = [0] + [k for k in range(1, len(labels)) if labels[k] != labels[k - 1]] + [len(labels)]
    return [(a, b - 1) for a, b in zip(cuts[:-1], cuts[1:])]


def _index(t, time) -> int:
    return int(np.argmin(np.abs(t - time)))


def _saturation_segments(t, sat, lo, hi, t_end, joint) -> list[Arc]:
    """Free and saturated arcs of a control of the energy or power objective.

    A saturated arc runs from its first saturated grid point to the first grid
    point off the bound (from t[lo] if it starts there); a single saturated
    grid point inside the part counts as free (it only touches the bound); one
    at the final time starts a short saturated arc in the middle of the last
    grid interval (if it only touches, shooting shrinks that arc to nothing
    and refuses it).
    """
    arcs, start = [], t[lo]
    for a, b in true_runs(sat[lo : hi + 1] != 0):
        a, b = a + lo, b + lo
        if a == b and lo < a < hi:
            continue
        if np.any(sat[a : b + 1] != sat[a]):
            raise StructureError(f"u{joint} goes from one bound to the other at t = {t[a]:.4g} without a free arc",
                                 (t[a],))
        t_a = start if a == lo else t[a]
        t_b = t_end if b == hi else t[b + 1]
        if t_b <= t_a:  # saturated at the final grid point only: a short arc ending at tf
            t_a = t[a] - 0.5 * (t[a] - t[a - 1])
        if t_a > start:
            arcs.append(Arc("free", joint, start, t_a, 0))
        arcs.append(Arc("control-bound", joint, t_a, t_b, int(sat[a])))
        start = t_b
    if start < t_end:
        arcs.append(Arc("free", joint, start, t_end, 0))
    return arcs


def touching_state(sol, kind: str, joint: int) -> np.ndarray:
    """The state whose bound a touch point of ``kind`` ('velocity' or 'angle') of ``joint``
    (1..3) meets: qd_joint or q_joint at the grid points."""
    return sol.x[:, 2 + joint] if kind == "velocity" else sol.x[:, joint - 1]


LINKED = ("cruise", "holding")
"""Arcs whose junctions are another joint's events (a riding or a held joint's)."""


def _joint_arcs(sol, joint: int, tol: Tolerances, cruises: tuple = (),
                helds: tuple = ()) -> tuple[list[Arc], list[tuple[int, str]]]:
    """All arcs of one joint (1..3): state constrained ones from the states, the rest from u;
    and its touch points (minimum time only) as (grid index, 'velocity' or 'angle'); a cruise arc
    over each of ``cruises`` (grid ranges of another joint's velocity-bound run, :func:`cruise_runs`);
    held and holding arcs of ``helds`` (:func:`~r3lib.indirect.held.held_runs`)."""
    problem = sol.problem
    t, j = sol.t, joint - 1
    time_optimal = problem.objective == "time"
    runs = []
    if problem.qd_max is not None:
        runs += [(a, b, s, "velocity-bound") for a, b, s in
                 constrained_runs(sol.x[:, 3 + j], problem.qd_max[j], tol, f"qd{joint}", t, touches=time_optimal)]
    if problem.q_max is not None:
        runs += [(a, b, s, "angle-bound") for a, b, s in
                 constrained_runs(sol.x[:, j], problem.q_max[j], tol, f"q{joint}", t, touches=time_optimal,
                                  touch_points=tol.angle_touch)]
    mine = [(a, b) for a, b, riding in cruises if joint not in riding]
    runs, cut = _outside_cruises(runs, mine, joint, t, tol.free_bounds)
    runs = sorted(runs)  # velocity and angle runs in time order
    _check_separation([(a, b, s) for a, b, s, _ in runs], f"joint {joint}")
    runs, control = with_held_runs(sorted(runs + [(a, b, 0, "cruise") for a, b in mine]), helds, joint)
    touches = [(a, kind.split("-")[0]) for a, b, _, kind in runs if a == b and (a, b) not in cut]
    at = tuple(k for k, _ in touches)
    arcs, lo = [], 0
    for a, b, side, kind in (r for r in runs if r[0] < r[1] or (r[0], r[1]) in cut):
        start = t[a]
        if a > lo and _between_bound_and_cruise(sol, j, lo, a - 1, tol, arcs[-1].kind if arcs else "", kind):
            if kind == "velocity-bound":  # it goes onto its bound as the cruise ends
                start = t[lo]
            else:  # it leaves its bound as the cruise starts
                arcs[-1] = replace(arcs[-1], end=t[a])
        elif a > lo:  # a cruise adjoins the velocity-bound arc of a free joint that it starts or ends
            after_cruise = bool(arcs) and arcs[-1].kind in LINKED
            arcs += _segments_next_to_cruises(sol, j, lo, a - 1, tol, at, after_cruise, kind in LINKED)
        exit_k = b + 1  # first grid point off the bound
        arcs.append(Arc(kind, joint, start, t[exit_k], side, *(control[a] if kind == "held" else ())))
        lo = exit_k
    n = len(t) - 1
    if lo >= n:
        raise StructureError(f"qd{joint} leaves its bound in the last grid interval: not resolved by the grid",
                             (t[n - 1], t[n]))
    arcs += _segments_next_to_cruises(sol, j, lo, n, tol, at, bool(arcs) and arcs[-1].kind in LINKED, False)
    return arcs, touches


CRUISE_EDGE_POINTS = 2
"""Unsaturated grid points next to a cruise that the reader gives to it: the collocation's free
control starts (or stops) moving freely a grid point or two before the grid resolves the junction."""


def _between_bound_and_cruise(sol, j: int, lo: int, hi: int, tol: Tolerances, before: str, after: str) -> bool:
    """True when grid points lo..hi of joint j (0-based) lie between its velocity-bound arc and a
    cruise (or a holding arc), are at most CRUISE_EDGE_POINTS, and none has a saturated control: the
    collocation's free joint leaves its bound (or reaches it) a grid point early, and the reader lets
    its arc end (or start) with the cruise, as the free motion allows (a handover, where the holder
    leaves its bound as it starts holding, or reaches it as it stops)."""
    saturated = np.abs(sol.u[lo : hi + 1, j]) >= sol.problem.umax * (1 - tol.control)
    return {before, after} in ({"cruise", "velocity-bound"}, {"holding", "velocity-bound"}) \
        and hi - lo + 1 <= CRUISE_EDGE_POINTS \
        and not saturated.any()


def _segments_next_to_cruises(sol, j: int, lo: int, hi: int, tol: Tolerances, touches: tuple,
                              after_cruise: bool, before_cruise: bool) -> list[Arc]:
    """The control arcs of joint j (0-based) on grid points lo..hi (to t[hi + 1], or tf at the end),
    read without up to CRUISE_EDGE_POINTS points at an end that adjoins a cruise where the control is
    unsaturated or its switching function estimate already as small as on a cruise (``tol.cruise``):
    the collocation's free motion there starts (or ends) inside the grid interval of the junction."""
    t, u, problem = sol.t, sol.u[:, j], sol.problem
    t_start, t_end = t[lo], t[min(hi + 1, len(t) - 1)]
    edge = np.abs(u) < problem.umax * (1 - tol.control)
    if before_cruise or after_cruise:
        w = np.abs(sol.switching_functions()[:, j])
        edge |= w <= tol.cruise * np.max(w)
    for _ in range(CRUISE_EDGE_POINTS):
        if before_cruise and hi > lo and edge[hi]:
            hi -= 1
        if after_cruise and lo < hi and edge[lo]:
            lo += 1
    arcs = _control_segments(t, u, problem.umax, lo, hi, t_end, tol, j + 1, problem.objective, touches)
    if arcs and arcs[0].start != t_start:
        arcs[0] = Arc(arcs[0].kind, arcs[0].joint, t_start, arcs[0].end, arcs[0].side)
    return arcs


def _outside_cruises(runs: list, cruises: list, joint: int, t: np.ndarray,
                     free_bounds: bool = False) -> tuple[list, set]:
    """A free joint's constrained runs with the parts inside the cruises dropped (the cruise's motion
    is the second criterion's, and so is a velocity touch point at the grid point next to one,
    unless ``free_bounds``): a velocity-bound run across an end of a cruise keeps its part outside,
    which then ends (or starts) with the cruise.  With ``free_bounds`` a single grid point next to a
    cruise, left of such a run or a touch point, is such an arc too (the joint reaches its bound in
    the grid interval before the cruise: maneuver 45 of the random benchmark, where as free motion
    the BVP's qd2 ends 40 % beyond its bound at the cruise's start).  Returns the runs and the
    (first, last) of those single points.  Refuses an angle bound across an end and a run across a
    whole cruise (two joints would ride)."""
    out, cut = [], set()
    for r in runs:
        a_r, b_r, side, kind = r
        for a, b in cruises:
            if b_r < a - 1 or b + 1 < a_r:
                continue
            if free_bounds and a_r == b_r and kind == "velocity-bound" and a_r in (a - 1, b + 1):
                cut.add((a_r, b_r))  # a touch next to the cruise: an arc to (or from) it
                continue
            if a <= a_r and b_r <= b or (a_r == b_r and kind == "velocity-bound"):  # inside, or a touch next to it
                break
            if (a_r < a and b < b_r) or kind != "velocity-bound":
                where = "across the" if a_r < a and b < b_r else "at an end of the"
                raise StructureError(f"{'qd' if kind == 'velocity-bound' else 'q'}{joint} is on its bound {where} "
                                     f"cruise from t = {t[a]:.4g} to {t[b + 1]:.4g}: not implemented", (t[a], t[b + 1]))
            a_r, b_r = (a_r, a - 1) if a_r < a else (b + 1, b_r)
            if free_bounds:
                cut.add((a_r, b_r))
        else:
            out.append((a_r, b_r, side, kind))
    return out, {c for c in cut if any(r[:2] == c for r in out)}


def read_structure(sol, tol: Tolerances | None = None) -> Structure:
    """The switching structure of a collocation solution (sec. 3.4, Table 2's estimates).

    ``sol`` is a :class:`~r3lib.collocation.CollocationSolution`.  The arcs
    carry sub-grid estimates of the switching points (:func:`~r3lib.indirect.junction_times.refined_time`);
    ``grid_times`` keeps the grid times of Table 2's convention.  Raises
    StructureError naming what it met when the structure is not clear.
    """
    tol = tol or Tolerances()
    cruises, helds = tuple(cruise_runs(sol, tol)), tuple(held_runs(sol, tol))
    read = [_joint_arcs(sol, j, tol, cruises, helds) for j in (1, 2, 3)]
    per_joint = [arcs for arcs, _ in read]
    touch_points = [(j, k, kind, touching_state(sol, kind, j)) for j, (_, ks) in zip((1, 2, 3), read)
                    for k, kind in ks]
    grid = Structure(tuple(a for arcs in per_joint for a in arcs), float(sol.tf), sol.problem.objective,
                     touches=tuple(Touch(j, float(sol.t[k]), int(np.sign(v[k])), kind)
                                   for j, k, kind, v in touch_points))
    touches = tuple(Touch(j, touch_time(sol.t, v, k), int(np.sign(v[k])), kind) for j, k, kind, v in touch_points)
    refined = []
    junctions = [[refined_time(sol, a, b) for a, b in zip(arcs[:-1], arcs[1:])] for arcs in per_joint]
    riding = {}  # grid time of a cruise's entry or exit -> the riding joint's refined junction time
    for a, b, joints in cruises:
        for c in joints:
            arcs, times = per_joint[c - 1], junctions[c - 1]
            riding |= {arc.start: v for arc, v in zip(arcs[1:], times) if arc.start == sol.t[a]}
            riding |= {arc.end: v for arc, v in zip(arcs[:-1], times) if arc.end == sol.t[b + 1]}
    for h in helds:  # the holder's junctions are the held joint's
        arcs, times = per_joint[h.joint - 1], junctions[h.joint - 1]
        riding |= {a.end: v for a, b, v in zip(arcs[:-1], arcs[1:], times) if "held" in (a.kind, b.kind)}
    for arcs, times in zip(per_joint, junctions):
        times = [riding[b.start] if {a.kind, b.kind} & set(LINKED) else v for a, b, v in zip(arcs[:-1], arcs[1:], times)]
        bounds = [0.0] + times + [float(sol.tf)]
        if np.any(np.diff(bounds) <= 0):
            k = int(np.argmin(np.diff(bounds)))
            raise StructureError(f"junctions of joint {arcs[0].joint} at t = {bounds[k]:.4g} and {bounds[k + 1]:.4g} "
                                 "fall in one grid interval: a cluster the grid does not resolve",
                                 (bounds[k], bounds[k + 1]))
        refined += [replace(a, start=lo, end=hi) for a, lo, hi in zip(arcs, bounds[:-1], bounds[1:])]
    refined = _at_touch_switches(sol, refined, touches, [(j, k, kind) for j, k, kind, _ in touch_points])
    structure = Structure(tuple(refined), float(sol.tf), sol.problem.objective,
                          grid_times=tuple(grid.switching_times), touches=touches)
    if tol.singular:
        structure = _separated(structure, sol.t)
    _check_distinct_events(structure, sol.t)
    return structure


def _at_touch_switches(sol, arcs: list[Arc], touches: tuple[Touch, ...], points: list) -> list[Arc]:
    """``arcs`` (per joint in time order) with the switch of joint j moved onto its velocity touch
    point where u_j lies beyond half its bounds on opposite sides at the grid points next to the
    touch point (k - 1 and k + 1) and that switch is the only one of j between them: qd_j rises to
    its bound and falls back at once, a touch-switch (:data:`~r3lib.indirect.structure.TOUCH_SWITCH`;
    qd3 of benchmark maneuver 18 at t = 0.433 s).  ``points``: (joint, grid index, kind) of each touch."""
    out, t, u = list(arcs), sol.t, sol.u / sol.problem.umax
    for touch, (j, k, kind) in zip(touches, points):
        if kind != "velocity" or not 0 < k < len(t) - 1 or u[k - 1, j - 1] * u[k + 1, j - 1] >= -0.25:
            continue
        pairs = [(a, b) for a, b in zip(out[:-1], out[1:]) if a.joint == b.joint == j and a.end == b.start
                 and a.kind == b.kind == "control-bound" and t[k - 1] <= a.end <= t[k + 1]]
        if len(pairs) == 1 and pairs[0][0].start < touch.time < pairs[0][1].end:
            a, b = pairs[0]
            out[out.index(a)], out[out.index(b)] = replace(a, end=touch.time), replace(b, start=touch.time)
    return out


DISTINCT_EVENTS = 1e-3
"""Events closer than this fraction of the smallest grid interval are not told apart by the grid."""


def _separated(structure: Structure, t: np.ndarray) -> Structure:
    """The singular hypothesis puts junctions on grid points, where events of two joints can
    coincide: move each such later junction a hundredth of its grid interval on (the order is then
    a guess, which Newton and the verification judge)."""
    arcs, previous, close = list(structure.arcs), -1.0, 2 * DISTINCT_EVENTS * float(np.min(np.diff(t)))
    for event in structure.events:
        time = event.time
        if event.kind not in TOUCH_KINDS.values() and time - previous < close:  # closer than _check_distinct_events allows
            i = min(int(np.searchsorted(t, time, side="right")), len(t) - 1)
            time = previous + 0.01 * (t[i] - t[i - 1])
            if time >= min(event.after.end, structure.tf) or event.before not in arcs or event.after not in arcs:
                return structure
            before, after = arcs.index(event.before), arcs.index(event.after)
            arcs[before] = replace(event.before, end=time)
            arcs[after] = replace(event.after, start=time)
        previous = time
    return Structure(tuple(arcs), structure.tf, structure.objective, structure.grid_times, structure.touches)


def _check_distinct_events(structure: Structure, t: np.ndarray) -> None:
    events = structure.events
    h = float(np.min(np.diff(t)))
    for a, b in zip(events[:-1], events[1:]):
        if b.time - a.time < DISTINCT_EVENTS * h:
            raise StructureError(
                f"the {a.kind} of joint {a.joint} and the {b.kind} of joint {b.joint} fall together at "
                f"t = {a.time:.4g}: their order is not resolved by the grid", (a.time, b.time)
            )
