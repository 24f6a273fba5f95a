"""How good are the collocation's adjoint estimates?  (Chapter 5, Remark 5.)

The estimates lambda~ of a collocation solution (from its defect multipliers,
:func:`r3lib.collocation.costate_estimates`), converted to BDD adjoints
(:func:`r3lib.indirect.collocation_adjoints`), are compared with the adjoints
of the shooting solution on grids whose interval count doubles, and the
observed order of their error is computed.

For the minimum time, lambda(0) is the gradient of the optimal t_f with
respect to the initial state x(0) (H = -1, eq. 25, with lambda = dV/dx of the
value function).  The same holds for the discretized problem: the NLP
multipliers are the gradient of the collocation's own optimal t_f.
:func:`value_gradient` computes such gradients by central differences, so
that one can tell whether lambda~ is a poor estimate of its own problem's
sensitivity or a good estimate of a sensitivity that differs from the exact one.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from ..indirect import ShootingSolution, collocation_adjoints
from ..problem import Problem

NLAMBDA = 6
"""The adjoints compared: lambda_1..6 of (q, qd); lambda_7 (of x7) is zero for J1."""


def shooting_adjoints_at(shooting: ShootingSolution, t: np.ndarray) -> np.ndarray:
    """The shooting adjoints (len(t), 6) at times t, linearly interpolated on the dense
    output (repeated junction times removed: the right-hand limit is kept)."""
    traj = shooting.trajectory
    keep = np.concatenate([[True], np.diff(traj.t) > 0])
    return np.column_stack([np.interp(t, traj.t[keep], traj.y[keep, 6 + i]) for i in range(NLAMBDA)])


def adjoint_errors(solutions: Sequence, shooting: ShootingSolution) -> list[dict]:
    """Per collocation solution: its grid, t_f minus the shooting t_f, and the error
    (converted estimate minus shooting adjoint, at the grid points) of each lambda_i
    as its mean ('mean') and its largest absolute value ('max')."""
    out = []
    for sol in solutions:
        lam, _ = collocation_adjoints(sol, shooting.structure)
        err = lam[:, :NLAMBDA] - shooting_adjoints_at(shooting, sol.t)
        out.append({"grid": len(sol.t), "tf_error": float(sol.tf - shooting.tf),
                    "mean": err.mean(axis=0), "max": np.abs(err).max(axis=0)})
    return out


def error_orders(errors: Sequence[float]) -> list[float]:
    """Observed orders log2(e_k / e_{k+1}) of errors on grids whose interval count doubles."""
    e = np.abs(np.asarray(errors, dtype=float))
    if e.ndim != 1 or len(e) < 2 or np.any(e == 0):
        raise ValueError("need at least two nonzero errors on successively doubled grids")
    return [float(np.log2(e[k] / e[k + 1])) for k in range(len(e) - 1)]


def value_gradient(solve: Callable[[Problem], float], problem: Problem, joint: int, step: float = 1e-4) -> float:
    """d(optimal value)/d q_joint(0) by central differences: ``solve`` maps a problem
    to its optimal value (e.g. the minimum t_f by collocation or by shooting);
    ``joint`` counts from 1.  For J1 this is lambda_joint(0)."""
    if joint not in (1, 2, 3) or not step > 0:
        raise ValueError(f"joint must be 1, 2 or 3 and step positive, got {joint!r} and {step!r}")
    values = []
    for sign in (1.0, -1.0):
        q0 = list(problem.q0)
        q0[joint - 1] += sign * step
        values.append(solve(dataclasses.replace(problem, q0=tuple(q0))))
    return (values[0] - values[1]) / (2 * step)
