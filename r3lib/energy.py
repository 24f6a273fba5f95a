"""The indirect method for the integral objectives J2 and J3 (paper eqs. 7, 8, 16, 22, 26).

For J2 (energy) and J3 (power) at a prescribed tf, lambda_7 = 1 (eq. 23) and
H is strictly convex in each u_i where it is quadratic:

    H = lambda1^T qd + lambda2^T (a + B u) + sum_i c_i u_i^2,
    c_i = 1 (J2)  or  c_i = qd_i^2 (J3),

so the minimum principle (eq. 22) gives, joint by joint, the stationary
control u_i = -W_i / (2 c_i) of eq. 26 (W = B^T lambda2, B = M^-1 D) clipped
to |u_i| <= u_max.  A joint therefore switches between *stationary* and
*saturated* arcs where the stationary control reaches the bound, i.e. where
dH/du_i evaluated at u_i = +-u_max vanishes:

    W_i +- 2 c_i u_max = 0.

This is the junction condition used here (the W~ of :mod:`r3lib.conditions`
evaluated with the saturated side's law); for J3 it avoids the ratio
-W_i / (2 qd_i^2) of two small numbers near qd_i = 0.  The controls are
continuous, so are the adjoints: no jumps, no multipliers.

:func:`read_saturation_structure` reads the saturated arcs off a collocation
solution; :func:`shoot` solves the multipoint boundary value problem
(x(0) = x0, x(tf) = xf, the junction conditions, continuity at the nodes) by
multiple shooting with CasADi's CVODES and a damped Newton method.  Arcs on
which a velocity or angle bound is active are not handled here: the reader
refuses them with a :class:`~r3lib.errors.StructureError` (they need the
boundary controls of the minimum-time BVP).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .collocation import CollocationSolution
from .conditions import NX, NY, arc_functions
from .errors import ConvergenceError, StructureError
from .problem import Problem
from .structure import _runs  # maximal runs of True in a boolean array (shared with the structure reader)

INTEGRAL_OBJECTIVES = ("energy", "power")
"""The objectives this module solves (eqs. 7 and 8)."""

SATURATION_RTOL = 1e-6
"""A collocation control counts as saturated when |u_i| >= u_max (1 - SATURATION_RTOL)."""

STATE_BOUND_MARGIN = 1e-4
"""Relative margin below a velocity or angle bound that counts as 'active' in the collocation."""


# --------------------------------------------------------------------------
# Structure: saturated control arcs
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class SaturatedArc:
    """u_joint = side * u_max on [start, end] (joint 0-based, side +1 or -1)."""

    joint: int
    side: int
    start: float
    end: float


@dataclass(frozen=True)
class SaturationStructure:
    """The saturated arcs of a minimum-energy or minimum-power motion on [0, tf]."""

    tf: float
    arcs: tuple[SaturatedArc, ...]

    def events(self) -> list[tuple[float, int, int, str]]:
        """Interior junctions (time, joint, side, 'entry'|'exit'), sorted by time."""
        out = []
        for arc in self.arcs:
            if arc.start > 0.0:
                out.append((arc.start, arc.joint, arc.side, "entry"))
            if arc.end < self.tf:
                out.append((arc.end, arc.joint, arc.side, "exit"))
        return sorted(out)

    def laws(self, times=None) -> list[tuple[str, str, str]]:
        """The control law of each arc between consecutive junctions (for given junction times)."""
        events = self.events()
        times = [e[0] for e in events] if times is None else list(times)
        bounds = [0.0] + times + [self.tf]
        laws = []
        for k in range(len(bounds) - 1):
            law = ["stationary"] * 3
            mid = (bounds[k] + bounds[k + 1]) / 2
            for arc, a, b in self._arc_times(times):
                if a <= mid <= b:
                    law[arc.joint] = "bang+" if arc.side > 0 else "bang-"
            laws.append(tuple(law))
        return laws

    def _arc_times(self, times):
        """Each arc with its start and end moved to the given junction times."""
        index = {(e[1], e[2], e[3], e[0]): i for i, e in enumerate(self.events())}
        for arc in self.arcs:
            a = 0.0 if arc.start <= 0.0 else times[index[(arc.joint, arc.side, "entry", arc.start)]]
            b = self.tf if arc.end >= self.tf else times[index[(arc.joint, arc.side, "exit", arc.end)]]
            yield arc, a, b

    def describe(self) -> list[dict]:
        """The arcs as dicts (kind, joint 1-3, side, start, end), as in the CLI's JSON."""
        return [
            {"kind": "control-bound", "joint": a.joint + 1, "side": a.side, "start": a.start, "end": a.end}
            for a in self.arcs
        ]


