"""Collocation on meshes that hold a certified motion's switching times: a direct check of its tf (issue 10).

A minimum time certified by the necessary conditions (:func:`r3lib.hybrid.solve`) is checked by
solving the same problem again by a direct method, on two meshes whose grid points (Hermite-Simpson)
or element boundaries (Radau IIA) include the certified switching times, each warm-started from
the certified motion.  Between the events the solution is smooth, so the direct method converges
at its full order, and the change of tf from the coarser mesh to the finer one estimates the error
of the finer one.

* **Radau IIA** (:mod:`r3lib.collocation.radau`, d = 3, order 5) is the independent check: nothing
  of its transcription is shared with DIRCOL, and its bounds hold at every collocation point, so on
  an element where a joint rides its velocity bound at all its points the velocity is constant.
* **Hermite-Simpson** (DIRCOL, :mod:`r3lib.collocation.transcription`) keeps the bounds at its grid
  points only.  On a cruise, where minimum time leaves the other joints free, its controls can
  alternate from one grid point to the next, so the cubic velocity passes beyond the bound between
  the points: its tf then lies below the minimum by more than its estimate says.

Where IPOPT does not converge (on cruises the free joints' controls are not unique, and IPOPT
can wander among them to its iteration limit), the check solves tf + epsilon int sum u^2 instead.
Its tf lies above t_min by at most epsilon times the certified motion's energy (its objective is
at most the certified motion's), which the check allows on that side (``bias``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..problem import Problem
from .dircol import CollocationSolution, solve_collocation, solve_or_regularized
from .radau import RadauMesh, solve_radau

METHODS = {"radau": (40, 80), "hermite-simpson": (161, 321)}
"""The checks' methods and their two meshes: Radau IIA elements (3 points each; the finer mesh
bisects every element of the coarser), Hermite-Simpson points."""

LEAST_ELEMENTS = 4
"""Radau elements at least on every arc between two events of the coarser mesh: a short bang arc
at the start of a long cruise otherwise gets one or two elements on 40, and the change from 40 to
80 elements is no estimate (maneuver 32 of seed 1, on uniform elements plus the events: 40, 80,
160 elements give tf - t_min = -9.9e-8, -9.0e-8, +1.4e-10 s)."""

DIGITS_FLOOR = 5e-9
"""Relative gap below which a check agrees whatever its estimate: 8 significant digits, the
precision to which the book states certified values.  Below it the Radau tf on these meshes does
not settle under refinement (the paper's maneuver: 40, 80, 160 elements give tf - t_min = -3.5e-9,
-2.3e-9, +6.6e-10 s), so |tf_80 - tf_40| is no estimate there."""

METHOD_NAMES = {"radau": "Radau IIA (d = 3)", "hermite-simpson": "Hermite-Simpson"}
"""The methods' names in a report."""

EPSILON = 1e-6
"""Weight of the control energy in the fallback problem tf + epsilon int sum u^2 (see the module text)."""


@dataclass(frozen=True)
class AlignedCheck:
    """The check of a certified ``certified_tf`` by ``method``: ``tf`` on the finer mesh, its
    ``estimate`` |tf_fine - tf_coarse|, the ``bias`` allowed above the certified tf (epsilon E of
    the regularized fallback, else 0), and the plain problem's IPOPT ``failure`` (or None)."""

    method: str
    certified_tf: float
    tf: float
    estimate: float
    bias: float = 0.0
    failure: str | None = None
    solution: object = field(default=None, compare=False, repr=False)  # the finer mesh's solution

    def ratio(self, floor: float = 0.0) -> float:
        """The gap to the certified tf over the estimate (raised to ``floor``): at most 1 where they agree."""
        gap, estimate = self.tf - self.certified_tf, max(self.estimate, floor)
        return abs(gap) / estimate if gap <= 0 else max(gap - self.bias, 0.0) / estimate

    def agrees(self) -> bool:
        """The certified tf lies within the estimate, or within 8 significant digits (:data:`DIGITS_FLOOR`)."""
        return self.ratio(floor=DIGITS_FLOOR * self.certified_tf) <= 1.0

    def as_dict(self) -> dict:
        """The check as the ``collocation_check`` block of ``solve --method hybrid`` (JSON)."""
        mesh = getattr(self.solution, "mesh", None)
        where = f"{mesh.elements} elements" if mesh is not None else f"{len(self.solution.t)} points"
        return {"method": f"{METHOD_NAMES[self.method]} collocation, {where} holding the certified switching times",
                "value": self.tf, "estimate": self.estimate, "relative_difference": self.certified_tf / self.tf - 1.0,
                "agrees": self.agrees(), "within_estimate": self.ratio() <= 1.0,
                **({"regularized_bias": self.bias, "plain_failure": self.failure} if self.failure else {})}


