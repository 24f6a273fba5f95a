"""The minimum-power motion J3 by the indirect method without a guessed structure (eqs. 8, 16, 21-23, 26).

For J2 and J3 at a prescribed tf, lambda_7 = 1 (eq. 23) and H is quadratic and
separable in u:

    H = lambda1^T qd + lambda2^T (a + B u) + sum_i c_i u_i^2,   c_i = 1 (J2), qd_i^2 (J3),

so its minimizer over |u_i| <= u_max (eq. 22) is, joint by joint, the stationary
control -W_i / (2 c_i) of eq. 26 (W = B^T lambda2) clipped to the bound.
Written as

    u_i = -W_i / max(2 c_i, |W_i| / u_max)                                  (*)

the law is continuous and stays finite where qd_i = 0 (for J3): there the
control is bang, u_i = -u_max sign(W_i), as the paper notes after eq. 26 for
t = 0 and t = tf.  Near tf qd3 crosses zero twice, and whether u3 saturates
around a crossing depends on the size of W3 there: a ratio of two small
numbers that no collocation grid resolves.  :func:`shoot_clip_law` therefore
does not read a saturation structure at all: it integrates the canonical
equations (eqs. 13, 21) with (*) in every arc and solves the boundary value
problem x(0) = x0, x(tf) = xf by multiple shooting on fixed nodes, the
unknowns being lambda(0) and the node values.  The junctions (|u_i| reaching
u_max) are where (*) changes branch; CVODES steps over them with its error
control (the right-hand side is continuous there, so the solution and its
sensitivities are continuous too), and :func:`junctions` locates them
afterwards on the converged trajectory.  The adjoints are continuous (no
state constraint is active, checked).

Cross-checks: the method also solves J2 (c_i = 1), where it must agree with
the structured shooting of :mod:`r3lib.energy`; :func:`verify_clip_solution`
checks the minimum principle with dH/du computed from the generic
Hamiltonian of :mod:`r3lib.conditions` (not from (*)), H = const, the
terminal conditions and the state bounds; :func:`recheck_with_scipy`
re-integrates every segment with SciPy's DOP853 (a different integrator on
the same model).
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .collocation import CollocationSolution
from .conditions import NX, NY, arc_functions, clipped_stationary_control, hamiltonian_free_expr, quadratic_coefficients
from .energy import INTEGRAL_OBJECTIVES, DenseOutput, Layout, ShootingOptions, _BVP, _newton, _state_bound_checks
from .errors import ConvergenceError, StructureError
from .problem import Problem

CLIP_LAW = ("clip", "clip", "clip")
"""The law label of every arc of the clip-law BVP (for diagnostics)."""


# --------------------------------------------------------------------------
# The canonical equations with the clipped control law
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class ClipLawFunctions:
    """CasADi functions of y = (x[6], lambda[6], int sum u^2, int sum (qd u)^2) and the
    homotopy weight a (the objective (1 - a) J2 + a J3; a = 1 is J3, a = 0 is J2).

    ``rhs(y, a)`` (eqs. 13, 14, 21 with u from (*)), ``controls(y, a) -> u``,
    ``hamiltonian(y, a) -> H`` (eq. 16, lambda_7 = 1), ``dhdu(y, a) -> dH/du`` at u,
    ``margin(y, a) -> |W_i| - 2 c_i u_max`` (positive where joint i is saturated).
    """

    rhs: ca.Function
    controls: ca.Function
    hamiltonian: ca.Function
    dhdu: ca.Function
    margin: ca.Function


def objective_weight(problem: Problem) -> float:
    """The homotopy weight a of a problem's own objective: 0 for J2, 1 for J3."""
    if problem.objective not in INTEGRAL_OBJECTIVES:
        raise ValueError(f"the clip law is for the energy and power objectives, not {problem.objective!r}")
    return 1.0 if problem.objective == "power" else 0.0


def homotopy_hamiltonian(problem: Problem, x, u, lam, a):
    """H of eq. 16 for the objective (1 - a) J2 + a J3 (lambda_7 = 1, eq. 23), from the generic H^free."""
    h_energy = hamiltonian_free_expr(problem.with_(objective="energy"), x, u, lam)
    h_power = hamiltonian_free_expr(problem.with_(objective="power"), x, u, lam)
    return (1 - a) * h_energy + a * h_power


