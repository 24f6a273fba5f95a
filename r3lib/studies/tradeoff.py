"""The time-energy trade-off (paper sec. 5): minimum energy J2 against the prescribed tf, by the hybrid method.

The paper's conclusion: a minimum-energy motion "only about ten percent slower"
than the fastest one needs far less control effort.  :func:`tradeoff_shooting`
continues the minimum-energy motion in tf from the slowest down, including
motions close to the minimum time where velocity bounds are active next to arcs
of smooth (stationary) controls; every point is a verified shooting solution.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..collocation import CollocationSolution, refine, solve_collocation
from ..errors import ConvergenceError, StructureError
from ..hybrid import HybridResult, hybrid
from ..indirect import NewtonOptions
from ..indirect.reader import BRIDGING_TOLERANCES
from ..problem import Problem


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


@dataclass(frozen=True)
class TradeoffPoint:
    """Minimum energy J2 at one tf, the peak |qd_i| and |u_i|, and how it was computed."""

    tf: float
    energy: float
    power: float
    peak_velocity: tuple[float, float, float]
    peak_control: tuple[float, float, float]
    method: str  # 'hybrid' (shooting converged and verified) or 'collocation'
    note: str = ""


def tradeoff(tfs, problem: Problem | None = None, **options) -> list[TradeoffPoint]:
    """Minimum energy J2 at each prescribed tf by the hybrid method (sec. 5).

    A thin layer over :func:`tradeoff_shooting` (continuation in
    tf from the slowest motion down, collocation, structure, shooting; velocity
    arcs next to smooth-control arcs included): every point is a verified
    shooting solution, or the call raises (StructureError/ConvergenceError,
    naming the tf).  ``problem`` (objective 'energy') gives the maneuver and
    load, by default the paper's; ``options`` go to ``tradeoff_shooting``.
    """
    tfs = np.asarray(tfs, dtype=float)
    if tfs.ndim != 1 or len(tfs) == 0:
        raise ValueError("tfs must be a non-empty list of positive final times")
    return [
        TradeoffPoint(p.tf, p.energy, p.power, p.peak_velocity, p.peak_control, "hybrid",
                      f"structure from {p.grid} points; velocity bounds active on joints {p.active_velocity_bounds}")
        for p in tradeoff_shooting(tfs, problem, **options)
    ]