SAME_EVENT = 1e-9
"""Normalized events closer than this are one (two arcs' ends computed from the same junction can
differ by round-off, and an element of length 1e-15 spoils the collocation next to it)."""


def distinct_events(events: np.ndarray) -> np.ndarray:
    """The normalized ``events`` inside (0, 1), sorted, each closer than :data:`SAME_EVENT` to the
    previous one dropped."""
    events = np.sort(np.asarray(events, float))
    inner = events[(events > SAME_EVENT) & (events < 1 - SAME_EVENT)]
    keep = np.ones(len(inner), bool)
    keep[1:] = np.diff(inner) >= SAME_EVENT
    return inner[keep]


def aligned_grid(points: int, events: np.ndarray) -> np.ndarray:
    """``points`` uniform normalized grid points with the normalized ``events`` added, each
    replacing the uniform points closer to it than a quarter of their spacing."""
    base, events = np.linspace(0.0, 1.0, points), distinct_events(events)
    far = np.all(np.abs(base[:, None] - events[None, :]) > 0.25 / (points - 1), axis=1)
    far[[0, -1]] = True
    return np.union1d(base[far], events)


def arc_mesh(elements: int, events: np.ndarray, least: int = LEAST_ELEMENTS) -> np.ndarray:
    """Normalized element boundaries with the normalized ``events`` among them: every arc between
    two events split into equal elements, about ``elements`` in all and at least ``least`` per arc."""
    ends = np.concatenate([[0.0], distinct_events(events), [1.0]])
    return np.concatenate([np.linspace(a, b, max(least, round(elements * (b - a))) + 1)[:-1]
                           for a, b in zip(ends[:-1], ends[1:])] + [[1.0]])


def as_guess(problem: Problem, shooting) -> CollocationSolution:
    """The certified motion as a collocation solution to warm-start from (its dense output; only
    what the warm start reads: times, states, controls, tf)."""
    t, keep = np.unique(shooting.t, return_index=True)
    x = np.column_stack([np.asarray(shooting.x)[keep, :6], np.zeros(len(t))])
    return CollocationSolution(problem, t, x, np.asarray(shooting.u)[keep], float(shooting.tf), float(shooting.tf),
                               (t[1:] + t[:-1]) / 2, np.zeros_like(x), np.zeros((len(t) - 1, 7)), {}, None)


def aligned_solutions(problem: Problem, shooting, method: str) -> list:
    """``method``'s solutions on its two meshes of :data:`METHODS` holding the certified switching times."""
    events, guess = np.array(shooting.switching_times) / shooting.tf, as_guess(problem, shooting)
    if method == "radau":
        coarse = RadauMesh(arc_mesh(METHODS[method][0], events))
        return [solve_radau(problem, mesh, guess=guess) for mesh in (coarse, coarse.bisected())]
    return [solve_collocation(problem, aligned_grid(n, events), guess=guess) for n in METHODS[method]]


def _check(method: str, shooting, solutions: list, **fallback) -> AlignedCheck:
    coarse, fine = (float(s.tf) for s in solutions)
    return AlignedCheck(method, float(shooting.tf), fine, abs(fine - coarse), solution=solutions[-1], **fallback)


def aligned_check(problem: Problem, shooting, method: str = "radau") -> AlignedCheck:
    """Check the certified minimum time ``shooting`` of ``problem`` by ``method`` (module text).
    Raises ConvergenceError where IPOPT fails on the regularized fallback too."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    solutions, failure = solve_or_regularized(lambda p: aligned_solutions(p, shooting, method), problem, EPSILON)
    if failure is None:
        return _check(method, shooting, solutions)
    return _check(method, shooting, solutions, bias=EPSILON * shooting.integrals["energy"], failure=failure)
