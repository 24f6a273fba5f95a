"""The hybrid method (paper sec. 3.4, Fig. 2): collocate, read the structure, shoot.

Direct collocation on the grids of Table 1 (7 -> 81 points) gives states,
adjoint estimates and the switching structure; multiple shooting on the
necessary conditions refines them to the accuracy of the integrator.  The
adjoint-free cross-check recomputes tf and the switching times from the
state equations alone (minimum time only).

:func:`tradeoff_shooting` runs the hybrid method for the minimum-energy
problem over a list of prescribed final times (the trade-off of sec. 5),
including motions close to the minimum time where velocity bounds are active
next to arcs of smooth (stationary) controls.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .collocation import PAPER_GRIDS, CollocationSolution, refine, solve_collocation
from .errors import ConvergenceError, StructureError
from .problem import Problem
from .shooting import CrossCheck, NewtonOptions, ShootingSolution, shoot, solve_switching_times
from .structure import Structure, Tolerances, read_structure


@dataclass
class HybridResult:
    """Everything the hybrid method computed: the collocation sequence, the
    structure read off the last grid (with estimated times), the shooting
    solution and, for minimum time, the cross-check."""

    problem: Problem
    collocation: list[CollocationSolution]
    estimated: Structure
    shooting: ShootingSolution
    cross_check: CrossCheck | None

    @property
    def tf(self) -> float:
        return self.shooting.tf

    def cross_check_gap(self) -> float | None:
        """max |difference| of tf and the switching times between shooting and the cross-check."""
        if self.cross_check is None:
            return None
        a = [self.shooting.tf] + self.shooting.switching_times
        b = [self.cross_check.tf] + self.cross_check.switching_times
        return float(max(abs(x - y) for x, y in zip(a, b)))

    def as_dict(self) -> dict:
        """JSON-able: tf and integrals of the shooting solution, ``shooting`` and ``structure`` (issue 4)."""
        out = {
            "tf": self.shooting.tf,
            "integrals": dict(self.shooting.integrals),
            "shooting": self.shooting.as_dict(),
            "structure": [
                {"kind": a.kind, "joint": a.joint, "start": a.start, "end": a.end, "side": a.side}
                for a in self.shooting.structure.arcs
            ],
            "estimated_switching_times": [float(v) for v in self.estimated.switching_times],
        }
        if self.cross_check is not None:
            out["cross_check"] = {
                "tf": self.cross_check.tf,
                "switching_times": self.cross_check.switching_times,
                "iterations": self.cross_check.iterations,
                "max_difference": self.cross_check_gap(),
            }
        return out


def hybrid(problem: Problem, grids=PAPER_GRIDS, nodes: int = 15, tolerances: Tolerances | None = None,
           options: NewtonOptions = NewtonOptions(), collocation: list[CollocationSolution] | None = None) -> HybridResult:
    """Collocation on ``grids``, structure from the last one, multiple shooting, cross-check.

    ``nodes`` is the number of shooting nodes (raised to NS + 2 if the structure
    has more switching points).
    ``collocation`` may pass an already computed refinement sequence.  Raises
    ConvergenceError (collocation or Newton failed) or StructureError (the
    structure cannot be read, is not supported, or the solution violates the
    necessary conditions).
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be an r3lib Problem, got {type(problem).__name__}")
    sols = collocation if collocation is not None else refine(problem, grids)
    if not sols:
        raise ValueError("hybrid needs at least one collocation solution")
    estimated = read_structure(sols[-1], tolerances)
    nodes = max(nodes, estimated.ns + 2)  # at least one node per switching point
    result = shoot(problem, estimated, sols[-1], nodes=nodes, options=options)
    cross = solve_switching_times(problem, estimated, options) if problem.objective == "time" else None
    return HybridResult(problem, list(sols), estimated, result, cross)



