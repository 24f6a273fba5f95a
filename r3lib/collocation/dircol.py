"""DIRCOL for the robot: the NLP of a :class:`~r3lib.problem.Problem` and its solution (sec. 3.3, Table 1).

:func:`solve_collocation` applies the generic Hermite-Simpson transcription to
eqs. 12-14 with the bounds of eqs. 9-11 as box constraints at the grid points
(Remark 1); :func:`refine` is the paper's refinement 7 -> 81 points.  One NLP per
objective and grid serves every maneuver and load (they are NLP parameters);
its two interval derivative functions are compiled to C once
(:mod:`r3lib.codecache`).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Iterator, TypeVar

import casadi as ca
import numpy as np

from ..errors import ConvergenceError
from ..model import casadi_functions, drive_matrix, integrand
from ..problem import FREE_TF_OBJECTIVES, Problem, integral_of
from ..codecache import compile_functions
from .solve import RawSolution, costate_estimates, evaluate_ode, hermite_states, solve_transcription
from .transcription import NLP_SOLVERS, Transcription, interval_functions, normalized_grid, transcribe

NQ = 3
"""Number of joints."""

NX = 7
"""States (q, qd, x7) of eqs. 12-14."""

NU = 3
"""Controls u of eq. 1."""

T = TypeVar("T")

PAPER_GRIDS = (7, 13, 21, 47, 81)
"""The refinement sequence of Table 1."""

PAPER_GUESS_TF = 1.0
"""Initial estimate of the final time in the paper's sec. 4 [s]."""




@dataclass(frozen=True)
class NLPStats:
    """One row of Table 1: grid size, NLP dimensions, iterations, sparsity, time, result."""

    grid: int
    ny: int
    nleq: int
    iterations: int
    nzjac: float  # percent of non-zero entries of the constraint Jacobian
    seconds: float  # IPOPT solve time
    tf: float
    objective: float
    status: str  # IPOPT return status
    build_seconds: float = 0.0  # time to build the NLP (0 when it came from the cache)
    timings: dict = field(default_factory=dict)  # IPOPT's wall times per NLP function [s]
    smoothing: float | None = None  # weight of the controls' total variation in the objective, if any


@dataclass(frozen=True)
class CollocationSolution:
    """A converged DIRCOL solution of a :class:`Problem`."""

    problem: Problem
    t: np.ndarray  # (N,) grid times, t[0] = 0, t[-1] = tf
    x: np.ndarray  # (N, 7) states (q, qd, x7) at the grid points
    u: np.ndarray  # (N, 3) controls at the grid points
    tf: float
    objective: float  # x7(tf) for energy/power, tf for time, tf + epsilon x7(tf) regularized
    t_mid: np.ndarray  # (N-1,) interval midpoints
    costate: np.ndarray  # (N, 7) adjoint estimates at the grid points
    costate_mid: np.ndarray  # (N-1, 7) adjoint estimates at the midpoints
    bound_multipliers: dict  # 'q', 'qd', 'u' -> (N, 3) IPOPT lam_x of the box bounds (signed)
    stats: NLPStats
    load_multiplier: float | None = None  # CasADi's lam_p of the load parameter: -(d objective / d load)

    @cached_property
    def xdot(self) -> np.ndarray:
        """f(x_k, u_k) at the grid points (eqs. 13-14), (N, 7)."""
        return evaluate_ode(self.problem.robot.ode(self.problem.integral, self.problem.energy_weights), self.x, self.u)

    def state(self, t) -> np.ndarray:
        """States at times t from the piecewise cubic Hermite interpolant, (len(t), 7)."""
        return hermite_states(self.t, self.x, self.xdot, t)

    def control(self, t) -> np.ndarray:
        """Controls at times t, piecewise linear, (len(t), 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if np.any(t < -1e-12) or np.any(t > self.tf + 1e-12):
            raise ValueError(f"times must lie in [0, tf] = [0, {self.tf:g}]")
        return np.column_stack([np.interp(t, self.t, self.u[:, j]) for j in range(NU)])

    def hamiltonian(self) -> np.ndarray:
        """H = lambda^T f(x, u) at the grid points with the adjoint estimates (eq. 16).

        For the minimum-time problem it should be close to -1 (eq. 25).
        """
        return np.einsum("ij,ij->i", self.costate, self.xdot)

    @cached_property
    def _switching(self) -> np.ndarray:
        rob = self.problem.robot
        dm = drive_matrix()
        w = np.array(
            [dm @ np.linalg.solve(rob.mass_matrix(x[:NQ]), lam[NQ : 2 * NQ]) for x, lam in zip(self.x, self.costate)]
        )
        w.flags.writeable = False  # computed once: the structure reader asks for it many times
        return w

    def switching_functions(self) -> np.ndarray:
        """W_j = lambda2^T M^-1 D e_j at the grid points, (N, 3) (eq. 24 with D, see notes); read-only."""
        return self._switching

    def integrals(self) -> dict[str, float]:
        """Energy (eq. 7) and power (eq. 8) integrals along the collocation solution (Simpson on the cubic)."""
        out = {}
        for name in ("energy", "power"):
            out[name] = _simpson_integral(self, name)
        return out


def _simpson_integral(sol: CollocationSolution, objective: str) -> float:
    """Integral of the eq. 7/8 integrand with Simpson's rule on each interval (as the scheme does)."""
    def run(x, u):
        return np.array([float(integrand(objective, xi[NQ : 2 * NQ], ui)) for xi, ui in zip(x, u)])

    x_mid = sol.state(sol.t_mid)
    u_mid = (sol.u[:-1] + sol.u[1:]) / 2
    left, right, mid = run(sol.x[:-1], sol.u[:-1]), run(sol.x[1:], sol.u[1:]), run(x_mid, u_mid)
    return float(np.sum(np.diff(sol.t) / 6 * (left + 4 * mid + right)))


