"""Reading a collocation solution for the book (Remark 4, Table 1): active bounds, oscillations, sparsity, multistart."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..problem import Problem
from .dircol import NQ, NU, NX, CollocationSolution, box_bounds, paper_guess, robot_transcription
from .solve import solve_transcription
from .transcription import normalized_grid



def active_velocity_bounds(sol: CollocationSolution, tol: float = 1e-5) -> np.ndarray:
    """(N, 3) mask of grid points where |qd_i| is at its bound of eq. 11 within ``tol``.

    IPOPT leaves active variables about 1e-7 inside their bounds, so the
    tolerance is not much smaller than 1e-5 (see the reference notes).
    """
    if sol.problem.qd_max is None:
        return np.zeros((len(sol.t), NQ), dtype=bool)
    return np.abs(sol.x[:, NQ : 2 * NQ]) >= sol.problem.qd_max - tol


def control_oscillation(sol: CollocationSolution, tol: float = 1e-5) -> list[dict]:
    """Per joint: grid points on a velocity-bounded arc and the mean |u_{k+1} - u_k| on and off them.

    Remark 4: on constrained arcs the discretized controls oscillate, since
    the state constraint holds only at the grid points.
    """
    active = active_velocity_bounds(sol, tol)
    rows = []
    for j in range(NQ):
        step = np.abs(np.diff(sol.u[:, j]))
        on = active[:-1, j] & active[1:, j]
        rows.append({
            "joint": j + 1,
            "points on arc": int(active[:, j].sum()),
            "mean |du| on arc": float(step[on].mean()) if on.any() else float("nan"),
            "mean |du| elsewhere": float(step[~on].mean()) if (~on).any() else float("nan"),
        })
    return rows


def midpoint_excess(sol: CollocationSolution) -> np.ndarray:
    """(3,) the largest |qd_i| - qd_i,max (eq. 11) of the Hermite cubic at the interval midpoints.

    Remark 4: the bounds hold at the grid points only; where the controls oscillate on a
    velocity-bounded arc, the cubic between the points passes beyond the bound (positive values).
    """
    if sol.problem.qd_max is None:
        return np.full(NQ, -np.inf)
    mid = sol.state(np.asarray(sol.t_mid))[:, NQ : 2 * NQ]
    return np.max(np.abs(mid) - np.asarray(sol.problem.qd_max), axis=0)


def dense_block_nonzeros(n: int, n_fixed: int = 13, nx: int = NX, nu: int = NU) -> int:
    """Nonzeros if every entry of each interval's nx x (2 (nx+nu) + 1) Jacobian block counted,
    minus the columns of fixed boundary values (for comparing NZJAC with Table 1)."""
    width = 2 * (nx + nu) + 1
    return nx * width * (n - 1) - nx * n_fixed


@dataclass(frozen=True)
class MultistartResult:
    """Final values of tf from random initial guesses, and how many starts failed (with their statuses)."""

    tf: np.ndarray
    failures: tuple[str, ...]

    def distinct(self, digits: int = 8) -> dict[float, int]:
        """Distinct final values of tf (rounded) and how often each was reached."""
        values, counts = np.unique(np.round(self.tf, digits), return_counts=True)
        return {float(v): int(c) for v, c in zip(values, counts)}


def random_guess(problem: Problem, tau: np.ndarray, rng: np.random.Generator, scale: float):
    """A perturbed paper guess: tf in [0.3, 2] s, q off the line, qd and u uniform within (scale x) their bounds."""
    tf = float(rng.uniform(0.3, 2.0))
    x, u = paper_guess(problem, tau * tf)
    inner = slice(1, len(tau) - 1)
    qd_max = problem.qd_max if problem.qd_max is not None else np.full(NQ, 3.0)
    x[inner, :NQ] += scale * 0.5 * rng.normal(size=(len(tau) - 2, NQ))
    x[inner, NQ : 2 * NQ] = scale * rng.uniform(-1, 1, size=(len(tau) - 2, NQ)) * qd_max
    u = scale * rng.uniform(-problem.umax, problem.umax, size=u.shape)
    return x, u, tf


def multistart(problem: Problem, grid: int, starts: int, seed: int = 0) -> MultistartResult:
    """Solve the minimum-time NLP on ``grid`` from ``starts`` random guesses (for Table 1's 7-point row).

    The perturbation scale cycles through 0 (the paper's guess with a random
    tf), 0.3 and 1.
    """
    if problem.objective != "time":
        raise ValueError("multistart is for the minimum-time problem (free tf)")
    rng = np.random.default_rng(seed)
    tau = normalized_grid(grid)
    tr = robot_transcription("time", tuple(tau), 1e-10, 3000, True)
    lbz, ubz = box_bounds(problem, tr)
    tfs, failures = [], []
    for i in range(int(starts)):
        x, u, tf = random_guess(problem, tau, rng, (0.0, 0.3, 1.0)[i % 3])
        try:
            tfs.append(solve_transcription(tr, x, u, tf, lbz, ubz, problem.x0, problem.xf, [problem.load]).tf)
        except ConvergenceError as err:
            failures.append(err.diagnostics.get("status", str(err)))
    return MultistartResult(np.array(tfs), tuple(failures))
