"""The hybrid method (paper sec. 3.4, Fig. 2): collocate, read the structure, shoot.

Direct collocation on the grids of Table 1 (7 -> 81 points) gives states,
adjoint estimates and the switching structure; multiple shooting on the
necessary conditions refines them to the accuracy of the integrator.  The
adjoint-free cross-check recomputes tf and the switching times from the
state equations alone (minimum time only).

:func:`hybrid` runs the chain once and raises when a step fails; :func:`solve`
is the method for any maneuver: it tries structure hypotheses on the last grid
and on refined grids, and always returns an :class:`Outcome`, certified or the
best uncertified solution with the reason.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .collocation import PAPER_GRIDS, CollocationSolution, InfeasibleProblemError, refine, solve_collocation
from .collocation.dircol import regularized_chain, solve_or_regularized
from .collocation.transcription import refined_grid
from .errors import ConvergenceError, StructureError
from .indirect import CrossCheck, NewtonOptions, ShootingSolution, Structure, Tolerances, read_structure, shoot
from .indirect import solve_switching_times, without_failure_details
from .indirect.cruise import singular_as_cruise
from .indirect.hypotheses import CRUISE_NOISY_SWITCHING  # noqa: F401 (chapter 5 imports it from here)
from .indirect.hypotheses import CRUISE_SWITCHING, FREE_BOUNDS_TOLERANCES, READER_TOLERANCES, SINGULAR_TOLERANCES
from .indirect.regularization import bracket, regularized
from .indirect.singular_estimates import BANG_READINGS
from .indirect.structure_update import arc_kinds, shoot_and_update
from .problem import Problem


CROSS_CHECK_TOL = 1e-8
"""Largest difference [s] of tf and the switching times between shooting and the cross-check."""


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
    cross_check_note: str = ""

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
            "structure": self.shooting.structure.as_list(),
            "estimated_switching_times": [float(v) for v in self.estimated.switching_times],
        }
        if self.cross_check_note:
            out["cross_check_note"] = self.cross_check_note
        if self.cross_check is not None:
            out["cross_check"] = {
                "tf": self.cross_check.tf,
                "switching_times": self.cross_check.switching_times,
                "iterations": self.cross_check.iterations,
                "max_difference": self.cross_check_gap(),
            }
        return out


def hybrid(problem: Problem, grids=PAPER_GRIDS, nodes: int = 15, tolerances: Tolerances | None = None,
           options: NewtonOptions = NewtonOptions(), collocation: list[CollocationSolution] | None = None,
           estimated: Structure | None = None) -> HybridResult:
    """Collocation on ``grids``, structure from the last one, multiple shooting, cross-check.
    Where the BVP converges to a solution that fails the verification, the structure is read again
    from that solution and solved again (:func:`~r3lib.indirect.structure_update.verified`).

    ``nodes`` is the number of shooting nodes (raised to NS + 2 if the structure
    has more switching points).
    ``collocation`` may pass an already computed refinement sequence, ``estimated`` the structure
    already read off its last solution (with ``tolerances``).  Raises
    ConvergenceError (collocation or Newton failed) or StructureError (the
    structure cannot be read, is not supported, or the solution violates the
    necessary conditions).
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be an r3lib Problem, got {type(problem).__name__}")
    sols = collocation if collocation is not None else refine(problem, grids)
    if not sols:
        raise ValueError("hybrid needs at least one collocation solution")
    estimated = read_structure(sols[-1], tolerances) if estimated is None else estimated
    nodes = max(nodes, estimated.ns + 2)  # at least one node per switching point
    result = shoot_and_update(problem, estimated, sols[-1], nodes, options, tolerances)
    out = HybridResult(problem, list(sols), estimated, result, None)
    # the arcs shot last: the estimate's, or those read again from a rejected solution (verified)
    shot = estimated if arc_kinds(result.structure) == arc_kinds(estimated) else result.structure
    if problem.objective == "time" and shot.has_singular_arcs:
        out.cross_check_note = "no adjoint-free cross-check: singular controls follow from the adjoints"
    elif problem.objective == "time" and shot.has_cruise_arcs:
        out.cross_check_note = ("no adjoint-free cross-check: on a cruise the free joints' motion follows from the "
                                "second criterion, not from the state equations and the switching times")
    elif problem.objective == "time":
        try:
            out.cross_check = solve_switching_times(problem, shot, options)
        except (StructureError, ConvergenceError) as err:  # the cross-check does not apply; shooting stands
            out.cross_check_note = f"no adjoint-free cross-check: {err}"
        if out.cross_check is not None and out.cross_check_gap() > CROSS_CHECK_TOL:
            raise StructureError(f"the adjoint-free cross-check disagrees with the shooting solution by "
                                 f"{out.cross_check_gap():.2e} s (> {CROSS_CHECK_TOL:g})")
    return out