def _check_state_bounds_inactive(sol: CollocationSolution) -> None:
    """Refuse solutions with an active velocity or angle bound (they need state-constrained arcs)."""
    p = sol.problem
    for name, bound, values in (("velocity", p.qd_max, sol.x[:, 3:6]), ("angle", p.q_max, sol.x[:, :3])):
        if bound is None:
            continue
        ratio = np.abs(values) / bound
        if np.any(ratio >= 1 - STATE_BOUND_MARGIN):
            k, j = np.unravel_index(np.argmax(ratio), ratio.shape)
            raise StructureError(
                f"the {name} bound of joint {j + 1} is active at t = {sol.t[k]:.4g} s in the collocation solution: "
                "state-constrained arcs are not handled by r3lib.energy (they need boundary controls)"
            )


def read_saturation_structure(sol: CollocationSolution, rtol: float = SATURATION_RTOL) -> SaturationStructure:
    """Saturated control arcs read off a collocation solution of J2 or J3.

    A run of grid points with |u_i| >= u_max (1 - rtol) is a saturated arc;
    an interior junction is estimated halfway between the last grid point on
    one side and the first on the other.  Two runs of opposite sign with no
    grid point between them get a short stationary arc in the gap (the
    control passes through the interior, since H is convex in u_i).
    """
    p = sol.problem
    if p.objective not in INTEGRAL_OBJECTIVES:
        raise ValueError(f"saturation structures are for the energy and power objectives, not {p.objective!r}")
    if not 0 < rtol < 1:
        raise ValueError(f"rtol = {rtol!r} must lie in (0, 1)")
    _check_state_bounds_inactive(sol)
    t, arcs = sol.t, []
    for j in range(3):
        for side in (1, -1):
            for i0, i1 in _runs(side * sol.u[:, j] >= p.umax * (1 - rtol)):
                start = 0.0 if i0 == 0 else _junction_estimate(t, i0 - 1, i0, side, sol.u[:, j])
                end = sol.tf if i1 == len(t) - 1 else _junction_estimate(t, i1, i1 + 1, side, sol.u[:, j])
                arcs.append(SaturatedArc(j, side, float(start), float(end)))
    return SaturationStructure(sol.tf, tuple(sorted(arcs, key=lambda a: (a.start, a.joint))))


def _junction_estimate(t: np.ndarray, k0: int, k1: int, side: int, u: np.ndarray) -> float:
    """Junction between grid points k0 and k1: the middle, or a third of the way
    towards the other run when the neighbour is saturated with the opposite sign."""
    h = t[k1] - t[k0]
    opposite = np.sign(u[k0]) != np.sign(u[k1]) and min(abs(u[k0]), abs(u[k1])) > 0.99 * max(abs(u[k0]), abs(u[k1]))
    if not opposite:
        return t[k0] + h / 2
    # the saturated arc with ``side`` keeps the third nearest to it
    saturated_first = side * u[k0] > 0
    return t[k0] + h / 3 if saturated_first else t[k0] + 2 * h / 3


