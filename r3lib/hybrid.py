"""The hybrid method (paper sec. 3.4, Fig. 2): collocate, read the structure, shoot.

Direct collocation on the grids of Table 1 (7 -> 81 points) gives states,
adjoint estimates and the switching structure; multiple shooting on the
necessary conditions refines them to the accuracy of the integrator.  The
adjoint-free cross-check recomputes tf and the switching times from the
state equations alone (minimum time only).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .collocation import PAPER_GRIDS, CollocationSolution, refine
from .indirect import CrossCheck, NewtonOptions, ShootingSolution, Structure, Tolerances, read_structure, shoot
from .indirect import solve_switching_times
from .problem import Problem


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