@functools.lru_cache(maxsize=None)
def robot_ode(objective: str, weights: tuple = (1.0, 1.0, 1.0)) -> ca.Function:
    """f(x, u, theta) of eqs. 13-14 with the load mass theta = (m_L,) as a parameter (``weights``
    of the energy's joint terms, :func:`~r3lib.model.robot.integrand`)."""
    f = casadi_functions()
    x, u, ml = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("mL")
    q, qd = x[:NQ], x[NQ : 2 * NQ]
    rhs = ca.vertcat(qd, f.qdd(q, qd, u, ml), integrand(objective, qd, u, weights))
    name = objective if weights == (1.0, 1.0, 1.0) else f"{objective}_w{''.join(str(int(w)) for w in weights)}"
    return ca.Function(f"r3_{name}", [x, u, ml], [rhs], ["x", "u", "theta"], ["xdot"])


@functools.lru_cache(maxsize=None)
def robot_interval_functions(objective: str, compiled: bool,
                             weights: tuple = (1.0, 1.0, 1.0)) -> tuple[ca.Function, ca.Function, ca.Function]:
    funs = interval_functions(robot_ode(objective, weights))
    if not compiled:
        return funs
    # the defect itself stays a CasADi SX function, so that the NLP remains differentiable
    return (funs[0], *compile_functions(list(funs[1:])))


@functools.lru_cache(maxsize=64)
def robot_transcription(
    objective: str, tau: tuple, tol: float, max_iter: int, compiled: bool, nlp_solver: str = "ipopt",
    epsilon: float | None = None, weights: tuple = (1.0, 1.0, 1.0), smoothing: float | None = None,
) -> Transcription:
    """The NLP of the robot problem on a grid, built once per process.

    Boundary values and the load are NLP parameters, the bounds are given at
    solve time, so one NLP serves every maneuver with this objective and grid
    (and, for the regularized objective tf + epsilon x7(tf), this epsilon).
    """
    integral, free_tf = integral_of(objective), objective in FREE_TF_OBJECTIVES
    return transcribe(
        robot_ode(integral, weights),
        np.array(tau),
        free_tf,
        fixed_end=range(2 * NQ),  # q(tf), qd(tf) of eq. 5; x7(tf) is free (for J1 too, Remark 2)
        mayer_state=None if objective == "time" else NX - 1,
        tol=tol,
        max_iter=max_iter,
        interval=robot_interval_functions(integral, compiled, weights),
        nlp_solver=nlp_solver,
        regularization=epsilon if objective == "regularized" else None,
        smoothing=smoothing,
    )