# --------------------------------------------------------------------------
# Multiple shooting
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class ShootingOptions:
    """Settings of :func:`shoot`: nodes per unit of tf share, integrator and Newton tolerances."""

    nodes: int = 12
    rtol: float = 1e-12
    atol: float = 1e-12
    tol: float = 1e-10
    max_iter: int = 40

    def __post_init__(self) -> None:
        if self.nodes < 1 or self.max_iter < 1:
            raise ValueError(f"nodes = {self.nodes} and max_iter = {self.max_iter} must be at least 1")
        if not all(v > 0 for v in (self.rtol, self.atol, self.tol)):
            raise ValueError("tolerances must be positive")

    @property
    def cvodes(self) -> dict:
        """CVODES options: the tolerances, and room for the many steps where a J3 control varies fast."""
        return {"reltol": self.rtol, "abstol": self.atol, "max_num_steps": 200000, "disable_internal_warnings": True}


@dataclass(frozen=True)
class Layout:
    """Segments of the BVP: arc index, law and node count per arc."""

    laws: tuple[tuple[str, str, str], ...]
    segments_per_arc: tuple[int, ...]
    events: tuple[tuple[float, int, int, str], ...]

    @property
    def n_segments(self) -> int:
        return sum(self.segments_per_arc)

    @property
    def n_unknowns(self) -> int:
        return NX + len(self.events) + 2 * NX * (self.n_segments - 1)


def _layout(structure: SaturationStructure, nodes: int) -> Layout:
    events = structure.events()
    bounds = [0.0] + [e[0] for e in events] + [structure.tf]
    per_arc = tuple(max(1, int(round(nodes * (b - a) / structure.tf))) for a, b in zip(bounds[:-1], bounds[1:]))
    return Layout(tuple(structure.laws()), per_arc, tuple(events))


def _integrator(problem: Problem, law, opts: ShootingOptions, grid=None) -> ca.Function:
    """CVODES on normalized time s in [0, 1] with the segment length as parameter."""
    fun = arc_functions(problem, law)
    y = ca.MX.sym("y", NY)
    dt = ca.MX.sym("dt")
    dae = {"x": y, "p": dt, "ode": dt * fun.rhs(y)}
    grid = [1.0] if grid is None else list(grid)
    return ca.integrator("arc", "cvodes", dae, 0.0, grid, opts.cvodes)


@dataclass
class _BVP:
    """The residual function of the multipoint BVP and how to read its unknowns."""

    problem: Problem
    layout: Layout
    residual: ca.Function
    jacobian: ca.Function
    segments: ca.Function  # z -> (start values (NY, S), lengths (S,), end values (NY, S))


def _switch_function(problem: Problem, law_before, law_after, joint: int, y) -> ca.MX:
    """dH/du_joint on the saturated side of a junction (must vanish there)."""
    bang_side = law_after if law_after[joint].startswith("bang") else law_before
    return arc_functions(problem, bang_side).switching(y)[1][joint]


def _segment_schedule(layout: Layout, z: ca.MX, tf: float):
    """Start time and length of every segment, as expressions of the junction times in z."""
    times = [z[NX + k] for k in range(len(layout.events))]
    bounds = [0.0] + times + [tf]
    lengths, arc_of = [], []
    for k, m in enumerate(layout.segments_per_arc):
        for _ in range(m):
            lengths.append((bounds[k + 1] - bounds[k]) / m)
            arc_of.append(k)
    return lengths, arc_of


def _build_bvp(problem: Problem, layout: Layout, opts: ShootingOptions) -> _BVP:
    """Residuals: continuity at the nodes, junction conditions, x(tf) = xf (square system)."""
    z = ca.MX.sym("z", layout.n_unknowns)
    lengths, arc_of = _segment_schedule(layout, z, problem.tf)
    integrators = {law: _integrator(problem, law, opts) for law in set(layout.laws)}
    node0 = NX + len(layout.events)
    starts = [ca.vertcat(ca.DM(problem.x0[:NX]), z[:NX], ca.DM.zeros(2))]
    for s in range(1, layout.n_segments):
        off = node0 + 2 * NX * (s - 1)
        starts.append(ca.vertcat(z[off : off + 2 * NX], ca.DM.zeros(2)))
    ends = [integrators[layout.laws[arc_of[s]]](x0=starts[s], p=lengths[s])["xf"] for s in range(layout.n_segments)]
    res = []
    for s in range(layout.n_segments - 1):
        res.append(ends[s][: 2 * NX] - starts[s + 1][: 2 * NX])
        if arc_of[s + 1] != arc_of[s]:
            k = arc_of[s]
            joint = layout.events[k][1]
            res.append(_switch_function(problem, layout.laws[k], layout.laws[k + 1], joint, ends[s]))
    res.append(ends[-1][:NX] - ca.DM(problem.xf[:NX]))
    r = ca.vertcat(*res)
    return _BVP(
        problem,
        layout,
        ca.Function("R", [z], [r]),
        ca.Function("J", [z], [ca.jacobian(r, z)]),
        ca.Function("segments", [z], [ca.horzcat(*starts), ca.vertcat(*lengths), ca.horzcat(*ends)]),
    )