@dataclass
class ManeuverOutcome:
    """What the hybrid method made of one maneuver: the 81-point collocation tf, the structure it
    read (None if refused), the hybrid result (None if refused) and, if refused, the message."""

    name: str
    collocation_tf: float
    structure: Structure | None
    result: HybridResult | None
    refusal: str | None

    def row(self) -> tuple[str, str, str, str]:
        """(maneuver, collocation tf, structure, outcome) as text, for a table."""
        tf = f"{self.collocation_tf:.5f}"
        if self.structure is None:
            return self.name, tf, "refused", self.refusal
        if self.result is None:
            return self.name, tf, f"{self.structure.ns} points, shooting refused", self.refusal
        events = ", ".join(f"{e.kind[:2]}{e.joint}" for e in self.structure.events)
        r = self.result
        return (self.name, tf, f"{self.structure.ns} points: {events}",
                f"shooting tf = {r.tf:.8f}, verified: {r.shooting.verification['passed']}, "
                f"cross-check gap < 1e-9: {r.cross_check_gap() < 1e-9}")


def survey(cases: dict[str, Problem]) -> list[ManeuverOutcome]:
    """The hybrid method (sec. 3.4) on several maneuvers: collocation 7 -> 81, the structure read off
    the last grid, multiple shooting; a StructureError of the reader or of the shooting is kept as
    the maneuver's outcome instead of stopping the survey."""
    outcomes = []
    for name, problem in cases.items():
        sols = refine(problem)
        try:
            structure = read_structure(sols[-1])
        except StructureError as err:
            outcomes.append(ManeuverOutcome(name, sols[-1].tf, None, None, str(err)))
            continue
        try:
            result = hybrid(problem, collocation=sols)
        except StructureError as err:
            outcomes.append(ManeuverOutcome(name, sols[-1].tf, structure, None, str(err)))
            continue
        outcomes.append(ManeuverOutcome(name, sols[-1].tf, structure, result, None))
    return outcomes

# --------------------------------------------------------------------------
# The time-energy trade-off by the hybrid method (sec. 5)
# --------------------------------------------------------------------------


@dataclass
class TradeoffShootingPoint:
    """One minimum-energy motion of :func:`tradeoff_shooting`: J2 (eq. 7) and J3 (eq. 8)
    of the shooting solution, the peak |qd_i| and |u_i| along it, the grid whose
    collocation gave the structure, and the shooting result with its verification."""

    tf: float
    energy: float
    power: float
    peak_velocity: tuple[float, float, float]
    peak_control: tuple[float, float, float]
    grid: int
    collocation_energy: float
    result: HybridResult

    @property
    def verification(self) -> dict:
        return self.result.shooting.verification

    @property
    def active_velocity_bounds(self) -> tuple[int, ...]:
        """Joints (1..3) with a velocity-bound arc in the shooting structure."""
        return tuple(sorted({a.joint for a in self.result.shooting.structure.arcs if a.kind == "velocity-bound"}))

    def as_dict(self) -> dict:
        return {"tf": self.tf, "energy": self.energy, "power": self.power,
                "peak_velocity": list(self.peak_velocity), "peak_control": list(self.peak_control),
                "grid": self.grid, "collocation_energy": self.collocation_energy,
                "active_velocity_bounds": list(self.active_velocity_bounds),
                "structure": self.result.shooting.structure.as_list(),
                "verification": self.result.as_dict()["shooting"]["verification"]}


BRIDGING_TOLERANCES = Tolerances(gap_points=8, gap_depth=1e-3)
"""Second try of the structure reader in :func:`tradeoff_shooting`: close to the minimum time
the collocation's qd leaves an active bound by 1e-5 to 3e-4 (relative) for up to 5 grid points
in a row (Remark 4), which the default reader takes for two arcs with a free arc between."""