# --------------------------------------------------------------------------
# Any maneuver: a certified result, or the best uncertified one with the reason
# --------------------------------------------------------------------------

REFINEMENT_ROUNDS = 5
"""Rounds of local mesh refinement after the last paper grid: each bisects the grid intervals
next to the events (or the trouble spots the structure reader names), so the local spacing
halves each round."""

MESH_EPSILON = 1e-6
"""Where IPOPT does not converge on a refined mesh of a minimum time (it stops at its iteration
limit with the defects at 1e-10: on an arc where minimum time hardly fixes a control it wanders
in a flat direction), :func:`solve` solves tf + MESH_EPSILON int sum u^2 on that mesh instead,
whose controls are unique, and reads it as the minimum time's (its tf lies above the mesh's
minimum by at most MESH_EPSILON times its energy; maneuver 52 of ``benchmarks/maneuvers.py``:
43 IPOPT iterations, and 929 with 1e-8)."""

REGULARIZATION_EPSILON = 1e-3
"""epsilon of the regularized problem tf + epsilon int sum u^2 that :func:`solve` solves when no
minimum-time structure is certified (:mod:`r3lib.indirect.regularization`): its certified motion
is admissible and brackets t_min."""

SINGULAR_NODES = 40
"""Shooting nodes for a structure with singular arcs (the singular control varies fast near its
junctions; with 15 nodes Newton's region of convergence is too small)."""


@dataclass
class Outcome:
    """The hybrid method's answer for any maneuver.

    ``result`` is the certified :class:`HybridResult` (its shooting solution passed
    every check of :func:`~r3lib.indirect.verification.verify`), or None; then
    ``reason`` says why no structure was certified, attempt by attempt, and the
    finest collocation solution is the best solution there is.
    """

    problem: Problem
    collocation: list[CollocationSolution]
    result: HybridResult | None
    attempts: list[str]
    regularized: Outcome | None = None  # uncertified minimum time: the regularized problem's outcome

    @property
    def certified(self) -> bool:
        return self.result is not None

    @property
    def finest(self) -> CollocationSolution:
        return max(self.collocation, key=lambda s: s.stats.grid)

    @property
    def reason(self) -> str | None:
        return None if self.certified else "; ".join(self.attempts)

    @property
    def obstacle(self) -> str | None:
        """The reason in short: an interior-control arc that refinement does not shrink and the first
        singular-arc hypothesis's refusal; else the last attempt's message (None when certified)."""
        if self.certified:
            return None
        arc = [a for a in self.attempts if a.startswith(NOT_SHRINKING)]
        singular = singular_attempts(self.attempts)
        return "; ".join(arc[:1] + singular[:1]) or (self.attempts[-1] if self.attempts else "")

    @property
    def tf(self) -> float:
        return self.result.tf if self.certified else float(self.finest.tf)

    @property
    def objective(self) -> float:
        return self.result.shooting.objective if self.certified else float(self.finest.objective)

    def as_dict(self) -> dict:
        """JSON-able: ``certified``, tf, the objective, the integrals; the shooting block and the
        structure when certified, else ``reason`` and the finest collocation's trajectory."""
        if self.certified:
            return {"certified": True, "objective": self.objective, **self.result.as_dict(),
                    "trajectory": _trajectory_dict(self.result.shooting.t, self.result.shooting.x,
                                                   self.result.shooting.u)}
        sol = self.finest
        out = {"certified": False, "obstacle": self.obstacle, "reason": self.reason, "tf": self.tf,
               "objective": self.objective, "integrals": sol.integrals(), "best": f"collocation on {sol.stats.grid} points",
               "trajectory": _trajectory_dict(sol.t, sol.x[:, :6], sol.u)}
        if self.regularized is not None:
            out["regularized"] = {"epsilon": self.regularized.problem.epsilon, **self.regularized.as_dict()}
            if self.regularized.certified:
                out["regularized"]["t_min_bracket"] = list(bracket(self.regularized.result.shooting))
        return out

    def summary(self) -> str:
        """One line: certified or not, tf and the objective."""
        name = self.problem.objective
        value = f"tf = {self.tf:.10f} s" if name == "time" else f"{name} = {self.objective:.10g} (tf = {self.tf:g} s)"
        if self.certified:
            sh = self.result.shooting
            chosen = "".join(f"; {_joints(c['joints'])} chosen by the second criterion (least energy) on "
                             f"[{c['interval'][0]:.4f}, {c['interval'][1]:.4f}] s while {_joints(c['riding_joints'])} "
                             f"{'rides its velocity bound' if len(c['riding_joints']) == 1 else 'ride their velocity bounds'}"
                             for c in sh.second_criterion())
            return (f"certified: {value}; {sh.structure.ns} switching points, {sh.iterations} Newton iterations"
                    + chosen)
        line = (f"uncertified: {value} from collocation on {self.finest.stats.grid} points; reason: "
                f"{without_failure_details(self.obstacle)} ({len(self.attempts)} attempts, listed in the reason)")
        if self.regularized is not None and self.regularized.certified:
            lo, hi = bracket(self.regularized.result.shooting)
            line += (f"; regularized (epsilon = {self.regularized.problem.epsilon:g}) certified: "
                     f"t_min in [{lo:.6f}, {hi:.6f}] s")
        return line