@functools.lru_cache(maxsize=None)
def clip_law_functions(problem: Problem) -> ClipLawFunctions:
    """The functions of the clip-law BVP for the energy or power problem (cached per problem)."""
    objective_weight(problem)
    y, a = ca.SX.sym("y", NY), ca.SX.sym("a")
    x, lam = y[:NX], y[NX : 2 * NX]
    us = ca.SX.sym("us", 3)
    h_fixed_u = homotopy_hamiltonian(problem, x, us, lam, a)
    w, c = quadratic_coefficients(h_fixed_u, us)
    u = clipped_stationary_control(w, c, problem.umax)
    xdot = ca.jacobian(h_fixed_u, lam).T  # f(x, u) = dH/dlambda
    lamdot = -ca.gradient(h_fixed_u, x)  # eq. 21 with u held fixed (envelope theorem)
    quad = ca.vertcat(ca.sumsqr(us), ca.sumsqr(x[3:6] * us))
    at_u = lambda e: ca.substitute(e, us, u)  # noqa: E731
    args = [y, a]
    return ClipLawFunctions(
        rhs=ca.Function("rhs_clip", args, [at_u(ca.vertcat(xdot, lamdot, quad))], ["y", "a"], ["ydot"]),
        controls=ca.Function("u_clip", args, [u], ["y", "a"], ["u"]),
        hamiltonian=ca.Function("H_clip", args, [at_u(h_fixed_u)], ["y", "a"], ["H"]),
        dhdu=ca.Function("Hu_clip", args, [at_u(ca.gradient(h_fixed_u, us))], ["y", "a"], ["Hu"]),
        margin=ca.Function("margin", args, [ca.fabs(w) - 2 * c * problem.umax], ["y", "a"], ["margin"]),
    )


def _integrator(problem: Problem, opts: ShootingOptions, grid=None) -> ca.Function:
    """CVODES on s in [0, 1]; parameters p = (segment length, homotopy weight a); outputs at ``grid``."""
    y = ca.MX.sym("y", NY)
    p = ca.MX.sym("p", 2)
    dae = {"x": y, "p": p, "ode": p[0] * clip_law_functions(problem).rhs(y, p[1])}
    grid = [1.0] if grid is None else list(grid)
    return ca.integrator("clip_arc", "cvodes", dae, 0.0, grid, opts.cvodes)


# --------------------------------------------------------------------------
# Multiple shooting on fixed nodes
# --------------------------------------------------------------------------


def node_times(tf: float, nodes: int, fine_from: float | None = None, fine_nodes: int = 0) -> np.ndarray:
    """Shooting nodes 0 = t_0 < ... < t_S = tf: ``nodes`` equidistant segments on
    [0, fine_from] and ``fine_nodes`` on [fine_from, tf] (all equidistant when fine_from is None)."""
    if nodes < 1 or fine_nodes < 0:
        raise ValueError(f"nodes = {nodes} must be at least 1 and fine_nodes = {fine_nodes} non-negative")
    if fine_from is None or fine_nodes == 0:
        return np.linspace(0.0, tf, nodes + 1)
    if not 0 < fine_from < tf:
        raise ValueError(f"fine_from = {fine_from} must lie in (0, tf = {tf})")
    return np.concatenate([np.linspace(0.0, fine_from, nodes + 1), np.linspace(fine_from, tf, fine_nodes + 1)[1:]])


@functools.lru_cache(maxsize=16)
def _clip_residual(problem: Problem, nodes: tuple, opts: ShootingOptions) -> tuple[ca.Function, ca.Function, ca.Function]:
    """R(z, a), its Jacobian in z and the segment start/end values, for the shooting nodes ``nodes``.

    Residuals: continuity of (x, lambda) at the interior nodes and x(tf) = xf (square system).
    """
    lengths = np.diff(nodes)
    s_count = len(lengths)
    z = ca.MX.sym("z", Layout((CLIP_LAW,), (s_count,), ()).n_unknowns)
    a = ca.MX.sym("a")
    arc = _integrator(problem, opts)
    starts = [ca.vertcat(ca.DM(problem.x0[:NX]), z[:NX], ca.DM.zeros(2))]
    for s in range(1, s_count):
        off = NX + 2 * NX * (s - 1)
        starts.append(ca.vertcat(z[off : off + 2 * NX], ca.DM.zeros(2)))
    ends = [arc(x0=y0, p=ca.vertcat(h, a))["xf"] for y0, h in zip(starts, lengths)]
    res = [ends[s][: 2 * NX] - starts[s + 1][: 2 * NX] for s in range(s_count - 1)]
    res.append(ends[-1][:NX] - ca.DM(problem.xf[:NX]))
    r = ca.vertcat(*res)
    return (
        ca.Function("R", [z, a], [r]),
        ca.Function("J", [z, a], [ca.jacobian(r, z)]),
        ca.Function("segments", [z, a], [ca.horzcat(*starts), ca.DM(lengths), ca.horzcat(*ends)]),
    )