def _tradeoff_point(problem: Problem, guess: CollocationSolution, grids, nodes: int, options: NewtonOptions,
                    tolerances) -> tuple[TradeoffShootingPoint, CollocationSolution]:
    """Collocate on the first grid of ``grids`` whose structure (read with one of ``tolerances``)
    can be shot and verified."""
    failures = []
    for grid in grids:
        sol = solve_collocation(problem, grid, guess=guess)
        for tol in tolerances:
            try:
                res = hybrid(problem, nodes=nodes, tolerances=tol, options=options, collocation=[sol])
                break
            except (StructureError, ConvergenceError) as err:  # collocation given: Newton or structure
                failures.append(f"{grid} points{'' if tol is None else ' (bridging)'}: {type(err).__name__}: {err}")
        else:
            continue
        traj = res.shooting.trajectory
        point = TradeoffShootingPoint(
            tf=float(problem.tf), energy=res.shooting.integrals["energy"], power=res.shooting.integrals["power"],
            peak_velocity=tuple(float(v) for v in np.max(np.abs(traj.y[:, 3:6]), axis=0)),
            peak_control=tuple(float(v) for v in np.max(np.abs(traj.u), axis=0)),
            grid=int(grid), collocation_energy=float(sol.objective), result=res)
        return point, sol
    raise StructureError(f"tf = {problem.tf:g}: no grid gave a structure that shoots and verifies; "
                         + "; ".join(failures))


TRADEOFF_START_GRIDS = (21, 41, 81)
"""Refinement for the slowest tf of :func:`tradeoff_shooting`: on the paper's first grid of 7
points the minimum-energy problem is already infeasible at tf = 1.02 t_min (its discrete minimum
time is larger), so the start grid is finer."""


def tradeoff_shooting(tfs, problem: Problem | None = None, grids=(81, 121, 161), start_grids=TRADEOFF_START_GRIDS,
                      nodes: int = 15, options: NewtonOptions = NewtonOptions(),
                      tolerances=(None, BRIDGING_TOLERANCES)) -> list[TradeoffShootingPoint]:
    """Minimum energy J2 (eq. 7) by the hybrid method for every prescribed tf in ``tfs``.

    ``problem`` gives the maneuver, load and bounds (its objective must be
    'energy'; its tf is replaced), by default the paper's maneuver.  The tfs are
    solved from the slowest down (continuation in tf): the slowest by the
    refinement ``start_grids``, each next one by collocation on ``grids[0]``
    warm-started from the previous collocation, then structure and shooting
    (:func:`hybrid`); if the structure cannot be read, Newton fails, or the
    solution fails its verification (e.g. two junctions in one grid interval),
    the structure is read again with the next of ``tolerances`` (None: the
    default :class:`Tolerances`), then the next grid of ``grids`` is tried;
    the verification of each shooting solution guards every such attempt.
    Returns the points in increasing tf.  Raises ConvergenceError (a
    collocation failed, e.g. a tf below the minimum time) or StructureError
    (no grid worked, with each attempt's reason), naming the tf.
    """
    problem = problem if problem is not None else Problem.paper("energy", tf=1.0)
    if not isinstance(problem, Problem) or problem.objective != "energy":
        raise ValueError("tradeoff_shooting needs an r3lib Problem with the 'energy' objective")
    tfs = np.asarray(tfs, dtype=float)
    if tfs.ndim != 1 or len(tfs) == 0 or not np.all(np.isfinite(tfs)) or np.any(tfs <= 0):
        raise ValueError(f"tfs must be a non-empty list of positive final times, got {tfs!r}")
    if len(np.unique(tfs)) != len(tfs):
        raise ValueError("tfs must not repeat a final time")
    grids, tolerances = tuple(int(g) for g in grids), tuple(tolerances)
    if not grids or not tolerances:
        raise ValueError("tradeoff_shooting needs at least one grid and one set of structure tolerances")
    points, guess = [], None
    for tf in np.sort(tfs)[::-1]:
        current = problem.with_(tf=float(tf))
        if guess is None:
            guess = refine(current, start_grids)[-1]
        point, guess = _tradeoff_point(current, guess, grids, nodes, options, tolerances)
        points.append(point)
    return points[::-1]