def _joints(joints: list[int]) -> str:
    """'joint 2' or 'joints 1, 3'."""
    return f"joint {joints[0]}" if len(joints) == 1 else f"joints {', '.join(map(str, joints))}"


def _reader_label(tol: Tolerances) -> str:
    """How an attempt names its reader: '', ' (bridging reader)', ' (singular arcs)', ..."""
    plain = Tolerances()
    words = (["bridging reader"] if (tol.gap_points, tol.gap_depth, tol.state) != (plain.gap_points, plain.gap_depth,
                                                                                   plain.state) else []) + \
        (["cruises" + ("" if tol.cruise == CRUISE_SWITCHING else f" (W below {tol.cruise:g} of its maximum)")]
         if tol.cruise else []) + \
        (["short angle-bound runs as arcs"] if tol.angle_touch != plain.angle_touch else []) + \
        (["singular arcs"] if tol.singular else []) + \
        (["held bounds"] if tol.held else []) + \
        (["free joints' bounds"] if tol.free_bounds else []) + \
        ([f"saturated within {tol.control:g}"] if tol.control != Tolerances().control else [])
    return f" ({', '.join(words)})" if words else ""


def _trajectory_dict(t, x, u) -> dict:
    return {"t": [float(v) for v in t], "q": np.asarray(x)[:, :3].tolist(), "qd": np.asarray(x)[:, 3:6].tolist(),
            "u": np.asarray(u).tolist()}


NOT_SHRINKING = "a control lies inside its bounds"  # how the attempt that stops the refinement begins

INTERIOR = "lies between its bounds"  # the reader's phrase for a control inside its bounds at consecutive points


def singular_attempts(attempts: list[str]) -> list[str]:
    """The attempts (of :attr:`Outcome.attempts`) made under a reader with singular arcs."""
    return [a for a in attempts if "singular arcs" in a.split(":")[0]]


def _not_shrinking(spans: list) -> bool:
    """True when the interior-control region has been found on three meshes in a row and did not
    shrink to half its length over the last two refinements."""
    last = spans[-3:]
    return len(last) == 3 and None not in last and last[-1] > 0.5 * last[0] > 0


