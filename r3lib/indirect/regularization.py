"""The regularized minimum time J = tf + epsilon * int sum u_i^2, continued epsilon -> 0 (issue 12).

Where a joint does not fix the minimum time, or follows a singular arc, H of
J1 is linear in u and its switching function vanishes on an interval: the
minimum principle does not give that control, and on an arc where a joint does
not fix tf no criterion does.  Adding epsilon times the energy J2 makes H
strictly convex in u (a regular Hamiltonian, as for J2): every control is the
clipped stationary control u_i = -W_i / max(2 epsilon, |W_i| / u_max) off the
state constraints, continuous at every junction, and the BVP is the one of J2
with a free final time (H(tf) = -1).

The limit.  Let V(epsilon) = min (tf + epsilon E) with E = int sum u^2, t_min = V(0)
and E* the least energy among the fastest motions.  Then

    t_min <= tf(epsilon) <= t_min + epsilon (E* - E(epsilon))
          <= t_min + epsilon (3 u_max^2 tf(epsilon) - E(epsilon))               (*)

(the first since the motion is admissible, the second since a fastest motion
of energy E* is a candidate of the regularized problem; |u_i| <= u_max bounds
E*).  So a certified regularized solution brackets t_min, and as epsilon -> 0
its controls tend to the least-energy motion among the fastest ones: the
second criterion that makes the result unique.  The bracket holds for the
global minimum of the regularized problem; like every indirect certificate,
ours shows a solution of the necessary conditions (a local candidate).

The continuation in epsilon runs in the shooting alone: the collocation
cannot resolve the transitions of the bang joints, whose length shrinks with
epsilon.  When the structure of the previous epsilon no longer verifies, it is
read again (:func:`~r3lib.indirect.reader.read_structure`) from the dense
trajectory of the converged but rejected solution, with the clipped stationary
controls on its free arcs (:func:`trajectory_sample`), and solved again.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import ConvergenceError, StructureError
from ..problem import Problem
from .newton import NewtonOptions
from .reader import Tolerances, read_structure
from .solution import ShootingSolution, shoot
from .structure import Arc, Structure
from .structure_update import guess_from_solution, trajectory_sample, verified


def regularized(problem: Problem, epsilon: float) -> Problem:
    """The regularized minimum-time problem J1 + epsilon J2 of a minimum-time ``problem``."""
    if problem.objective not in ("time", "regularized"):
        raise ValueError(f"regularization applies to the minimum-time objective, not to {problem.objective!r}")
    return problem.with_(objective="regularized", epsilon=float(epsilon))


def bracket(sol: ShootingSolution) -> tuple[float, float]:
    """The interval (*) of the module docstring that contains t_min: (lower, upper = tf(epsilon))."""
    problem = sol.problem
    if problem.objective != "regularized":
        raise ValueError("a bracket of t_min needs a solution of the regularized problem")
    e_max = 3 * problem.umax**2 * sol.tf
    return sol.tf - problem.epsilon * (e_max - float(sol.integrals["energy"])), sol.tf


def predicted_structure(a: ShootingSolution, b: ShootingSolution, epsilon: float) -> Structure | None:
    """The structure at ``epsilon`` extrapolated from two solutions with the same arcs (b the
    later): every junction time and tf linear in log epsilon.  An arc whose predicted length is
    not positive is dropped (its neighbours meet in its middle, and merge if alike); the order of
    junctions of different joints may change.  None if the two structures differ."""
    kinds = [[(x.kind, x.side) for x in sol.structure.joint_arcs(j)] for sol in (a, b) for j in (1, 2, 3)]
    if kinds[:3] != kinds[3:]:
        return None
    r = (np.log(epsilon) - np.log(b.problem.epsilon)) / (np.log(b.problem.epsilon) - np.log(a.problem.epsilon))
    tf = b.tf + r * (b.tf - a.tf)
    arcs = []
    for j in (1, 2, 3):
        old, new = a.structure.joint_arcs(j), b.structure.joint_arcs(j)
        ends = [y.end + r * (y.end - x.end) for x, y in zip(old[:-1], new[:-1])]
        arcs += _without_empty_arcs([(y.kind, y.side) for y in new], [0.0] + ends + [tf], j)
    try:
        return Structure(tuple(arcs), float(tf), b.structure.objective)
    except StructureError:
        return None


def _without_empty_arcs(kinds: list[tuple[str, int]], bounds: list[float], joint: int) -> list[Arc]:
    """Arcs of one joint from their (kind, side) and boundary times, those of non-positive length
    dropped: their neighbours meet in the dropped arc's middle and merge when of the same kind."""
    kinds, bounds = list(kinds), list(bounds)
    start, end = bounds[0], bounds[-1]
    while len(kinds) > 1:
        lengths = np.diff(bounds)
        k = int(np.argmin(lengths))
        if lengths[k] > 0:
            break
        mid = 0.5 * (bounds[k] + bounds[k + 1])
        del kinds[k]
        bounds[k : k + 2] = [mid]
        bounds[0], bounds[-1] = start, end  # a dropped first or last arc does not move 0 or tf
        if 0 < k < len(kinds) and kinds[k - 1] == kinds[k]:  # the neighbours are alike: one arc
            del kinds[k]
            del bounds[k]
    return [Arc(kind, joint, lo, hi, side) for (kind, side), lo, hi in zip(kinds, bounds[:-1], bounds[1:])]