def _build_clip_bvp(problem: Problem, nodes: np.ndarray, opts: ShootingOptions, weight: float) -> _BVP:
    """The BVP of the objective (1 - weight) J2 + weight J3 on the given nodes (the residual
    functions are built once per node set and shared by all weights)."""
    funs = _clip_residual(problem, tuple(float(v) for v in nodes), opts)
    z = ca.MX.sym("z", funs[0].size1_in(0))
    wrapped = [ca.Function(f.name(), [z], f.call([z, ca.DM(weight)])) for f in funs]
    return _BVP(problem, Layout((CLIP_LAW,), (len(nodes) - 1,), ()), *wrapped)


def initial_unknowns(problem: Problem, guess, nodes: np.ndarray) -> np.ndarray:
    """lambda(0) and (x, lambda) at the interior nodes: a clip-law solution's own unknowns if
    it has the same nodes, else interpolated (a collocation solution's adjoint estimates)."""
    if isinstance(guess, ClipShootingSolution) and np.array_equal(guess.nodes, nodes):
        return guess.z.copy()
    if abs(guess.tf - problem.tf) > 1e-12:
        raise ValueError(f"the guess has tf = {guess.tf}, the problem tf = {problem.tf}")
    t = np.asarray(nodes)[1:-1]
    lam = np.column_stack([np.interp(t, guess.t, guess.costate[:, j]) for j in range(NX)])
    x = guess.state(t)[:, :NX] if len(t) else np.zeros((0, NX))
    return np.concatenate([guess.costate[0, :NX], np.column_stack([x, lam]).ravel()])


@dataclass(frozen=True)
class ClipShootingSolution(DenseOutput):
    """A converged clip-law multiple shooting solution of J2 or J3.

    ``t`` (K,), ``y`` (K, 14) = (x, lambda, int sum u^2, int sum (qd u)^2) on a
    dense grid (segment ends duplicated), ``u`` (K, 3), ``z`` the BVP unknowns,
    ``integrals`` {'energy', 'power'}, ``junctions`` (see :func:`junctions`),
    ``verification`` (see :func:`verify_clip_solution`).
    """

    problem: Problem
    options: ShootingOptions
    weight: float
    nodes: np.ndarray
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    z: np.ndarray
    integrals: dict
    newton_iterations: int
    residual_history: list
    seconds: float
    junctions: list = field(default_factory=list)
    verification: dict = field(default_factory=dict)

    @property
    def x(self) -> np.ndarray:
        return self.y[:, :NX]

    @property
    def costate(self) -> np.ndarray:
        return self.y[:, NX : 2 * NX]


    def node_values(self) -> np.ndarray:
        """(x, lambda) at the nodes t_0 .. t_{S-1} (rows), from the unknowns z."""
        first = np.concatenate([self.problem.x0[:NX], self.z[:NX]])
        return np.vstack([first, self.z[NX:].reshape(-1, 2 * NX)])



def _dense_clip(problem: Problem, nodes: np.ndarray, z: np.ndarray, opts: ShootingOptions, points: int,
                weight: float):
    """Times and y on ``points`` per segment (quadratures accumulated over the segments)."""
    grid = np.linspace(0.0, 1.0, points)
    dense = _integrator(problem, opts, grid[1:])
    first = np.concatenate([problem.x0[:NX], z[:NX]])
    starts = [first] + list(z[NX:].reshape(-1, 2 * NX))
    ts, ys, quad = [], [], np.zeros(2)
    for a, b, y0 in zip(nodes[:-1], nodes[1:], starts):
        y0 = np.concatenate([y0, [0.0, 0.0]])
        y = np.column_stack([y0, np.array(dense(x0=y0, p=[b - a, weight])["xf"])]).T
        y[:, 2 * NX :] += quad
        quad = y[-1, 2 * NX :].copy()
        ts.append(a + (b - a) * grid)
        ys.append(y)
    return np.concatenate(ts), np.vstack(ys)


