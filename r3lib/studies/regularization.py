"""Which joints fix the minimum time: the regularized problems tf + epsilon int sum_{i in F} u_i^2 (issue 12).

Where a minimum-time control lies between its bounds on an arc, either the arc
is singular (W_j = 0 there, and u_j follows from the derivatives of W_j) or
minimum time does not determine u_j at all (the other joints fix tf, and many
u_j reach the target in that time).  Regularizing one joint tells the two
apart, by the direct method:

* if joint j does not fix tf, the energy of u_j can be lowered at no cost in
  time: tf(epsilon) = t_min for every epsilon, and the least-energy u_j is the
  same for every epsilon;
* if it does, tf(epsilon) - t_min > 0, of the order epsilon (E_j* - E_j(epsilon))
  (see :mod:`r3lib.indirect.regularization`), and u_j changes with epsilon.

:func:`epsilon_chain` solves the collocation for decreasing epsilon on one
grid, each warm-started from the last; :func:`joint_diagnosis` reads the
answer off it for one joint.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..collocation import CollocationSolution, InfeasibleProblemError, refine, solve_collocation
from ..collocation.dircol import PAPER_GRIDS
from ..errors import ConvergenceError
from ..indirect.regularization import regularized
from ..problem import Problem

EPSILONS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
"""The weights of the chain, decreasing: each solve starts from the one before."""


@dataclass(frozen=True)
class ChainStep:
    """One regularized collocation solution, with the change of its controls from the step before."""

    epsilon: float
    solution: CollocationSolution
    control_change: tuple[float, float, float]  # int_0^1 |u_j - u_j(previous epsilon)| d(t/tf), per joint

    @property
    def tf(self) -> float:
        return float(self.solution.tf)

    def joint_energies(self) -> tuple[float, float, float]:
        """int u_j^2 dt per joint (trapezoidal rule on the grid)."""
        return tuple(float(np.trapezoid(self.solution.u[:, j] ** 2, self.solution.t)) for j in range(3))


def _l1_change(a: CollocationSolution, b: CollocationSolution) -> tuple[float, float, float]:
    """int_0^1 |u_j^a - u_j^b| ds over normalized time s = t/tf (b interpolated onto a's grid)."""
    s = a.t / a.tf
    return tuple(float(np.trapezoid(np.abs(a.u[:, j] - np.interp(s, b.t / b.tf, b.u[:, j])), s)) for j in range(3))


def _refined_to(problem: Problem, grid: int) -> CollocationSolution:
    """The paper's grid refinement continued to ``grid`` points, its last solution."""
    return refine(problem, [g for g in PAPER_GRIDS if g < grid] + [grid])[-1]


def epsilon_chain(problem: Problem, grid: int = 321, epsilons=EPSILONS, joints=None) -> list[ChainStep]:
    """Regularized collocation solutions of a minimum-time ``problem`` on ``grid`` points for the
    decreasing ``epsilons``, regularizing ``joints`` (1-based; None for all three).  The first
    comes from the paper's grid refinement up to ``grid``, the others warm-started."""
    steps, guess = [], None
    for eps in epsilons:
        reg = regularized(problem, eps).with_(regularized_joints=joints)
        sol = _chain_step(reg, grid, guess)
        change = (np.nan,) * 3 if guess is None else _l1_change(sol, guess)
        steps.append(ChainStep(float(eps), sol, change))
        guess = sol
    return steps


def _chain_step(reg: Problem, grid: int, guess: CollocationSolution | None) -> CollocationSolution:
    """One step of :func:`epsilon_chain`: warm-started from the previous epsilon's solution, or, for
    the first step and where IPOPT stops short of its tolerance from that start (it did, at
    'Solved_To_Acceptable_Level', on a machine that rounds differently from the one this study
    was first run on), from the paper's grid refinement."""
    if guess is not None:
        try:
            return solve_collocation(reg, grid, guess=guess)
        except InfeasibleProblemError:
            raise
        except ConvergenceError:
            pass
    return _refined_to(reg, grid)


@dataclass(frozen=True)
class Diagnosis:
    """Whether joint ``joint`` fixes tf, read off a chain that regularizes it alone."""

    joint: int
    t_min: float  # the minimum-time collocation on the same grid
    chain: list[ChainStep]

    def time_costs(self) -> list[float]:
        """(tf(epsilon) - t_min) / t_min along the chain."""
        return [(s.tf - self.t_min) / self.t_min for s in self.chain]

    def fixes_tf(self, tol: float = 1e-7) -> bool:
        """True when regularizing the joint costs time: tf(epsilon) - t_min above ``tol`` relative
        at the largest epsilon (a joint that does not fix tf loses no time to its energy)."""
        return self.time_costs()[0] > tol


def joint_diagnosis(problem: Problem, joint: int, grid: int = 321, epsilons=EPSILONS,
                    t_min: float | None = None) -> Diagnosis:
    """Regularize ``joint`` alone along ``epsilons`` and compare with the minimum time on ``grid``
    (computed unless ``t_min`` is given)."""
    if t_min is None:
        t_min = float(_refined_to(problem, grid).tf)
    return Diagnosis(joint, t_min, epsilon_chain(problem, grid, epsilons, joints=(joint,)))