def _attempt(problem: Problem, sols: list, tol: Tolerances, nodes: int, options: NewtonOptions,
             attempts: list, tried: list, transform=None) -> tuple[HybridResult | None, list, list]:
    """One structure hypothesis on the last mesh: read it with ``tol`` (then changed by
    ``transform(solution, structure)``, skipped where that gives None), shoot, verify.  Returns the
    certified result or None, the times where it met trouble, and the interior-control times."""
    sol = sols[-1]
    label = f"{sol.stats.grid} points{_reader_label(tol)}"
    try:
        structure = read_structure(sol, tol)
    except StructureError as err:
        attempts.append(f"{label}: {err}")
        return None, list(err.times), list(err.times) if INTERIOR in str(err) else []
    except (ValueError, LookupError) as err:  # a defect of this hypothesis must not cost the maneuver its result
        attempts.append(f"{label}: internal error of the structure reader (please report): "
                        f"{type(err).__name__}: {err}")
        return None, [], []
    try:
        structure = structure if transform is None else transform(sol, structure)
        if structure is None:
            return None, [], []
        cruise = singular_as_cruise(structure) if structure.has_singular_arcs else None
    except StructureError as err:  # e.g. two cruises that overlap
        attempts.append(f"{label}: its arcs cannot be changed so: {err}")
        return None, [], []
    if cruise is not None:
        structure, label = cruise, f"{label}, singular arcs beside two riding joints read as cruises"
    if structure.arcs in tried:
        return None, [], []
    tried.append(structure.arcs)
    try:
        return hybrid(problem, nodes=max(nodes, SINGULAR_NODES) if structure.has_singular_arcs else nodes,
                      tolerances=tol, options=options, collocation=sols, estimated=structure), [], []
    except (StructureError, ConvergenceError) as err:
        attempts.append(f"{label}: {type(err).__name__}: {err}")
        return None, structure.switching_times, []
    except ValueError as err:
        attempts.append(f"{label}: internal error of the shooting (please report): {err}")
        return None, [], []


def _paper_collocations(problem: Problem, grids, attempts: list) -> list[CollocationSolution]:
    """The collocations on ``grids``, each warm-started from the last one that converged; a grid on
    which IPOPT does not converge is skipped and named in ``attempts``.  Raises ConvergenceError
    when none converges, and InfeasibleProblemError (bad input) where IPOPT finds no feasible point
    on two grids in a row (on the coarsest grid alone that happens to feasible problems: a maneuver
    of chapter 7's sweep, from q3 = 2.674 near its bound, on 7 points)."""
    sols, infeasible = [], None
    for grid in grids:
        try:
            sols.append(solve_collocation(problem, grid, guess=sols[-1] if sols else None))
            infeasible = None
        except InfeasibleProblemError as err:
            if infeasible is not None:
                raise err from infeasible
            infeasible = err
            attempts.append(f"collocation on {grid} points skipped: {err}")
        except ConvergenceError as err:
            attempts.append(f"collocation on {grid} points skipped: {err}")
    if not sols:
        raise infeasible or ConvergenceError("no collocation converged: " + "; ".join(attempts))
    return sols


def _refined_collocation(problem: Problem, sol: CollocationSolution, where: list, attempts: list) -> CollocationSolution:
    """The collocation on ``sol``'s mesh refined around ``where``, warm-started from ``sol``; for a
    minimum time where IPOPT does not converge, the problem with :data:`MESH_EPSILON` on that mesh
    (said so in ``attempts``).  Raises ConvergenceError when that fails too."""
    grid = refined_grid(sol.t / sol.tf, np.array(where) / sol.tf)
    if problem.objective != "time":
        return solve_collocation(problem, grid, guess=sol)
    reg, failure = solve_or_regularized(lambda p: solve_collocation(p, grid, guess=sol), problem, MESH_EPSILON)
    if failure is None:
        return reg
    attempts.append(f"refined mesh of {reg.stats.grid} points: {failure}; solved as tf + {MESH_EPSILON:g} int sum "
                    "u^2 instead (unique controls; its tf at most that times its energy above the mesh's minimum)")
    return replace(reg, problem=problem, objective=float(reg.tf))


LIMIT_GRID = 321
"""Grid points of the regularized collocations from which :func:`solve` reads a minimum-time
structure last (:func:`_regularized_limit`)."""

LIMIT_READ = (1e-7, 1e-9)
"""The epsilons of the chain (:data:`~r3lib.collocation.dircol.LIMIT_EPSILONS`) read, in turn: of the
benchmark's maneuvers 9 is certified only from 1e-7, 34 only from 1e-9 (where its u2 saturates)."""