def shoot_clip_law(
    problem: Problem,
    guess,
    options: ShootingOptions | None = None,
    nodes: np.ndarray | None = None,
    weight: float | None = None,
    dense_points: int = 60,
) -> ClipShootingSolution:
    """Solve the necessary conditions of J2 or J3 with the clip law (*) by multiple shooting.

    ``guess`` (a collocation solution or a clip-law solution with the same tf) gives
    lambda(0) and the node values; ``nodes`` are the shooting nodes (default:
    ``options.nodes`` equidistant segments, see :func:`node_times`); ``weight`` is
    the homotopy weight a of the objective (1 - a) J2 + a J3 (default: the
    problem's own objective, see :func:`objective_weight`).  Damped Newton
    with the CVODES sensitivities (:func:`r3lib.energy._newton`).  Raises
    ConvergenceError if Newton fails and StructureError if the converged
    solution violates the minimum principle, a state bound or x(tf) = xf.
    """
    if not isinstance(problem, Problem) or problem.objective not in INTEGRAL_OBJECTIVES:
        raise ValueError("shoot_clip_law needs an energy or power Problem")
    opts = options or ShootingOptions(nodes=20)
    nodes = _check_nodes(problem, node_times(problem.tf, opts.nodes) if nodes is None else nodes)
    weight = objective_weight(problem) if weight is None else float(weight)
    if dense_points < 2 or not 0.0 <= weight <= 1.0:
        raise ValueError(f"dense_points = {dense_points} must be at least 2 and weight = {weight} in [0, 1]")
    t_start = time.perf_counter()
    bvp = _build_clip_bvp(problem, nodes, opts, weight)
    z, history = _newton(bvp, initial_unknowns(problem, guess, nodes), opts)
    seconds = time.perf_counter() - t_start
    t, y = _dense_clip(problem, nodes, z, opts, dense_points, weight)
    u = _map(clip_law_functions(problem).controls, y, weight)
    checks = clip_checks(problem, y, weight)
    verify_clip_solution(checks)
    sol = ClipShootingSolution(
        problem, opts, weight, nodes, t, y, u, z,
        {"energy": float(y[-1, 2 * NX]), "power": float(y[-1, 2 * NX + 1])},
        len(history) - 1, history, seconds, verification=checks,
    )
    return _with_junctions(sol)


def _check_nodes(problem: Problem, nodes) -> np.ndarray:
    """Nodes must increase strictly from 0 to tf."""
    nodes = np.asarray(nodes, dtype=float)
    if nodes.ndim != 1 or len(nodes) < 2 or nodes[0] != 0.0 or abs(nodes[-1] - problem.tf) > 1e-14:
        raise ValueError(f"shooting nodes must run from 0 to tf = {problem.tf}")
    if np.any(np.diff(nodes) <= 0):
        raise ValueError("shooting nodes must increase strictly")
    return nodes


def _with_junctions(sol: ClipShootingSolution) -> ClipShootingSolution:
    """The solution with its located junctions."""
    return replace(sol, junctions=junctions(sol))


# --------------------------------------------------------------------------
# Verification
# --------------------------------------------------------------------------


def _map(fun: ca.Function, y: np.ndarray, weight: float) -> np.ndarray:
    """A clip-law function evaluated on the rows of y, as rows."""
    out = np.array(fun.map(len(y))(y.T, weight)).T
    return out.ravel() if out.shape[1] == 1 else out