def _initial_unknowns(layout: Layout, guess: CollocationSolution) -> np.ndarray:
    """Adjoints at t = 0, junction times and node values from the collocation solution."""
    times = np.array([e[0] for e in layout.events])
    bounds = np.concatenate([[0.0], times, [guess.tf]])
    node_times = []
    for k, m in enumerate(layout.segments_per_arc):
        node_times.extend(bounds[k] + (bounds[k + 1] - bounds[k]) * np.arange(m) / m)
    node_times = np.array(node_times[1:])
    lam = np.column_stack([np.interp(node_times, guess.t, guess.costate[:, j]) for j in range(NX)])
    x = guess.state(node_times)[:, :NX] if len(node_times) else np.zeros((0, NX))
    lam0 = guess.costate[0, :NX]
    return np.concatenate([lam0, times, np.column_stack([x, lam]).ravel()])


def _residual(bvp: _BVP, z: np.ndarray) -> np.ndarray | None:
    """The residual at z, or None where an integration fails (e.g. a stationary
    control -W_i / (2 qd_i^2) blowing up where qd_i crosses zero)."""
    try:
        r = np.array(bvp.residual(z)).ravel()
    except RuntimeError:
        return None
    return r if np.all(np.isfinite(r)) else None


def _newton(bvp: _BVP, z0: np.ndarray, opts: ShootingOptions) -> tuple[np.ndarray, list[float]]:
    """Damped Newton method (halving steps until the residual norm decreases)."""
    z = z0.copy()
    r = _residual(bvp, z)
    if r is None:
        raise ConvergenceError(
            "the initial guess cannot be integrated (the control law blows up on an arc): "
            "the saturation structure is probably incomplete",
            {"laws": bvp.layout.laws},
        )
    history = [float(np.linalg.norm(r))]
    for _ in range(opts.max_iter):
        if history[-1] < opts.tol:
            return z, history
        step = np.linalg.solve(np.array(bvp.jacobian(z)), -r)
        z, r = _damped_step(bvp, z, step, history[-1])
        history.append(float(np.linalg.norm(r)))
    if history[-1] < opts.tol:
        return z, history
    raise ConvergenceError(
        f"multiple shooting did not converge in {opts.max_iter} Newton iterations "
        f"(residual {history[-1]:.3e}, tolerance {opts.tol:.1e})",
        {"residual_history": history, "laws": bvp.layout.laws},
    )


def _damped_step(bvp: _BVP, z: np.ndarray, step: np.ndarray, norm: float):
    alpha = 1.0
    while alpha > 1e-4:
        trial = z + alpha * step
        r = _residual(bvp, trial) if _times_ordered(bvp, trial) else None
        if r is not None and np.linalg.norm(r) < (1 - alpha / 4) * norm:
            return trial, r
        alpha /= 2
    raise ConvergenceError(
        f"damped Newton step failed: no decrease of the residual {norm:.3e} along the Newton direction",
        {"residual": norm, "laws": bvp.layout.laws},
    )


def _times_ordered(bvp: _BVP, z: np.ndarray) -> bool:
    n = len(bvp.layout.events)
    times = np.concatenate([[0.0], z[NX : NX + n], [bvp.problem.tf]])
    return bool(np.all(np.diff(times) > 0))