def box_bounds(problem: Problem, tr: Transcription) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the full vector z: eqs. 9-11 at every grid point (Remark 1), tf > 0."""
    inf = np.inf
    q_max = problem.q_max if problem.q_max is not None else np.full(NQ, inf)
    qd_max = problem.qd_max if problem.qd_max is not None else np.full(NQ, inf)
    x_hi = np.concatenate([q_max, qd_max, [inf]])
    u_hi = np.full(NU, problem.umax)
    hi = tr.pack(np.tile(x_hi, (tr.n, 1)), np.tile(u_hi, (tr.n, 1)), inf)
    lo = -hi
    lo[-1] = 0.0
    return lo, hi


def paper_guess(problem: Problem, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper's initial estimate (sec. 4): q linear from q0 to qf, qd = 0, u = 0, x7 = 0."""
    s = (t - t[0]) / (t[-1] - t[0])
    q = np.asarray(problem.q0) + s[:, None] * (np.asarray(problem.qf) - np.asarray(problem.q0))
    return np.column_stack([q, np.zeros((len(t), NX - NQ))]), np.zeros((len(t), NU))


def _initial_guess(problem: Problem, tau: np.ndarray, guess: CollocationSolution | None):
    """States, controls and tf to start from: the paper's guess or an interpolated solution."""
    if guess is None:
        tf = PAPER_GUESS_TF if problem.tf is None else problem.tf
        x, u = paper_guess(problem, tau * tf)
        return x, u, tf
    if not isinstance(guess, CollocationSolution):
        raise ValueError(f"guess must be a CollocationSolution or None, got {type(guess).__name__}")
    tf = guess.tf if problem.tf is None else problem.tf
    t = tau * guess.tf
    return guess.state(t), guess.control(t), tf