def continue_to(problem: Problem, sol: ShootingSolution, previous: ShootingSolution | None = None,
                options: NewtonOptions = NewtonOptions()) -> ShootingSolution:
    """The certified solution of the regularized ``problem`` from that of a nearby epsilon
    (``sol``; ``previous``, the one before it, allows a prediction of the junctions,
    :func:`predicted_structure`).  Starts from the predicted structure, or else ``sol``'s own;
    if Newton fails there, from the structure of ``sol``'s trajectory with the new epsilon's
    clipped controls (:func:`trajectory_sample`); while the result converges but does not
    verify, the structure is read again from it.  Raises ConvergenceError or StructureError."""
    predicted = None if previous is None else predicted_structure(previous, sol, problem.epsilon)
    if predicted is not None:
        structure, nodes = predicted, max(sol.nodes, predicted.ns + 2)
        z = guess_from_solution(problem, structure, sol, nodes)
    else:
        structure, z, nodes = sol.structure, sol.z, sol.nodes
    try:
        trial = shoot(problem, structure, z, nodes=nodes, options=options, check=False)
    except ConvergenceError:  # the structure changes: read it from sol with the new epsilon's controls
        structure = read_structure(trajectory_sample(sol, problem.epsilon), Tolerances())
        nodes = max(sol.nodes, structure.ns + 2)
        trial = shoot(problem, structure, guess_from_solution(problem, structure, sol, nodes), nodes=nodes,
                      options=options, check=False)
    try:
        return verified(problem, trial, sol.nodes, options)
    except StructureError as err:
        raise StructureError(f"epsilon = {problem.epsilon:g}: {err}") from err


@dataclass(frozen=True)
class Continuation:
    """Certified regularized solutions for decreasing epsilon, and why the continuation stopped."""

    solutions: list[ShootingSolution]
    stopped: str

    @property
    def last(self) -> ShootingSolution:
        return self.solutions[-1]

    def rows(self) -> list[tuple[float, float, float, float, float]]:
        """(epsilon, tf, E, lower bracket, upper bracket) per certified step."""
        return [(s.problem.epsilon, s.tf, float(s.integrals["energy"]), *bracket(s)) for s in self.solutions]


def continuation(start: ShootingSolution, epsilon_min: float = 1e-9, factor: float = 0.5,
                 options: NewtonOptions = NewtonOptions(), min_factor: float = 0.97,
                 largest_factor: float = 0.01, seconds: float | None = None) -> Continuation:
    """Continue a certified regularized solution ``start`` towards epsilon_min, every step
    certified: epsilon shrinks by ``factor`` per step; after a success the step's logarithm grows
    by half (up to ``largest_factor``), after a failure it is halved; the continuation stops when
    a step closer than ``min_factor`` fails, or when ``seconds`` have passed (every finished
    step is kept)."""
    if start.problem.objective != "regularized" or not start.certified:
        raise ValueError("the continuation starts from a certified solution of the regularized problem")
    sols, log_step, begin = [start], np.log(factor), time.perf_counter()
    while sols[-1].problem.epsilon > epsilon_min * (1 + 1e-12):
        if seconds is not None and time.perf_counter() - begin > seconds:
            return Continuation(sols, f"stopped after {seconds:g} s at epsilon = {sols[-1].problem.epsilon:.3g}")
        eps = max(sols[-1].problem.epsilon * np.exp(log_step), epsilon_min)
        try:
            sols.append(continue_to(regularized(start.problem, eps), sols[-1], sols[-2] if len(sols) > 1 else None,
                                    options))
            log_step = max(1.5 * log_step, np.log(largest_factor))
        except (ConvergenceError, StructureError) as err:
            if log_step > np.log(min_factor):
                return Continuation(sols, f"epsilon = {eps:.3g}: {err}")
            log_step /= 2
    return Continuation(sols, f"reached epsilon = {sols[-1].problem.epsilon:.3g}")
