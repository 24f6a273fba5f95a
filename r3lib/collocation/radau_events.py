"""Meshes fitted to the non-smooth points of a solution, for the Radau collocation (issue 17).

The order 2d - 1 of :mod:`~r3lib.collocation.radau` needs a solution that is smooth
on every element.  The optimal controls of J2 and J3 have kinks where u_i enters
or leaves its bound (the clipping of eq. 26), and for J3 the zeros of qd_i are
where the stationary control -W_i / (2 qd_i^2) is a ratio of vanishing numbers
(book chapter 6): a short saturated window, or a regular singular point with
local solutions |t - t_c|^(+-4.4).  So

* :func:`locate_events` reads these instants off a Radau solution: the zeros of
  the control polynomial minus the bound next to each saturated run (E1), and the
  zeros of the qd_i polynomials (E2);
* :func:`event_mesh` puts element boundaries at them, with ``grading`` elements
  shrinking geometrically (factor 2) towards every event, so that a short window
  between two events is resolved before it is located;
* :func:`solve_fitted` iterates: solve, locate, fit the mesh, solve again, until
  the events move by less than ``event_tol``.

Refinement level l bisects every element of level 0 l times (``RadauMesh.bisected``),
so a sequence of levels halves h everywhere: the observed order of a value on
levels l - 1, l, l + 1 is log2 of the ratio of successive differences.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..errors import ConvergenceError
from ..problem import Problem
from .radau import NQ, NU, RadauMesh, RadauSolution, SmoothControl, radau_coefficients, solve_radau

SMOOTH_WIDTH = 0.5
"""Half-width of the smooth-control window (R3) around a singular point, in base elements
tf / base, halved with every refinement level (so that the restriction of the controls vanishes
with h): about 6.6 ms on 40 base elements, wider than the stretch where pointwise controls
oscillate (about 1.5 ms on 640 equal elements) and far from the neighbouring junctions of u_3."""

ON_BOUND = 1e-3
"""Relative distance to u_max within which a control value can be on its bound (IPOPT's barrier
keeps it off by about mu / |dH/du|, large where dH/du is small)."""


@dataclass(frozen=True)
class Event:
    """A non-smooth instant: ``kind`` 'junction' (u_{joint+1} enters or leaves its bound), 'zero'
    (qd_{joint+1} changes sign with u_{joint+1} on its bound) or 'singular' (qd_{joint+1} changes
    sign with u_{joint+1} off its bound, J3), at time ``t`` [s]."""

    kind: str
    joint: int
    t: float


def _roots_in_element(sol: RadauSolution, values: np.ndarray, element: int, lo: float, hi: float) -> list[float]:
    """Zeros in [lo, hi] of the degree-(d-1) polynomial through ``values`` at the d collocation
    points of ``element`` (extrapolated beyond the element where [lo, hi] reaches out of it)."""
    d = sol.mesh.d
    c = radau_coefficients(d)[0][1:]
    s = sol.boundaries
    h = s[element + 1] - s[element]
    roots = np.roots(np.polyfit(c, values[element * d:element * d + d], d - 1)) if d > 1 else []
    return [float(s[element] + h * r.real) for r in roots if abs(r.imag) < 1e-12 and lo <= s[element] + h * r.real <= hi]


def _junctions(sol: RadauSolution, joint: int) -> list[Event]:
    """(E1): where the law of eq. 26 changes between u_i = s u_max (|W_i| >= 2 c_i u_max, s = -sign W_i)
    and the stationary control, from one collocation point to the next: the zero of dH/du_i at the
    bound, W_i + 2 c_i s u_max (adjoint estimates of :meth:`RadauSolution.switching_functions`), on the
    polynomials of the two points' elements, the one nearest to the middle of the two points.  (The
    law, not the value of u_i, decides: where c_i = qd_i^2 is small the cost hardly depends on u_i
    and IPOPT leaves u_i a little off its bound; where W_i and c_i vanish together, at a singular
    point, the law is a ratio of small numbers, so a point counts as saturated only if also
    |u_i| >= (1 - ON_BOUND) u_max.)"""
    t, umax = sol.t[1:], sol.problem.umax
    w, c = sol.switching_functions()
    w, c = w[:, joint], c[:, joint]
    sat = _saturated(sol, joint)
    out = []
    for m in np.flatnonzero(sat[:-1] != sat[1:]):
        sigma = w - 2 * c * np.sign(w[m] if sat[m] else w[m + 1]) * umax
        lo, hi = t[max(m - 1, 0)], t[min(m + 2, len(t) - 1)]
        roots = [r for e in {m // sol.mesh.d, (m + 1) // sol.mesh.d} for r in _roots_in_element(sol, sigma, e, lo, hi)]
        mid = (t[m] + t[m + 1]) / 2
        out.append(Event("junction", joint, min(roots, key=lambda r: abs(r - mid)) if roots else mid))
    return _debounced(out)


def _debounced(junctions: list[Event], gap: float = 5e-5) -> list[Event]:
    """Clusters of junctions of one joint closer than ``gap`` s to each other (the law flickering where
    dH/du at the bound is below the accuracy of the adjoint estimates): an even number cancels (an
    excursion of a few points), an odd number is one junction, at the cluster's median."""
    out, cluster = [], []
    for ev in junctions + [None]:
        if ev is not None and (not cluster or ev.t - cluster[-1].t < gap):
            cluster.append(ev)
            continue
        if len(cluster) % 2:
            out.append(cluster[len(cluster) // 2])
        cluster = [] if ev is None else [ev]
    return out


def _saturated(sol: RadauSolution, joint: int) -> np.ndarray:
    """Whether the law of eq. 26 puts u_{joint+1} on its bound at each collocation point (see :func:`_junctions`)."""
    w, c = sol.switching_functions()
    umax = sol.problem.umax
    return (np.abs(w[:, joint]) >= 2 * c[:, joint] * umax) & (np.abs(sol.u[:, joint]) >= (1 - ON_BOUND) * umax)


def _zeros(sol: RadauSolution, joint: int, junctions: list[Event]) -> list[Event]:
    """(E2): interior sign changes of qd_{joint+1}, located on the state polynomial; kind 'zero' on a
    saturated arc of u_{joint+1}, 'singular' off it (for J3 the regular singular point, where the
    law -W_i / (2 qd_i^2) is a ratio of vanishing numbers).  Whether the arc is saturated follows
    from the law at the first collocation point and the parity of the junctions before the zero
    (robust against a law flickering in pairs of junctions)."""
    qd = sol.x[:, NQ + joint]
    t = sol.t
    start = bool(_saturated(sol, joint)[0])
    out = []
    for m in np.flatnonzero(np.sign(qd[1:-2]) * np.sign(qd[2:-1]) < 0) + 1:
        root = brentq(lambda s: sol.state([s])[0, NQ + joint], t[m], t[m + 1], xtol=1e-15, rtol=1e-15)
        saturated = start ^ (sum(ev.t < root for ev in junctions) % 2 == 1)
        free = sol.problem.objective == "power" and not saturated
        out.append(Event("singular" if free else "zero", joint, root))
    return out


def locate_events(sol: RadauSolution) -> list[Event]:
    """The junctions (E1) and velocity zeros (E2) of all joints, sorted by time."""
    events = []
    for j in range(NU):
        junctions = _junctions(sol, j)
        events += junctions + _zeros(sol, j, junctions)
    return sorted(events, key=lambda ev: ev.t)


def event_mesh(events, tf: float, base: int, d: int = 3, grading: int = 6, level: int = 0,
               merge: float = 1e-9, smooth_width: float | None = SMOOTH_WIDTH, smooth_degree: int = 6) -> RadauMesh:
    """Element boundaries at the event times (closer ones than ``merge`` s taken as one), each
    segment between them cut into ceil(base * length / tf) equal elements, the elements next to
    every event cut geometrically ``grading`` times (sizes h 2^-grading, ..., h / 2), all of it
    bisected ``level`` times; around every 'singular' event a :class:`SmoothControl` window of
    half-width ``smooth_width`` base elements at level 0, halved with each level (None: no windows),
    and degree ``smooth_degree`` (R3)."""
    if base < 1 or grading < 0 or level < 0:
        raise ValueError("event_mesh needs base >= 1 and non-negative grading and level")
    cuts = [0.0]
    for t in sorted(float(ev.t if isinstance(ev, Event) else ev) for ev in events):
        if merge < t < tf - merge and t - cuts[-1] > merge:
            cuts.append(t)
    cuts.append(tf)
    tau = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        m = int(np.ceil(base * (b - a) / tf - 1e-9))
        pts = list(np.linspace(a, b, m + 1))
        for end, sign in ((a, 1), (b, -1)):
            if end in (0.0, tf):
                continue
            h = (b - a) / m
            pts += [end + sign * h * 2.0**-g for g in range(1, grading + 1)]
        tau += pts
    tau = np.unique(np.clip(np.array(tau) / tf, 0.0, 1.0))
    width = None if smooth_width is None else smooth_width * tf / base / 2**level
    windows = tuple(SmoothControl(ev.joint, (ev.t - width) / tf, (ev.t + width) / tf, smooth_degree)
                    for ev in events if isinstance(ev, Event) and ev.kind == "singular" and smooth_width)
    return RadauMesh(tau, d, windows).bisected(level)


@dataclass(frozen=True)
class FittedSolution:
    """The last solution of :func:`solve_fitted`, its events, and how far they moved in the last step."""

    solution: RadauSolution
    events: list
    moved: float
    iterations: int


def _keep_kinds(events: list, reference: list, near: float = 1e-3) -> list:
    """``events`` with the kind of every zero of qd_i ('zero' or 'singular') taken from the zero of the
    same joint in ``reference`` within ``near`` s: whether a zero lies on a saturated arc is read once,
    on a mesh without smooth-control windows (a window would smooth a short saturated arc away)."""
    out = []
    for ev in events:
        same = [r for r in reference if r.kind in ("zero", "singular") and r.joint == ev.joint
                and abs(r.t - ev.t) < near]
        if ev.kind in ("zero", "singular") and same:
            ev = Event(min(same, key=lambda r: abs(r.t - ev.t)).kind, ev.joint, ev.t)
        out.append(ev)
    return out


def _moved(old: list, new: list) -> float:
    """Largest shift of an event between two lists (inf when the lists differ in kind or number)."""
    if [(e.kind, e.joint) for e in old] != [(e.kind, e.joint) for e in new]:
        return float("inf")
    return max((abs(a.t - b.t) for a, b in zip(old, new)), default=0.0)


def solve_fitted(problem: Problem, base: int, level: int = 0, d: int = 3, grading: int = 6, guess=None,
                 events=None, rtol: float = 1e-11, max_rounds: int = 8, tol: float = 1e-12,
                 smooth_width: float = SMOOTH_WIDTH) -> FittedSolution:
    """Radau collocation on the event-fitted mesh, iterated until the objective settles.

    Starts from ``events`` (or, when None, from those of a solution on ``base`` equal elements,
    then one solve on the fitted mesh without smooth-control windows, so that short saturated
    windows are resolved before a zero of qd_i is taken for a singular point; the kinds of the zeros
    stay those of ``events``, see :func:`_keep_kinds`), solves on
    :func:`event_mesh`, locates the events again and repeats until the events keep their number and
    kinds and the objective changes by less than ``rtol`` relative between two solves.  (The events
    themselves settle only to the accuracy of the adjoint estimates: near a junction the
    objective hardly depends on where the element boundary is.)  Raises ConvergenceError if that
    takes more than ``max_rounds`` solves.
    """
    tf = problem.tf
    if tf is None:
        raise ValueError("solve_fitted needs a prescribed final time (J2 or J3)")
    if events is None:
        guess = solve_radau(problem, RadauMesh(np.linspace(0, 1, base + 1), d), guess, tol)
        guess = solve_radau(problem, event_mesh(locate_events(guess), tf, base, d, grading, level, smooth_width=None),
                            guess, tol)
        events = locate_events(guess)
    reference = events
    moved, last = float("inf"), None
    for rounds in range(1, max_rounds + 1):
        mesh = event_mesh(events, tf, base, d, grading, level, smooth_width=smooth_width)
        sol = solve_radau(problem, mesh, guess, tol)
        new = _keep_kinds(locate_events(sol), reference)
        moved, events, guess = _moved(events, new), new, sol
        if last is not None and np.isfinite(moved) and abs(sol.objective - last) <= rtol * abs(sol.objective):
            return FittedSolution(sol, events, moved, rounds)
        last = sol.objective
    raise ConvergenceError(f"the events did not settle in {max_rounds} Radau solves (last shift {moved:.1e} s)",
                           {"events": [(e.kind, e.joint, e.t) for e in events]})


CROSS_CHECK_BASE, CROSS_CHECK_LEVEL = 40, 1
"""The mesh of :func:`cross_check`: 40 base elements bisected once (about 400 elements, d = 3);
on the paper's J3 maneuver about half a minute, and within 1e-9 relative of the finest levels
of chapter 6."""


def cross_check(problem: Problem, value: float, base: int = CROSS_CHECK_BASE,
                level: int = CROSS_CHECK_LEVEL) -> dict:
    """The objective of ``problem`` by Radau collocation on the event-fitted mesh, next to another
    method's ``value``: {'method', 'value', 'relative_difference' = value / Radau - 1, 'elements',
    'seconds'} (the ``cross_check`` block of ``solve --method hybrid`` for J3, issue 17)."""
    start = time.perf_counter()
    fit = solve_fitted(problem, base, level)
    radau = fit.solution.objective
    return {
        "method": f"Radau IIA collocation, d = {fit.solution.mesh.d}, event-fitted mesh of "
                  f"{fit.solution.mesh.elements} elements",
        "value": radau,
        "relative_difference": value / radau - 1.0,
        "elements": fit.solution.mesh.elements,
        "seconds": time.perf_counter() - start,
    }
