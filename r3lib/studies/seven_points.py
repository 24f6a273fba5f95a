"""Table 1's 7-point row: where could its tf (`paper.TABLE1`) come from?  (Chapter 3.)

Two kinds of checks of the minimum-time NLP on the 7-point grid:

- :func:`iterates`: t_f and the largest defect after each iteration from the
  paper's guess (t_f = 1 s), for IPOPT and for the active-set SQP method: an
  early stop of NPSOL would have returned one of its iterates;
- :func:`solve_variant`: the Hermite-Simpson NLP (sec. 3.3, as in
  :mod:`r3lib.collocation`) rebuilt with CasADi's Opti in plausible variants
  of the discretization that the paper does not spell out: piecewise linear
  or piecewise constant controls, the cost state x7 of eq. 14 kept or left
  out, the bounds eqs. 10-11 at the grid points only or also at the interval
  midpoints; optionally with t_f fixed (to show that a t_f is feasible).
  :func:`violation` measures how well a point satisfies the NLP's constraints.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..collocation import solve_collocation
from ..collocation.dircol import NQ, NU, NX, paper_guess, robot_ode
from ..collocation.transcription import normalized_grid
from ..errors import ConvergenceError
from ..problem import Problem

CONTROLS = ("linear", "constant")
"""Control on an interval: linear between the grid values (DIRCOL) or constant (the left value)."""


@dataclass(frozen=True)
class Variant:
    """One discretization of the 7-point NLP (see the module docstring)."""

    controls: str = "linear"
    x7: bool = True
    midpoint_bounds: bool = False

    def __post_init__(self) -> None:
        if self.controls not in CONTROLS:
            raise ValueError(f"controls must be one of {CONTROLS}, got {self.controls!r}")

    def label(self) -> str:
        return (f"controls {self.controls}, x7 {'on' if self.x7 else 'off'}, bounds at "
                f"{'grid points and midpoints' if self.midpoint_bounds else 'grid points'}")


def iterates(problem: Problem, grid: int = 7, nlp_solver: str = "ipopt", max_iter: int = 60) -> list[dict]:
    """t_f, the largest defect and the status after k = 1, 2, ... iterations from the paper's
    guess, until the solver reports success (each k is a fresh run stopped after k iterations;
    the defect of the converged point is not reported, NaN)."""
    out = []
    for k in range(1, max_iter + 1):
        try:
            sol = solve_collocation(problem, grid, max_iter=k, nlp_solver=nlp_solver)
        except ConvergenceError as err:
            d = err.diagnostics
            out.append({"iteration": k, "tf": d["tf"], "max_defect": d["max_defect"], "status": d["status"]})
            continue
        out.append({"iteration": k, "tf": sol.tf, "max_defect": float("nan"), "status": sol.stats.status})
        break
    return out


def _ode(problem: Problem, x7: bool):
    """f(x, u) of eqs. 13-14 with the problem's load, on 7 states or on (q, qd) only."""
    f = robot_ode("time")
    if x7:
        return lambda x, u: f(x, u, problem.load)
    return lambda x, u: f(ca.vertcat(x, 0), u, problem.load)[: 2 * NQ]


def _interval(f, xk, uk, xk1, uk1, h, controls: str):
    """The Hermite-Simpson defect of one interval and its midpoint state (sec. 3.3)."""
    fk, fk1 = f(xk, uk), f(xk1, uk1)
    x_mid = (xk + xk1) / 2 + h / 8 * (fk - fk1)
    u_mid = (uk + uk1) / 2 if controls == "linear" else uk
    return xk1 - xk - h / 6 * (fk + 4 * f(x_mid, u_mid) + fk1), x_mid


def _box(problem: Problem) -> np.ndarray:
    inf = np.inf
    q_max = problem.q_max if problem.q_max is not None else np.full(NQ, inf)
    qd_max = problem.qd_max if problem.qd_max is not None else np.full(NQ, inf)
    return np.concatenate([q_max, qd_max])