def clip_checks(problem: Problem, y: np.ndarray, weight: float) -> dict:
    """Minimum-principle and boundary checks along a dense trajectory (eqs. 5, 10, 11, 22).

    dH/du_i is the gradient of the generic H (eq. 16) at the law's u: it must
    vanish where |u_i| < u_max and satisfy side * dH/du_i <= 0 where
    u_i = side * u_max (the bound is the minimizer of the convex H).
    """
    funs = clip_law_functions(problem)
    u, hu, h = (_map(f, y, weight) for f in (funs.controls, funs.dhdu, funs.hamiltonian))
    saturated = np.abs(u) >= problem.umax * (1 - 1e-12)
    interior = np.abs(u) < problem.umax * (1 - 1e-6)
    checks = {
        "hamiltonian": float(h[0]),
        "hamiltonian_max_deviation": float(np.abs(h - h[0]).max()),
        "stationarity_max": float(np.abs(hu[interior]).max()) if interior.any() else 0.0,
        "saturated_sign_violation": float(np.max(np.sign(u[saturated]) * hu[saturated], initial=0.0)),
        "stationary_bound_violation": float(np.max(np.abs(u) - problem.umax, initial=0.0)),
        "terminal_residual": float(np.abs(y[-1, :NX] - problem.xf[:NX]).max()),
        "initial_residual": float(np.abs(y[0, :NX] - problem.x0[:NX]).max()),
    }
    checks.update(_state_bound_checks(problem, y[:, :NX]))
    return checks


def verify_clip_solution(checks: dict, tol: float = 1e-7) -> None:
    """Raise StructureError if a converged clip-law solution is not an extremal (see :func:`clip_checks`)."""
    problems = []
    for key in ("stationarity_max", "saturated_sign_violation", "stationary_bound_violation",
                "terminal_residual", "initial_residual"):
        if checks[key] > tol:
            problems.append(f"{key} = {checks[key]:.2e}")
    for key in ("velocity_bound_ratio", "angle_bound_ratio"):
        if checks.get(key, 0.0) >= 1.0:
            problems.append(f"{key} = {checks[key]:.6f}: a state constraint is active (not handled here)")
    if problems:
        raise StructureError("the clip-law solution violates the necessary conditions: " + "; ".join(problems))


# --------------------------------------------------------------------------
# Junctions: where |u_i| reaches u_max
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Junction:
    """u_joint enters ('entry') or leaves ('exit') the bound side * u_max at time t (joint 0-based)."""

    t: float
    joint: int
    side: int
    kind: str


def _state_at(sol: ClipShootingSolution, t: float) -> np.ndarray:
    """y(t) integrated by CVODES from the node before t (not interpolated)."""
    nodes = sol.nodes
    s = min(int(np.searchsorted(nodes, t, side="right")) - 1, len(nodes) - 2)
    y0 = np.concatenate([sol.node_values()[s], [0.0, 0.0]])
    if t == nodes[s]:
        return y0
    return np.array(_integrator(sol.problem, sol.options)(x0=y0, p=[t - nodes[s], sol.weight])["xf"]).ravel()


def junctions(sol: ClipShootingSolution) -> list[Junction]:
    """All sign changes of the margin |W_i| - 2 c_i u_max on the dense output, each
    located to ~1e-13 s by Brent's method on the re-integrated trajectory."""
    funs = clip_law_functions(sol.problem)
    margin = _map(funs.margin, sol.y, sol.weight)
    out = []
    for j in range(3):
        for k in np.flatnonzero(np.diff(np.sign(margin[:, j])) != 0):
            a, b = sol.t[k], sol.t[k + 1]
            if b <= a:
                continue
            g = lambda s, j=j: float(funs.margin(_state_at(sol, s), sol.weight)[j])  # noqa: E731
            ts = brentq(g, a, b, xtol=1e-14) if g(a) * g(b) < 0 else (a if g(a) == 0 else b)
            entering = margin[k + 1, j] > margin[k, j]
            side = int(np.sign(sol.u[k + 1 if entering else k, j]))
            out.append(Junction(float(ts), j, side, "entry" if entering else "exit"))
    return sorted(out, key=lambda e: e.t)


def saturated_arcs(sol: ClipShootingSolution) -> list[dict]:
    """The saturated arcs (joint 1-3, side, start, end, length) between the located junctions."""
    arcs = []
    for j in range(3):
        events = [e for e in sol.junctions if e.joint == j]
        start = 0.0 if abs(sol.u[0, j]) >= sol.problem.umax * (1 - 1e-12) else None
        side = int(np.sign(sol.u[0, j]))
        for e in events:
            if e.kind == "entry":
                start, side = e.t, e.side
            elif start is not None:
                arcs.append({"joint": j + 1, "side": side, "start": start, "end": e.t, "length": e.t - start})
                start = None
        if start is not None:
            arcs.append({"joint": j + 1, "side": side, "start": start, "end": sol.tf, "length": sol.tf - start})
    return sorted(arcs, key=lambda a: a["start"])