def _regularized_limit(problem: Problem, sols: list, nodes: int, options: NewtonOptions, attempts: list,
                       tried: list) -> tuple[HybridResult | None, CollocationSolution | None]:
    """The structure hypotheses of a minimum time once more, read from the collocations of
    tf + epsilon int sum u^2 for the epsilons of LIMIT_READ on LIMIT_GRID points (each control
    unique, so that a joint that hardly affects tf switches where its tiny switching function does
    instead of wandering inside its bounds), the singular hypotheses also with their singular arcs
    read as bang arcs (:data:`~r3lib.indirect.singular_estimates.BANG_READINGS`).  Returns the
    certified result (or None) and the last collocation read, relabelled as the minimum time's."""
    limit = None
    for reg in (c for c in regularized_chain(problem, LIMIT_GRID, sols[-1]) if c.problem.epsilon in LIMIT_READ):
        limit, first = replace(reg, problem=problem, objective=float(reg.tf)), len(attempts)
        for tol, transform in ((t, f) for t in READER_TOLERANCES + FREE_BOUNDS_TOLERANCES + SINGULAR_TOLERANCES
                               for f in ((None, *BANG_READINGS) if t.singular else (None,))):
            result, _, _ = _attempt(problem, sols + [limit], tol, nodes, options, attempts, tried, transform)
            if result is not None:
                break
        attempts[first:] = [f"collocation of tf + {reg.problem.epsilon:g} int sum u^2, {a}" for a in attempts[first:]]
        if result is not None:
            return result, limit
    if limit is None:
        attempts.append(f"collocation of tf + epsilon int sum u^2 on {LIMIT_GRID} points failed for {LIMIT_READ}")
    return None, limit


def solve(problem: Problem, grids=PAPER_GRIDS, rounds: int = REFINEMENT_ROUNDS, nodes: int = 15,
          options: NewtonOptions = NewtonOptions(), regularize: bool = True) -> Outcome:
    """The hybrid method for any maneuver: collocation on ``grids``, then on each mesh the
    structure hypotheses of :data:`READER_TOLERANCES`, each accepted only when Newton converges
    and the verification passes; if none is, the mesh is refined locally (:func:`refined_grid`)
    where the reader met trouble, or around the events of the structure that failed, and the
    collocation is solved again, warm-started, up to ``rounds`` times.  On the last mesh, where
    a minimum-time control lies between its bounds, the hypotheses of
    :data:`SINGULAR_TOLERANCES` (singular arcs) come last, after those of
    :data:`FREE_BOUNDS_TOLERANCES` (long cruises); then all of them once more, read from a
    regularized collocation (:func:`_regularized_limit`).

    Returns a certified :class:`Outcome`, or the finest collocation with the reasons; for minimum
    time (with ``regularize``) also the outcome of the regularized problem with
    :data:`REGULARIZATION_EPSILON`, whose certified motion brackets t_min.  Raises
    ConvergenceError only when no collocation converged at all, and ValueError
    (InfeasibleProblemError) for an infeasible problem such as a tf below the minimum time.
    """
    attempts, spans, interior = [], [], []
    sols = _paper_collocations(problem, grids, attempts)
    for round_ in range(rounds + 1):
        sol, where, interior, tried = sols[-1], [], [], []
        for tol in READER_TOLERANCES:
            result, trouble, inside = _attempt(problem, sols, tol, nodes, options, attempts, tried)
            if result is not None:
                return Outcome(problem, sols, result, attempts)
            where, interior = where + trouble, interior + inside
        if round_ == rounds or not where:
            break
        spans.append(max(interior) - min(interior) if interior else None)
        if _not_shrinking(spans):
            attempts.append(f"{NOT_SHRINKING} over {spans[-1]:.3g} s on a mesh refined twice there "
                            f"(before {spans[-3]:.3g} s): not a short arc or cluster that refinement resolves, but "
                            "an arc where a control lies inside its bounds (a singular arc, or a joint that does "
                            "not fix tf)")
            break
        try:
            sols.append(_refined_collocation(problem, sol, where, attempts))
        except ConvergenceError as err:
            attempts.append(f"refined mesh: collocation failed: {err}")
            break
    timed = problem.objective == "time"
    for tol in (FREE_BOUNDS_TOLERANCES if timed else ()) + (SINGULAR_TOLERANCES if interior and timed else ()):
        result, _, _ = _attempt(problem, sols, tol, nodes, options, attempts, tried)
        if result is not None:
            return Outcome(problem, sols, result, attempts)
    if timed and interior:
        result, limit = _regularized_limit(problem, sols, nodes, options, attempts, tried)
        if result is not None:
            return Outcome(problem, sols + [limit], result, attempts)
    fallback = None
    if problem.objective == "time" and regularize:
        try:
            fallback = solve(regularized(problem, REGULARIZATION_EPSILON), grids, rounds, nodes, options)
        except ConvergenceError as err:
            attempts.append(f"regularized problem (epsilon = {REGULARIZATION_EPSILON:g}): {err}")
    return Outcome(problem, sols, None, attempts, fallback)