def solve_collocation(
    problem: Problem,
    grid: int | np.ndarray,
    guess: CollocationSolution | None = None,
    tol: float = 1e-10,
    max_iter: int = 3000,
    compiled: bool = True,
    nlp_solver: str = "ipopt",
    smoothing: float | None = None,
) -> CollocationSolution:
    """Solve ``problem`` by DIRCOL's direct collocation on ``grid`` (sec. 3.3).

    grid : number of equidistant grid points, or a normalized grid in [0, 1].
    guess : a solution to warm-start from (interpolated onto the new grid);
        None starts from the paper's guess (linear q, qd = 0, u = 0, tf = 1 s
        for the minimum-time problem, the prescribed tf otherwise).
    compiled : evaluate the NLP functions as C code compiled by gcc and
        cached on disk (:func:`compile_functions`; same results, faster).
    nlp_solver : 'ipopt' (default) or 'sqp' (an active-set SQP method, to
        compare iteration counts with the paper's NPSOL; slower here).
    smoothing : a weight rho > 0 adds rho times the total variation of the
        controls to the objective (:func:`~r3lib.collocation.transcription.smoothing_terms`).
    Raises ConvergenceError (InfeasibleProblemError for an infeasible NLP,
    e.g. a prescribed tf below the minimum time) unless IPOPT succeeds.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be an r3lib Problem, got {type(problem).__name__}")
    if not (tol > 0 and int(max_iter) >= 0):
        raise ValueError(f"tol = {tol!r} must be positive and max_iter = {max_iter!r} non-negative")
    tau = normalized_grid(grid)
    n_cached = robot_transcription.cache_info().currsize
    if nlp_solver not in NLP_SOLVERS:
        raise ValueError(f"unknown NLP solver {nlp_solver!r}: expected one of {NLP_SOLVERS}")
    tr = robot_transcription(problem.objective, tuple(tau), float(tol), int(max_iter), bool(compiled), nlp_solver,
                             problem.epsilon, problem.energy_weights, smoothing)
    built = robot_transcription.cache_info().currsize > n_cached
    x0, u0, tf0 = _initial_guess(problem, tau, guess)
    lbz, ubz = box_bounds(problem, tr)
    raw = solve_transcription(tr, x0, u0, tf0, lbz, ubz, problem.x0, problem.xf, [problem.load])
    return _solution(problem, tr, raw, built)


def _solution(problem: Problem, tr: Transcription, raw: RawSolution, built: bool) -> CollocationSolution:
    t = tr.tau * raw.tf
    lam, lam_mid = costate_estimates(raw.defect_multipliers)
    lam_x = raw.lam_z[: tr.n * tr.nx].reshape(tr.n, tr.nx)
    lam_u = raw.lam_z[tr.n * tr.nx : tr.n * (tr.nx + tr.nu)].reshape(tr.n, tr.nu)
    stats = NLPStats(
        grid=tr.n,
        ny=tr.ny,
        nleq=tr.nleq,
        iterations=raw.iterations,
        nzjac=tr.nzjac,
        seconds=raw.seconds,
        tf=raw.tf,
        objective=raw.objective,
        status=raw.status,
        build_seconds=tr.build_seconds if built else 0.0,
        timings=raw.timings,
        smoothing=tr.smoothing,
    )
    return CollocationSolution(
        problem=problem,
        t=t,
        x=raw.x,
        u=raw.u,
        tf=raw.tf,
        objective=raw.objective,
        t_mid=(t[:-1] + t[1:]) / 2,
        costate=lam,
        costate_mid=lam_mid,
        bound_multipliers={"q": lam_x[:, :NQ], "qd": lam_x[:, NQ : 2 * NQ], "u": lam_u},
        stats=stats,
        load_multiplier=None if raw.lam_p is None else float(raw.lam_p[-1]),
    )


def solve_or_regularized(solve: Callable[[Problem], T], problem: Problem, epsilon: float) -> tuple[T, str | None]:
    """``solve(problem)`` for a minimum time, or where IPOPT does not converge on it (on a flat
    direction of a control that the minimum time hardly fixes), ``solve`` of tf + ``epsilon``
    int sum u^2 instead: the result and the plain problem's failure (None where it converged).
    Raises ConvergenceError naming both failures."""
    try:
        return solve(problem), None
    except ConvergenceError as err:
        failure = str(err)
    try:
        return solve(problem.with_(objective="regularized", epsilon=float(epsilon))), failure
    except ConvergenceError as err:
        raise ConvergenceError(f"{failure}; with tf + {epsilon:g} int sum u^2: {err}") from err


def refine(problem: Problem, grids=PAPER_GRIDS, **kw) -> list[CollocationSolution]:
    """The paper's refinement (Table 1): solve on each grid, warm-started from the previous one.

    ``kw`` go to :func:`solve_collocation` (tol, max_iter; ``guess`` for the first grid).
    """
    grids = list(grids)
    if not grids:
        raise ValueError("refine needs at least one grid")
    guess = kw.pop("guess", None)
    out = []
    for grid in grids:
        guess = solve_collocation(problem, grid, guess=guess, **kw)
        out.append(guess)
    return out


LIMIT_EPSILONS = (1e-3, 1e-5, 1e-7, 1e-9)
"""The weights of :func:`regularized_chain` in :func:`r3lib.hybrid.solve`, decreasing."""


def regularized_chain(problem: Problem, grid: int | np.ndarray, guess: CollocationSolution,
                      epsilons=LIMIT_EPSILONS) -> Iterator[CollocationSolution]:
    """The collocations of the regularized minimum time tf + epsilon int sum u^2 of ``problem`` on
    ``grid`` for the decreasing ``epsilons``, the first warm-started from ``guess``, each next one
    from the last, solved as they are taken (a caller that stops early solves no more); the chain
    stops where IPOPT fails.  The regularization makes every control unique, and a small epsilon
    leaves tf within epsilon times the energy of the fastest motions
    (:mod:`r3lib.indirect.regularization`)."""
    for eps in epsilons:
        try:
            guess = solve_collocation(problem.with_(objective="regularized", epsilon=float(eps)), grid, guess=guess)
        except ConvergenceError:
            return
        yield guess