# --------------------------------------------------------------------------
# The solution and its verification
# --------------------------------------------------------------------------


class DenseOutput:
    """Read-outs shared by the shooting solutions of the integral objectives: tf and
    J = x7(tf) from ``problem`` and ``integrals``, and state(t) and control(t) by
    linear interpolation of the dense output arrays ``t``, ``x``, ``u`` (for plots)."""

    @property
    def tf(self) -> float:
        return float(self.problem.tf)

    @property
    def objective(self) -> float:
        """The optimal value J2 or J3 = x7(tf) (eq. 14)."""
        return float(self.integrals[self.problem.objective])

    def state(self, t) -> np.ndarray:
        """States at times t, linear interpolation of the dense output (for plots)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.column_stack([np.interp(t, self.t, self.x[:, j]) for j in range(NX)])

    def control(self, t) -> np.ndarray:
        """Controls at times t, linear interpolation of the dense output (for plots)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.column_stack([np.interp(t, self.t, self.u[:, j]) for j in range(3)])


@dataclass(frozen=True)
class IntegralShootingSolution(DenseOutput):
    """A converged multiple shooting solution of J2 or J3 (eqs. 13, 14, 21, 22, 26).

    ``t`` (K,), ``x`` (K, 6), ``costate`` (K, 6), ``u`` (K, 3) on a dense
    output grid (segment ends duplicated), ``integrals`` with 'energy' and
    'power' (CVODES quadratures), ``switching_times`` (sorted junctions),
    ``verification`` (see :func:`verify`).
    """

    problem: Problem
    structure: SaturationStructure
    t: np.ndarray
    x: np.ndarray
    costate: np.ndarray
    u: np.ndarray
    laws: tuple
    integrals: dict
    switching_times: np.ndarray
    newton_iterations: int
    residual_history: list
    seconds: float
    nodes: int
    verification: dict = field(default_factory=dict)




def _dense(bvp: _BVP, z: np.ndarray, opts: ShootingOptions, points: int = 25):
    """Dense output of every segment: times, y (with quadratures accumulated) and the arc law."""
    starts, lengths, _ = (np.array(v) for v in bvp.segments(z))
    lengths = lengths.ravel()
    grid = np.linspace(0.0, 1.0, points)
    dense_int = {law: _integrator(bvp.problem, law, opts, grid[1:]) for law in set(bvp.layout.laws)}
    arc_of = np.repeat(np.arange(len(bvp.layout.laws)), bvp.layout.segments_per_arc)
    t0, quad = 0.0, np.zeros(2)
    ts, ys, laws = [], [], []
    for s in range(bvp.layout.n_segments):
        law = bvp.layout.laws[arc_of[s]]
        y = np.array(dense_int[law](x0=starts[:, s], p=lengths[s])["xf"])
        y = np.column_stack([starts[:, s], y]).T
        y[:, 2 * NX :] += quad
        quad = y[-1, 2 * NX :].copy()
        ts.append(t0 + lengths[s] * grid)
        ys.append(y)
        laws.extend([law] * points)
        t0 += lengths[s]
    return np.concatenate(ts), np.vstack(ys), laws


def _controls_and_checks(problem: Problem, ys: np.ndarray, laws) -> tuple[np.ndarray, dict]:
    """Controls along the dense output and the minimum-principle checks (eq. 22)."""
    u = np.zeros((len(ys), 3))
    h = np.zeros(len(ys))
    sign_violation, bound_violation = 0.0, 0.0
    for k, (y, law) in enumerate(zip(ys, laws)):
        fun = arc_functions(problem, law)
        u[k] = np.array(fun.controls(y)[0]).ravel()
        h[k] = float(fun.hamiltonian(y))
        w_tilde = np.array(fun.switching(y)[1]).ravel()
        for j, entry in enumerate(law):
            if entry.startswith("bang"):
                side = 1 if entry.endswith("+") else -1
                sign_violation = max(sign_violation, side * w_tilde[j])  # need side * dH/du <= 0
            else:
                bound_violation = max(bound_violation, abs(u[k, j]) - problem.umax)
    checks = {
        "hamiltonian_max_deviation": float(np.abs(h - h[0]).max()),
        "hamiltonian": float(h[0]),
        "saturated_sign_violation": float(sign_violation),
        "stationary_bound_violation": float(bound_violation),
    }
    return u, checks