def _constraints(problem: Problem, variant: Variant, tau, x, u, tf):
    """(defects, states to bound) of the NLP at (x, u, tf); x is (nx, N), u is (3, N)."""
    f = _ode(problem, variant.x7)
    defects, bounded = [], [x[: 2 * NQ, k] for k in range(len(tau))]
    for k in range(len(tau) - 1):
        d, x_mid = _interval(f, x[:, k], u[:, k], x[:, k + 1], u[:, k + 1], tf * (tau[k + 1] - tau[k]), variant.controls)
        defects.append(d)
        if variant.midpoint_bounds:
            bounded.append(x_mid[: 2 * NQ])
    return defects, bounded


def solve_variant(problem: Problem, variant: Variant, grid: int = 7, tf: float | None = None) -> dict:
    """The minimum-time NLP in ``variant`` from the paper's guess by IPOPT; with ``tf`` given,
    the feasibility problem at that t_f (objective 0).  Returns tf, status and the point."""
    tau = normalized_grid(grid)
    nx = NX if variant.x7 else 2 * NQ
    opti = ca.Opti()
    x, u = opti.variable(nx, len(tau)), opti.variable(NU, len(tau))
    t_f = opti.variable() if tf is None else tf
    defects, bounded = _constraints(problem, variant, tau, x, u, t_f)
    for d in defects:
        opti.subject_to(d == 0)
    box = _box(problem)
    for s in bounded:
        for i in np.flatnonzero(np.isfinite(box)):
            opti.subject_to(opti.bounded(-box[i], s[i], box[i]))
    opti.subject_to(opti.bounded(-problem.umax, ca.vec(u), problem.umax))
    opti.subject_to(x[:, 0] == problem.x0[:nx])
    opti.subject_to(x[: 2 * NQ, -1] == problem.xf[: 2 * NQ])
    x_guess, u_guess = paper_guess(problem, tau * (1.0 if tf is None else tf))
    opti.set_initial(x, x_guess[:, :nx].T)
    opti.set_initial(u, u_guess.T)
    if tf is None:
        opti.subject_to(t_f >= 0)
        opti.set_initial(t_f, 1.0)
        opti.minimize(t_f)
    else:
        opti.minimize(0)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10,
                                                  "bound_relax_factor": 0.0, "max_iter": 3000})
    try:
        sol = opti.solve()
        status, stats = "solved", sol.stats()
        value = sol.value
    except RuntimeError:
        stats = opti.stats()
        status, value = str(stats["return_status"]), opti.debug.value
    x_val, u_val = np.atleast_2d(value(x)), np.atleast_2d(value(u))
    tf_val = float(value(t_f)) if tf is None else float(tf)
    return {"tf": tf_val, "status": status, "iterations": int(stats["iter_count"]), "x": x_val.T, "u": u_val.T}


def violation(problem: Problem, variant: Variant, x: np.ndarray, u: np.ndarray, tf: float) -> dict:
    """Largest defect, largest bound violation (grid points, and midpoints in the variant)
    and largest boundary-value error of the point (x (N, nx), u (N, 3), tf)."""
    tau = normalized_grid(len(x))
    defects, bounded = _constraints(problem, variant, tau, ca.DM(x.T), ca.DM(u.T), tf)
    box = _box(problem)
    over = max(float(np.max(np.abs(np.array(s).ravel()) - box)) for s in bounded)
    over = max(over, float(np.max(np.abs(u) - problem.umax)))
    ends = max(float(np.max(np.abs(x[0] - problem.x0[: x.shape[1]]))),
               float(np.max(np.abs(x[-1, : 2 * NQ] - problem.xf[: 2 * NQ]))))
    return {"defect": max(float(np.max(np.abs(np.array(d)))) for d in defects),
            "bounds": max(over, 0.0), "boundary": ends}