def recheck_with_scipy(sol: ClipShootingSolution, rtol: float = 1e-12) -> dict:
    """Re-integrate every segment from its node values with SciPy's DOP853 and report the largest
    continuity defect, |x(tf) - xf| and J2, J3 (an independent integrator on the same model)."""
    funs = clip_law_functions(sol.problem)
    nodes = sol.nodes
    starts = sol.node_values()
    rhs = lambda _t, y: np.array(funs.rhs(y, sol.weight)).ravel()  # noqa: E731
    defect, quad, end = 0.0, np.zeros(2), None
    for s, (a, b) in enumerate(zip(nodes[:-1], nodes[1:])):
        y0 = np.concatenate([starts[s], [0.0, 0.0]])
        end = solve_ivp(rhs, (a, b), y0, method="DOP853", rtol=rtol, atol=1e-13).y[:, -1]
        quad += end[2 * NX :]
        if s + 1 < len(starts):
            defect = max(defect, float(np.abs(end[: 2 * NX] - starts[s + 1]).max()))
    return {
        "continuity_defect": defect,
        "terminal_error": float(np.abs(end[:NX] - sol.problem.xf[:NX]).max()),
        "energy": float(quad[0]),
        "power": float(quad[1]),
    }


# --------------------------------------------------------------------------
# Homotopy from J2 to J3
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class HomotopyStep:
    """One converged point of the homotopy: weight a, J2, J3, Newton iterations."""

    weight: float
    energy: float
    power: float
    iterations: int


def homotopy(
    problem: Problem,
    guess,
    target: float = 1.0,
    options: ShootingOptions | None = None,
    nodes: np.ndarray | None = None,
    factor: float = 0.5,
    max_failures: int = 6,
) -> tuple[ClipShootingSolution, list[HomotopyStep]]:
    """Continue the clip-law solution from J2 (a = 0) towards (1 - a) J2 + a J3 with a = ``target``.

    The distance 1 - a is multiplied by ``factor`` each step (0.5: halved), starting
    from a = 0 (J2, whose structure-free BVP converges from collocation); a
    failed step is retried at half the distance.  Returns the last converged
    solution and the path.  Raises ConvergenceError (from the last attempt)
    after ``max_failures`` failed retries in a row.
    """
    if problem.objective != "power" or not 0.0 <= target <= 1.0 or not 0.0 < factor < 1.0:
        raise ValueError("homotopy needs a power Problem, target in [0, 1] and factor in (0, 1)")
    sol = shoot_clip_law(problem, guess, options, nodes, weight=0.0)
    path = [HomotopyStep(0.0, sol.integrals["energy"], sol.integrals["power"], sol.newton_iterations)]
    gap, failures = 1.0, 0
    while sol.weight < target:
        trial = min(target, 1.0 - gap * factor)
        try:
            new = shoot_clip_law(problem, sol, sol.options, sol.nodes, weight=trial)
        except (ConvergenceError, StructureError):
            failures += 1
            if failures > max_failures:
                raise
            factor = (1.0 + factor) / 2  # a smaller step in a
            continue
        sol, gap, failures = new, 1.0 - trial, 0
        path.append(HomotopyStep(trial, sol.integrals["energy"], sol.integrals["power"], sol.newton_iterations))
    return sol, path


# --------------------------------------------------------------------------
# What the collocation says: grid convergence and the zero crossings of qd_i
# --------------------------------------------------------------------------


