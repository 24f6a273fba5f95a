"""The sensitivities of a sweep row against finite differences (issue 13).

:func:`~r3lib.sweep.row.sensitivities` reads d J / d p off the multipliers of
the finest collocation.  Two finite differences check them, central in each
parameter p (vmax_1..3, u_max, load; at load 0 the second-order one-sided
difference):

* ``nlp``: the same NLP (the finest collocation's grid) solved again at p +- h,
  warm-started; this checks the multipliers and their signs, and agrees to the
  NLP's tolerance (:data:`NLP_RTOL`, :data:`NLP_ATOL`);
* ``shooting`` (certified minimum-time maneuvers): the certified multipoint BVP
  solved again at p +- h from its solution, the sensitivity of the exact
  optimum; it differs from the collocation's by the discretization.  Compared
  as elasticities (d tf / d p) p / tf, the relative change of tf per relative
  change of p, with p the parameter's scale (:func:`scale`); the sensitivities
  agree when these differ by at most :data:`ELASTICITY_ATOL`.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..collocation import solve_collocation
from ..hybrid import Outcome
from ..indirect import shoot
from ..model import QD_MAX
from ..problem import Problem
from .maneuvers import LOAD_RANGE, Maneuver
from .row import sensitivities, solve_outcome

PARAMETERS = ("vmax1", "vmax2", "vmax3", "umax", "load")
REL_STEP = 1e-4
"""Step h of the finite differences relative to the parameter's scale."""

NLP_RTOL, NLP_ATOL = 1e-3, 1e-6
"""Multiplier and NLP finite difference agree when |a - b| <= NLP_RTOL |b| + NLP_ATOL (J per unit of p)."""

ELASTICITY_ATOL = 1e-3
"""Multiplier and shooting finite difference agree when their elasticities differ by at most this
(0.1 % of tf per 100 % of the parameter's scale, i.e. 0.01 % of tf for a 10 % change)."""


def scale(problem: Problem, name: str) -> float:
    """The parameter's scale: its value (vmax_j, u_max), or the load range (15 kg) for the load."""
    if name == "load":
        return LOAD_RANGE[1]
    return problem.umax if name == "umax" else float(problem.qd_max[int(name[-1]) - 1])


def perturbed(problem: Problem, name: str, delta: float) -> Problem:
    """The problem with parameter ``name`` changed by ``delta``."""
    if name == "load":
        return problem.with_(load=problem.load + delta)
    if name == "umax":
        return problem.with_(umax=problem.umax + delta)
    vmax = np.array(problem.qd_max if problem.qd_max is not None else QD_MAX, dtype=float)
    vmax[int(name[-1]) - 1] += delta
    return problem.with_(vmax=tuple(vmax))


def difference(problem: Problem, name: str, value: Callable[[Problem], float], h: float) -> float:
    """d value / d parameter by central differences; one-sided (second order) at load 0."""
    if name == "load" and problem.load - h < LOAD_RANGE[0]:
        f0, f1, f2 = (value(perturbed(problem, name, k * h)) for k in (0, 1, 2))
        return (-3 * f0 + 4 * f1 - f2) / (2 * h)
    return (value(perturbed(problem, name, h)) - value(perturbed(problem, name, -h))) / (2 * h)


def nlp_value(outcome: Outcome) -> Callable[[Problem], float]:
    """J of a perturbed problem on the finest collocation's grid, warm-started from it."""
    sol = outcome.finest
    return lambda problem: float(solve_collocation(problem, sol.t / sol.tf, guess=sol).objective)


def shooting_value(outcome: Outcome) -> Callable[[Problem], float]:
    """tf of a perturbed problem by the certified structure's BVP, started from its solution."""
    sh = outcome.result.shooting
    return lambda problem: shoot(problem, sh.structure, sh.z, nodes=sh.nodes).tf


def check_outcome(outcome: Outcome, shooting: bool = True) -> list[dict]:
    """Per parameter: the multiplier sensitivity, the NLP finite difference and (certified minimum
    time, ``shooting``) the shooting one, with the agreement measures of the module docstring."""
    problem = outcome.problem
    mult = sensitivities(outcome.finest)
    names = dict(zip(PARAMETERS, (*(f"dtf_dvmax{j}" for j in (1, 2, 3)), "dtf_dumax", "dtf_dload")))
    exact = shooting and outcome.certified and problem.objective == "time"
    rows = []
    for name in PARAMETERS:
        h = REL_STEP * scale(problem, name)
        a, fd = mult[names[name]], difference(problem, name, nlp_value(outcome), h)
        row = {"parameter": name, "multiplier": a, "fd_nlp": fd,
               "nlp_agrees": bool(abs(a - fd) <= NLP_RTOL * abs(fd) + NLP_ATOL)}
        if exact:
            fd_exact = difference(problem, name, shooting_value(outcome), h)
            gap = abs(a - fd_exact) * scale(problem, name) / outcome.tf
            row.update(fd_shooting=fd_exact, elasticity_gap=gap, shooting_agrees=bool(gap <= ELASTICITY_ATOL))
        rows.append(row)
    return rows


def check_maneuver(maneuver: Maneuver, objective: str = "time", shooting: bool = True) -> list[dict]:
    """:func:`check_outcome` of one maneuver solved afresh (a task for a Dask worker)."""
    outcome, _ = solve_outcome(maneuver, objective)
    key = maneuver.key(objective)
    return [{"key": key, "certified": outcome.certified, **row} for row in check_outcome(outcome, shooting)]


def check_sample(client, maneuvers: list[Maneuver], objective: str = "time", shooting: bool = True) -> list[dict]:
    """:func:`check_maneuver` of a sample of maneuvers on the Dask ``client``; all rows."""
    futures = client.map(check_maneuver, maneuvers, objective=objective, shooting=shooting, pure=False)
    return [row for rows in client.gather(futures) for row in rows]
