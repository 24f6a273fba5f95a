"""Solving a transcription with IPOPT (or CasADi's SQP) and reading off the solution (sec. 3.3, Remark 3).

:func:`solve_transcription` runs the NLP of a :class:`~r3lib.collocation.transcription.Transcription`;
:func:`costate_estimates` turns the defect multipliers into von Stryk's adjoint
estimates; :func:`hermite_states` is DIRCOL's piecewise cubic state.
"""
from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ConvergenceError
from ..quiet import quiet_c_stdout
from .transcription import Transcription

SUCCESS = ("Solve_Succeeded",)
"""IPOPT return statuses accepted as a solution."""

INFEASIBLE = ("Infeasible_Problem_Detected",)
"""IPOPT return statuses that indicate an infeasible NLP (a failed restoration phase does not prove it)."""


class InfeasibleProblemError(ConvergenceError, ValueError):
    """The NLP has no feasible point, e.g. a prescribed tf below the minimum time.

    It is both a :class:`ConvergenceError` (IPOPT did not find a solution,
    diagnostics attached) and a :class:`ValueError` (the input is at fault).
    """



@dataclass(frozen=True)
class RawSolution:
    """What IPOPT returned for a :class:`Transcription`, unpacked."""

    x: np.ndarray
    u: np.ndarray
    tf: float
    objective: float
    defect_multipliers: np.ndarray  # (N-1, nx)
    lam_z: np.ndarray  # bound multipliers of the full vector z (0 for fixed entries)
    iterations: int
    seconds: float
    status: str
    timings: dict
    lam_p: np.ndarray | None = None  # CasADi's multipliers of the parameters p: -(d objective / d p) at the optimum


def solve_transcription(
    tr: Transcription,
    x_guess: np.ndarray,
    u_guess: np.ndarray,
    tf: float,
    lbz: np.ndarray,
    ubz: np.ndarray,
    x_start: np.ndarray,
    x_end: np.ndarray,
    theta=(),
) -> RawSolution:
    """Solve the NLP from a guess; raise ConvergenceError unless IPOPT succeeded.

    lbz, ubz : bounds of the full vector z (only the free entries are used);
    tf : the initial guess of tf (free) or the prescribed tf;
    theta : the constant ODE parameters.
    """
    z0 = np.clip(tr.pack(x_guess, u_guess, tf), lbz, ubz)
    p = tr.parameters(x_start, x_end, tf, theta)
    ndef, nw = tr.nleq, tr.ny
    # the slacks of the total variation term (if any) start at |u_{k+1} - u_k| of the guess
    s0 = np.abs(np.diff(tr.unpack(z0)[1], axis=0)).ravel() if tr.n_slack else np.zeros(0)
    bounds = {"x0": np.concatenate([z0[tr.free], s0]),
              "lbx": np.concatenate([lbz[tr.free], np.zeros(tr.n_slack)]),
              "ubx": np.concatenate([ubz[tr.free], np.full(tr.n_slack, np.inf)]),
              "lbg": np.concatenate([np.zeros(ndef), np.full(2 * tr.n_slack, -np.inf)]), "ubg": 0}
    t0 = time.perf_counter()
    with quiet_c_stdout() if tr.nlp_solver == "sqp" else contextlib.nullcontext():
        res = tr.solver(**bounds, p=p)
    seconds = time.perf_counter() - t0
    stats = tr.solver.stats()
    status = str(stats["return_status"])
    w = np.array(res["x"]).ravel()
    z = np.zeros(tr.nz)
    z[tr.free] = w[:nw]
    z[tr.fixed_indices()] = p[: len(tr.fixed_indices())]
    lam_z = np.zeros(tr.nz)
    lam_z[tr.free] = np.array(res["lam_x"]).ravel()[:nw]
    x, u, tf_sol = tr.unpack(z)
    variation = (tr.smoothing or 0.0) * float(np.sum(w[nw:]))
    raw = RawSolution(
        x,
        u,
        tf_sol,
        float(res["f"]) - variation,  # the objective of the problem, without the smoothing term
        np.reshape(np.array(res["lam_g"]).ravel()[:ndef], (tr.n - 1, tr.nx)),
        lam_z,
        int(stats["iter_count"]),
        seconds,
        status,
        {k[7:]: float(v) for k, v in stats.items() if k.startswith("t_wall_nlp")},
        np.array(res["lam_p"]).ravel(),
    )
    _raise_unless_solved(tr, raw, float(np.abs(np.array(res["g"]).ravel()[:ndef]).max(initial=0.0)))
    return raw


def _raise_unless_solved(tr: Transcription, raw: RawSolution, defect: float) -> None:
    if raw.status in SUCCESS:
        return
    name = "IPOPT" if tr.nlp_solver == "ipopt" else "SQP (qpOASES)"
    diagnostics = {
        "status": raw.status,
        "iterations": raw.iterations,
        "grid": tr.n,
        "tf": raw.tf,
        "objective": raw.objective,
        "max_defect": defect,
    }
    if raw.status in INFEASIBLE:
        hint = "" if tr.free_tf else (
            f": the prescribed tf = {raw.tf:g} s is probably infeasible (shorter than the minimum time)"
        )
        raise InfeasibleProblemError(
            f"{name} found no feasible point on {tr.n} grid points ({raw.status}){hint}", diagnostics
        )
    raise ConvergenceError(
        f"{name} did not converge on {tr.n} grid points: {raw.status} after {raw.iterations} iterations "
        f"(max defect {defect:.2e})",
        diagnostics,
    )


def costate_estimates(nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Adjoint estimates at grid points (N, nx) and midpoints (N-1, nx) from defect multipliers.

    lambda(t_{k+1/2}) = -nu_k; lambda(t_k) = -(nu_{k-1} + nu_k) / 2 at interior
    points; at t_1 and t_N linear extrapolation through the neighbouring
    midpoint and grid point, lambda(t_1) = 2 lambda(t_{3/2}) - lambda(t_2).
    """
    mid = -np.asarray(nu)
    grid = np.empty((len(mid) + 1, mid.shape[1]))
    grid[1:-1] = (mid[:-1] + mid[1:]) / 2
    grid[0] = 2 * mid[0] - grid[1] if len(mid) > 1 else mid[0]
    grid[-1] = 2 * mid[-1] - grid[-2] if len(mid) > 1 else mid[-1]
    return grid, mid


def hermite_states(t_grid: np.ndarray, x: np.ndarray, xdot: np.ndarray, t) -> np.ndarray:
    """The piecewise cubic C^1 state of DIRCOL at times t (Hermite interpolation)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if np.any(t < t_grid[0] - 1e-12) or np.any(t > t_grid[-1] + 1e-12):
        raise ValueError(f"times must lie in [0, tf] = [{t_grid[0]:g}, {t_grid[-1]:g}]")
    k = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, len(t_grid) - 2)
    h = (t_grid[k + 1] - t_grid[k])[:, None]
    s = ((t - t_grid[k]) / h[:, 0])[:, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * x[k] + h10 * h * xdot[k] + h01 * x[k + 1] + h11 * h * xdot[k + 1]


def evaluate_ode(ode: ca.Function, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """f(x_k, u_k) at all rows, (N, nx)."""
    return np.array(ode.map(len(x))(x.T, u.T)).T


