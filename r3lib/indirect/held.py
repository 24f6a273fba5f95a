"""Held velocity bounds: a joint on its velocity bound with its own control saturated (minimum time).

**What the collocations show.**  On a velocity-bound arc of joint i the boundary control u_i keeps
qdd_i = 0 (eqs. 17-19).  With three coupled joints qdd_i depends on all three controls, and where
the others accelerate hard the u_i that keeps qdd_i = 0 can lie beyond u_max.  Then u_i stays on
its bound and the control of another joint k keeps qd_i on its bound instead: k is *holding* the
bound, and its control lies inside its bounds without being singular.  In ``benchmarks/maneuvers.py``
(seed 1) maneuvers 1 and 9 show it over 50 to 100 ms: u_3 = +-u_max while qd_3 is on its bound, and
the average of the collocation's ringing u_2 over two grid points agrees to 0.02 V with the u_2 that
keeps qdd_3 = 0 (the structure reader read it as a singular arc of joint 2 before).

**The conditions (BDD, :mod:`r3lib.indirect.conditions`).**  H = 1 + lambda^T f + eta_i S_{3+i}^(1)
is minimized over the box |u| <= u_max subject to S_{3+i}^(1) = 0, a linear program in u.  At its
solution the controls inside their bounds have W~_k = dH/du_k = 0 and the saturated ones
W~_j u_j <= 0 (eq. 24).  On a held arc the unknowns u_k and eta_i solve qdd_i = 0 and W~_k = 0
(:func:`~r3lib.indirect.conditions.solve_controls_given`, laws ``held+-`` ... and ``holding``),
with eta_i >= 0 and W~_i u_i <= 0 checked by the verification.  Its junctions
(:func:`held_junction`, called by :mod:`r3lib.indirect.bvp`), each the continuity of H:

* *hold* (from a velocity-bound arc of joint i): u_i reaches its bound, u_i(t-) = +-u_max; where
  the controls switch instead (the arc's ``switched``, the linear program's optimum jumping to the
  other vertex), W~_k(t-) = 0 of the holder, whose control leaves its bound;
* *release* (back to it): the holder's control reaches its bound, u_k(t-) = +-u_max, the side of
  its bang arc after it; where the controls switch, W~_i(t-) = 0;
* *entry* from a bang arc of joint i with the same control side: tangency and the jump of a velocity
  entry, and W~_k(t-) = 0, since u_k jumps there and H must stay continuous;
* *exit* to such a bang arc: eta_i(t-) = 0, as at every exit;
* *handovers*: where qd_i reaches its bound while the holder rides its own, the holder must leave
  it (the entry of i with eta_k(t-) = 0 instead of W~_k(t-) = 0); where the holder reaches its own
  bound, joint i must leave its (the entry of k with eta_i(t-) = 0): H jumps by -eta S^(1)(t+)
  of the joint that leaves (:func:`r3lib.indirect.symbolic.held_bound_formulas`).

**Reading it** (:func:`held_runs`): a velocity-bound run of joint i on which u_i is saturated, with
one sign, at :data:`HELD_POINTS` or more consecutive grid points, while exactly one other joint is
off its state constraints there (but at its ends: a handover) with its control inside its bounds
at half the points or more
(the collocation's holding control rings, as a boundary control does, Remark 4).  A hold or release
counts as a switch of the controls where the mean of the holder's first (last) two holding values
does not lie on the side of its bang arc next to it, half way to its bound or more.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import StructureError
from ..problem import Problem
from . import conditions as cond
from .grid_runs import Tolerances, constrained_runs, true_runs
from .structure import Arc, Event, Structure

HELD_POINTS = 3
"""Fewest consecutive grid points of a velocity-bound run with the joint's control saturated that
the reader reads as a held arc (a boundary control's ringing reaches the bound at single points)."""

HOLDING_SHARE = 0.5
"""Share of the grid points of a held run at which the holder's control must lie inside its bounds."""


@dataclass(frozen=True)
class HeldRun:
    """Grid points first..last on which joint ``joint`` (1..3) is on its velocity bound ``side``
    with u = ``control_side`` u_max, held by joint ``holder``."""

    first: int
    last: int
    joint: int
    holder: int
    side: int
    control_side: int
    switched: tuple[bool, bool] = (False, False)


def held_runs(sol, tol: Tolerances) -> list[HeldRun]:
    """The held runs of a minimum-time collocation solution (empty unless ``tol.held``)."""
    problem = sol.problem
    if not tol.held or problem.objective != "time" or problem.qd_max is None:
        return []
    u = sol.u
    sat = np.where(np.abs(u) >= problem.umax * (1 - tol.control), np.sign(u), 0).astype(int)
    on = np.zeros(sat.shape, dtype=bool)  # a joint on a state constraint
    runs = {}
    for offset, bound, name in [(3, problem.qd_max, "qd")] + ([(0, problem.q_max, "q")] if problem.q_max is not None else []):
        for j in range(3):
            runs[name, j] = constrained_runs(sol.x[:, offset + j], bound[j], tol, f"{name}{j + 1}", sol.t, touches=True)
            for a, b, _ in runs[name, j]:
                on[a : b + 1, j] = True
    out = []
    for j in range(3):
        for a, b, side in (r for r in runs["qd", j] if r[1] > r[0]):
            out += _held_parts(u, sat, on, j, a, b, side)
    return sorted(out, key=lambda r: r.first)


def _held_parts(u: np.ndarray, sat: np.ndarray, on: np.ndarray, j: int, a: int, b: int, side: int) -> list[HeldRun]:
    """The held parts of the velocity-bound run a..b of joint j (0-based): a single velocity-bound
    grid point left at an end of the run goes to the held part (the mesh does not resolve an arc there)."""
    out = []
    for s in (1, -1):
        for c, d in true_runs(sat[a : b + 1, j] == s):
            c, d = c + a, d + a
            if d - c + 1 < HELD_POINTS:
                continue
            c = a if c - a == 1 else c
            d = b if b - d == 1 else d
            holders = [k for k in range(3) if k != j and not on[c + 1 : d, k].any()  # (a handover at an end)
                       and np.mean(sat[c : d + 1, k] == 0) >= HOLDING_SHARE]
            if len(holders) == 1:
                k = holders[0]
                switched = (_switched(u, sat, k, range(c - 1, c - 4, -1), (c, c + 1)),
                            _switched(u, sat, k, range(d + 1, d + 4), (d - 1, d)))
                out.append(HeldRun(c, d, j + 1, k + 1, side, s, switched))
    return out


def _switched(u: np.ndarray, sat: np.ndarray, k: int, outside: range, inside: tuple[int, int]) -> bool:
    """Whether the holder k's control jumps between its bang arc, at the first saturated grid point
    of ``outside`` (the nearest three, going away from the held run), and its holding control at the
    two points ``inside`` (their mean, the ringing averaged): it does unless that mean lies on the
    bang's side, at least half way to its bound."""
    n = len(u)
    bang = next((i for i in outside if 0 <= i < n and sat[i, k] != 0), None)
    if bang is None or not all(0 <= i < n for i in inside):
        return False
    mean = 0.5 * (u[inside[0], k] + u[inside[1], k])
    return not (np.sign(mean) == sat[bang, k] and abs(mean) >= 0.5 * np.max(np.abs(u[:, k])))


def with_held_runs(runs: list[tuple], helds, joint: int) -> tuple[list[tuple], dict[int, int]]:
    """The reader's runs (first, last, side, kind) of ``joint`` (1..3) with its velocity-bound runs
    cut at its held runs (kind 'held') and a 'holding' run over every held run it holds; and the
    control side and ``switched`` of each held run by its first grid point."""
    mine = [h for h in helds if h.joint == joint]
    holding = [h for h in helds if h.holder == joint]
    out = []
    for a, b, side, kind in runs:
        for h in holding:  # a handover: the holder's own bound ends (starts) where its holding starts (ends)
            a, b = (a, min(b, h.first - 1)) if a < h.first else (max(a, h.last + 1), b)
        if b < a:
            continue
        lo = a
        for h in (h for h in mine if kind == "velocity-bound" and a <= h.first and h.last <= b):
            if h.first > lo:
                out.append((lo, h.first - 1, side, kind))
            out.append((h.first, h.last, side, "held"))
            lo = h.last + 1
        if lo <= b:
            out.append((lo, b, side, kind))
    out += [(h.first, h.last, 0, "holding") for h in helds if h.holder == joint]
    return sorted(out), {h.first: (h.control_side, h.switched) for h in mine}


def check_held_event(problem: Problem, structure: Structure, e: Event) -> None:
    """Refuse the junctions of a held arc that the BVP does not implement: a held arc needs
    minimum time, one held arc at a time, its holder on bang, singular or velocity-bound arcs before and
    after its holding arc,
    and at an entry from (exit to) a bang arc the same control side on both sides."""
    held = e.after if e.after.kind == "held" else e.before
    other = e.before if held is e.after else e.after
    holding = structure.holding_arc(held)
    holder, arcs = holding.joint, structure.joint_arcs(holding.joint)
    k = arcs.index(holding)
    neighbours = arcs[max(k - 1, 0) : k] + arcs[k + 1 : k + 2]
    problems = (["it needs minimum time"] if problem.objective != "time" else []) + \
        ([f"its holder, joint {holder}, is not on bang, singular or velocity-bound arcs next to it"]
         if len(neighbours) < 2 or any(a.kind not in ("control-bound", "singular", "velocity-bound")
                                       for a in neighbours) else []) + \
        (["another held arc overlaps it"] if any(a.kind == "held" and a is not held and a.start < held.end
                                                 and held.start < a.end for a in structure.arcs) else []) + \
        ([f"its control side differs from the {other.kind} arc next to it"]
         if other.kind == "control-bound" and other.side != held.control_side else []) + \
        ([f"it joins a {other.kind} arc"] if other.kind not in ("control-bound", "velocity-bound") else []) + \
        ([f"its holder, joint {holder}, leaves a velocity-bound arc at a hold (or goes on one at a release)"]
         if e.kind in ("hold", "release") and len(neighbours) == 2
         and neighbours[0 if e.kind == "hold" else 1].kind == "velocity-bound" else []) + \
        (["its holder's arc after a release is singular"]
         if e.kind == "release" and len(neighbours) == 2 and neighbours[1].kind == "singular" else [])
    if problems:
        raise StructureError(f"the held velocity bound of joint {e.joint} at t = {e.time:.4g}: " + "; ".join(problems))


def held_junction(problem: Problem, event: Event, law_before: tuple, law_after: tuple, af, y_minus,
                  tangent: list) -> list | None:
    """The conditions of a junction of a held arc (the module's list; ``af`` the arc functions of
    the law before it, ``tangent`` the entry's tangency), or None for any other junction."""
    j = event.joint - 1
    if event.kind in ("hold", "release"):
        held = event.after if event.kind == "hold" else event.before
        k = law_before.index("holding") if event.kind == "release" else law_after.index("holding")
        if held.switched[event.kind == "release"]:  # the controls switch: W~ of the one that leaves its bound
            return [af.switching(y_minus)[1][j if event.kind == "release" else k]]
        # the boundary control of joint i (or the holder's) reaches its bound
        m, side = (j, held.control_side) if event.kind == "hold" else (k, cond.law_side(law_after[k]))
        return [af.controls(y_minus)[0][m] - side * problem.umax]
    if event.kind == "entry" and event.before.kind == "holding":  # a handover: the held joint leaves as k enters
        return tangent + [af.controls(y_minus)[1][_held_index(law_before)]]
    if event.kind == "entry" and event.after.kind == "held":
        k = law_after.index("holding")
        if cond.law_kind(law_before[k]) == "velocity":  # a handover: the holder leaves its bound, eta_k(t-) = 0
            return tangent + [af.controls(y_minus)[1][k]]
        return tangent + [af.switching(y_minus)[1][k]]  # the holder's control jumps: W~_k(t-) = 0
    return None


def _held_index(law) -> int:
    """The joint (0-based) on a held velocity bound under ``law``."""
    return next(i for i, e in enumerate(law) if cond.law_kind(e) == "held")


HOLD_MATCH = 1e-3
"""How close (a share of tf) a junction of another joint must lie to an end of the excess for
:func:`with_held_excess` to take that joint for the holder."""


def with_held_excess(trial) -> Structure | None:
    """The structure of a rejected shooting solution ``trial`` (minimum time) with a held arc where
    the boundary control u_i of a velocity-bound arc of joint i lies beyond u_max: joint i held with
    u_i on the bound it exceeds, another joint k holding it, over the excess, whose ends are the
    hold and the release.

    * From the entry on (the bang arc before it on the same side), up to a junction of k: the
      release switched (the linear program's optimum jumps to the other vertex: k's control to its
      bang arc after the junction, u_i to its boundary control).  On maneuver 18 of
      ``benchmarks/maneuvers.py`` the BVP with a 4 ms bang arc of u2 across the entry of qd3 (read
      from the regularized collocation, :func:`r3lib.hybrid.solve`) converged with u3 15 % beyond
      u_max over the 0.25 ms from that entry to u2's switch; held so, it is certified.
    * From a junction of k inside the arc (k's control switches, and with it u_i's boundary control
      jumps beyond u_max): the hold switched, the release where the excess ends (k's control reaches
      its bound) or, at a junction of k there, switched.  Maneuver 47: u3 2.6 % beyond u_max for 15 ms
      from u2's switch inside qd3's bound.

    k's arc that ends at the release, where it began before the hold, is replaced (its neighbour
    before it extended to the hold); k's arcs are cut at the hold and the release.  None where no
    velocity-bound arc's boundary control exceeds its bound so."""
    problem, traj, structure = trial.problem, trial.trajectory, trial.structure
    if problem.objective != "time" or problem.qd_max is None:
        return None
    for arc in (a for a in structure.arcs if a.kind == "velocity-bound"):
        inside = np.nonzero((traj.t > arc.start) & (traj.t < arc.end))[0]
        excess = np.abs(traj.u[inside, arc.joint - 1]) > problem.umax
        for lo, hi in true_runs(excess):
            t_end = arc.end if hi == len(inside) - 1 else float(traj.t[inside[hi + 1]])
            held = _held_arcs(structure, arc, float(traj.t[inside[lo]]) if lo else arc.start, t_end,
                              int(np.sign(traj.u[inside[lo], arc.joint - 1])))
            if held is not None:
                return held
    return None


def _junction_near(structure: Structure, joints, time: float, within: tuple[float, float]) -> Arc | None:
    """The arc of ``joints`` whose end (a junction inside ``within``) lies nearest ``time``, if
    within HOLD_MATCH tf of it; else None."""
    ends = [a for j in joints for a in structure.joint_arcs(j)[:-1] if within[0] < a.end < within[1]]
    best = min(ends, key=lambda a: abs(a.end - time), default=None)
    return best if best is not None and abs(best.end - time) <= HOLD_MATCH * structure.tf else None


def _held_arcs(structure: Structure, arc: Arc, t_start: float, t_end: float, control_side: int) -> Structure | None:
    """:func:`with_held_excess`'s structure for the velocity-bound ``arc`` whose boundary control
    exceeds its bound on ``control_side`` over [t_start, t_end], or None."""
    i, others = arc.joint, [j for j in (1, 2, 3) if j != arc.joint]
    if t_start == arc.start:  # from the entry: the holder switches where the excess ends
        before = [a for a in structure.joint_arcs(i) if a.end == arc.start]
        last = _junction_near(structure, others, t_end, (arc.start, arc.end))
        if not before or before[0].kind != "control-bound" or before[0].side != control_side or last is None:
            return None
        k, hold, release, switched = last.joint, arc.start, last.end, (False, True)
    else:  # from a switch of the holder inside the arc
        first = _junction_near(structure, others, t_start, (arc.start, arc.end))
        if first is None:
            return None
        k, hold = first.joint, first.end
        last = _junction_near(structure, [k], t_end, (hold, arc.end))
        release, switched = (last.end, (True, True)) if last is not None else (t_end, (True, False))
    mine = structure.joint_arcs(k)
    spanning = next((a for a in mine if a.start < hold and a.end == release), None)
    if spanning is not None:  # a bang arc in place of the holding control
        n = mine.index(spanning)
        if n == 0:
            return None
        kept = [a for a in mine if a.end <= spanning.start and a is not mine[n - 1]] + [replace(mine[n - 1], end=hold)]
    else:
        kept = [a for a in mine if a.end <= hold] + [replace(a, end=hold) for a in mine if a.start < hold < a.end]
    kept += [a for a in mine if a.start >= release] + [replace(a, start=release) for a in mine
                                                         if a.start < release < a.end]
    parts = [replace(arc, end=hold)] if hold > arc.start else []
    arcs = [a for a in structure.arcs if a.joint not in (i, k)] + kept + [Arc("holding", k, hold, release, 0)] + \
        [a for a in structure.joint_arcs(i) if a is not arc] + parts + \
        [Arc("held", i, hold, release, arc.side, control_side, switched), replace(arc, start=release)]
    try:
        return Structure(tuple(arcs), structure.tf, structure.objective, touches=structure.touches)
    except (StructureError, ValueError):
        return None