def observed_orders(values) -> list[float]:
    """Observed orders log2(|J_{k-1} - J_k| / |J_k - J_{k+1}|) of values on grids whose
    interval count doubles from one to the next."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or len(v) < 3:
        raise ValueError("need at least three values on successively doubled grids")
    d = np.abs(np.diff(v))
    return [float(np.log2(d[k] / d[k + 1])) for k in range(len(d) - 1)]


def richardson(values, order: float) -> float:
    """Richardson extrapolation of the last two values of a doubled-grid sequence with the given order."""
    v = np.asarray(values, dtype=float)
    if len(v) < 2 or not order > 0:
        raise ValueError("need two values and a positive order")
    return float(v[-1] + (v[-1] - v[-2]) / (2.0**order - 1.0))


def velocity_zero_crossings(sol: CollocationSolution, margin: int = 2) -> list[dict]:
    """Interior sign changes of qd_i in a collocation solution of J3, with W_i (eq. 24 with D)
    and u_i at the neighbouring grid points: where W_i does not vanish with qd_i, the
    minimum principle puts u_i on its bound (|W_i| > 2 qd_i^2 u_max); where both vanish the
    stationary control -W_i / (2 qd_i^2) is a ratio of two small numbers."""
    w = sol.switching_functions()
    out = []
    for j in range(3):
        qd = sol.x[:, 3 + j]
        for k in np.flatnonzero(np.sign(qd[1:-2]) * np.sign(qd[2:-1]) < 0) + 1:
            near = slice(max(k - margin, 0), k + margin + 2)
            out.append({
                "joint": j + 1,
                "t": float(sol.t[k] - qd[k] * (sol.t[k + 1] - sol.t[k]) / (qd[k + 1] - qd[k])),
                "max |W|": float(np.abs(w[near, j]).max()),
                "max |u|": float(np.abs(sol.u[near, j]).max()),
                "W changes sign": bool(np.any(np.diff(np.sign(w[near, j])) != 0)),
            })
    return sorted(out, key=lambda r: r["t"])



def _law_at(sol: CollocationSolution, t: float, joint: int, window: float) -> tuple[str, str, str]:
    """The control law at t read off the collocation (bang+- where |u_i| is at u_max, else stationary);
    refuses a ``joint`` that reaches its bound within ``window`` of t."""
    bound = sol.problem.umax * (1 - 1e-3)
    if np.any(np.abs(sol.u[np.abs(sol.t - t) <= window, joint]) >= bound):
        raise ValueError(f"u_{joint + 1} reaches its bound within {window} s of t = {t}: qd_{joint + 1} crosses "
                         "zero on a saturated arc there, where the control law is not singular")
    u = sol.control(np.array([t]))[0]
    saturated = np.abs(u) >= bound
    return tuple(("bang+" if u[i] > 0 else "bang-") if saturated[i] else "stationary" for i in range(3))


def singular_point_exponents(sol: CollocationSolution, t_c: float, joint: int,
                             offsets=(2.5e-4, 5e-4, 1e-3, 2e-3)) -> list[dict]:
    """Frobenius exponents of the J3 canonical equations at a zero t_c of qd_j crossed on a stationary arc.

    With u_j = -W_j / (2 qd_j^2) (eq. 26) the Jacobian A = dF/dy of the canonical
    equations (eqs. 13, 21) grows like R / (t - t_c) near t_c.  The eigenvalues k of
    the residue R are the exponents of the local solutions |t - t_c|^k of the
    linearized equations: a pair +-k for this Hamiltonian system, the others zero.
    (t - t_c) A(y(t)) on the collocation solution at t = t_c +- offset estimates R; returns,
    for each offset and side, the two eigenvalues of largest modulus and the largest
    modulus of the other ten.
    """
    if sol.problem.objective != "power" or joint not in (0, 1, 2):
        raise ValueError("singular_point_exponents needs a J3 collocation solution and joint 0-2")
    fun = arc_functions(sol.problem, _law_at(sol, t_c, joint, max(offsets))).rhs
    y = ca.SX.sym("y", NY)
    jac = ca.Function("A", [y], [ca.jacobian(fun(y)[: 2 * NX], y[: 2 * NX])])
    out = []
    for offset in offsets:
        for side in (-1, 1):
            t = t_c + side * offset
            lam = [np.interp(t, sol.t, sol.costate[:, i]) for i in range(NX)]
            y_t = np.concatenate([sol.state(np.array([t]))[0, :NX], lam, [0.0, 0.0]])
            ev = np.linalg.eigvals((t - t_c) * np.array(jac(y_t)))
            ev = ev[np.argsort(-np.abs(ev))]
            out.append({"offset": offset, "side": side, "exponents": tuple(sorted(float(v.real) for v in ev[:2])),
                        "rest": float(np.abs(ev[2:]).max())})
    return out