def _state_bound_checks(problem: Problem, x: np.ndarray) -> dict:
    out = {}
    if problem.qd_max is not None:
        out["velocity_bound_ratio"] = float((np.abs(x[:, 3:6]) / problem.qd_max).max())
    if problem.q_max is not None:
        out["angle_bound_ratio"] = float((np.abs(x[:, :3]) / problem.q_max).max())
    return out


def verify(checks: dict, tol: float = 1e-7) -> None:
    """Raise StructureError if the converged BVP solution violates the minimum principle or a bound.

    Saturated arcs need side * dH/du_i <= 0 (the bound is the minimizer),
    stationary arcs |u_i| <= u_max, and velocity and angle bounds must hold
    (an active one would need a state-constrained arc).
    """
    problems = []
    if checks["saturated_sign_violation"] > tol:
        problems.append(f"dH/du has the wrong sign on a saturated arc ({checks['saturated_sign_violation']:.2e})")
    if checks["stationary_bound_violation"] > tol:
        problems.append(f"a stationary control exceeds u_max by {checks['stationary_bound_violation']:.2e} V")
    for key in ("velocity_bound_ratio", "angle_bound_ratio"):
        if checks.get(key, 0.0) > 1.0:
            problems.append(f"{key.split('_')[0]} bound violated (|.|/bound = {checks[key]:.6f})")
    if problems:
        raise StructureError("the shooting solution is not optimal with this structure: " + "; ".join(problems))


def shoot(
    problem: Problem,
    structure: SaturationStructure,
    guess: CollocationSolution,
    options: ShootingOptions | None = None,
) -> IntegralShootingSolution:
    """Solve the necessary conditions of J2 or J3 by multiple shooting (sec. 3.2).

    ``structure`` fixes the saturated arcs (their junction times are
    unknowns), ``guess`` gives the initial states, adjoints and times.
    Raises ConvergenceError if Newton fails and StructureError if the result
    violates the minimum principle or a state bound.
    """
    if problem.objective not in INTEGRAL_OBJECTIVES:
        raise ValueError(f"r3lib.energy.shoot solves the energy and power objectives, not {problem.objective!r}")
    if abs(structure.tf - problem.tf) > 1e-12 or abs(guess.tf - problem.tf) > 1e-12:
        raise ValueError(f"structure (tf = {structure.tf}) and guess (tf = {guess.tf}) must have tf = {problem.tf}")
    opts = options or ShootingOptions()
    t_start = time.perf_counter()
    layout = _layout(structure, opts.nodes)
    bvp = _build_bvp(problem, layout, opts)
    z, history = _newton(bvp, _initial_unknowns(layout, guess), opts)
    seconds = time.perf_counter() - t_start
    t, ys, laws = _dense(bvp, z, opts)
    u, checks = _controls_and_checks(problem, ys, laws)
    checks.update(_state_bound_checks(problem, ys[:, :NX]))
    checks["terminal_residual"] = float(np.abs(ys[-1, :NX] - problem.xf[:NX]).max())
    verify(checks)
    return IntegralShootingSolution(
        problem=problem,
        structure=structure,
        t=t,
        x=ys[:, :NX],
        costate=ys[:, NX : 2 * NX],
        u=u,
        laws=layout.laws,
        integrals={"energy": float(ys[-1, 2 * NX]), "power": float(ys[-1, 2 * NX + 1])},
        switching_times=np.array(z[NX : NX + len(layout.events)]),
        newton_iterations=len(history) - 1,
        residual_history=history,
        seconds=seconds,
        nodes=layout.n_segments,
        verification=checks,
    )
