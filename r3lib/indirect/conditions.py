"""Necessary conditions of optimality (paper sec. 3.1, eqs. 15-26).

The formulation is the paper's: Bryson, Denham and Dreyfus (BDD).  The
Hamiltonian of eq. 20 adjoins the first total time derivative of an active
velocity constraint S_{3+i} = qd_i^2 - qd_i,max^2 (first order) and the second
derivative of an active angle constraint S_i = q_i^2 - q_i,max^2 (second
order) with a multiplier eta_i(t) >= 0.

Write the accelerations of eq. 13 as qdd = a(x) + B(x) u with B = M^-1 D.
The coefficient of u_j in H is the switching function

    W_j = (lambda^2)^T B e_j,

i.e. eq. 24 with the drive matrix D included (eq. 24 prints the column of
M^-1 alone; with d_1 = -126 < 0 that would flip the sign of u_1).

On an arc every joint j follows one *control law* (:data:`JOINT_LAWS`):
``bang+``/``bang-`` (u_j = +-u_max, eq. 24), ``velocity+``/``velocity-``
(qd_j on its upper/lower bound, boundary control from S_{3+j}^(1) = 0),
``angle+``/``angle-`` (q_j on its bound, boundary control from
S_j^(2) = 0), ``stationary`` (dH/du_j = 0, eq. 26, for the energy and
power objectives), or ``held+-`` (qd_i on its upper bound, u_i = -u_max) with ``holding`` for
the joint whose control keeps S_{3+i}^(1) = 0 (:mod:`r3lib.indirect.held`).  The controls inside
their bounds and the multipliers eta solve one linear system (H is at most quadratic in u): per
active constraint S^(1) = 0 (or S^(2) = 0) and its eta, per such control dH/du_k = 0 and u_k.  The adjoints follow
eq. 21, lambda' = -dH/dx with u and eta held fixed, by CasADi's automatic
differentiation.

Junction conditions (each one is the continuity of H, see
:func:`junction_conditions_text`): entry of joint i into a velocity bound at
t_e: qd_i(t_e) = +-qd_i,max, W~_i(t_e-) = 0 and the jump
lambda(t_e+) = lambda(t_e-) - nu dS_{3+i}/dx (nu >= 0, which then equals
eta_i(t_e+)); exit: eta_i(t_x-) = 0 and lambda continuous; bang-bang switch of
u_j: W~_j = 0; end: x(tf) = xf and, for free tf, H(tf) = -1 (eq. 25).  Entry of
an angle bound (second order, from a bang arc): q_i = +-q_i,max, qd_i = 0, W~_i(t_1-) = 0
and the jump with two multipliers, -nu1 grad_x S_i - nu2 grad_x S_i^(1)
(:func:`angle_entry_jump`; nu2 = eta_i(t_1+)); its exit as for a velocity bound.

For the energy and power objectives H is strictly convex in u (a regular
Hamiltonian); with first order constraints the optimal control is then
continuous at every junction (Jacobson, Lele, Speyer 1971; Maurer 1977;
Hartl, Sethi, Vickson 1995), and the junction condition of joint j is
u_j(t+) = u_j(t-) (:func:`control_continuity`), plus tangency at an entry.
At the entry from a free arc it does not contain nu (it reads
S^(1)(t_e-) = 0); nu is fixed by the exit condition, and nu = eta_i(t_e+)
follows, i.e. the direct-adjoining costate does not jump.

The collocation's costate estimates belong to the direct-adjoining form
(eq. 28, Jacobson, Lele and Speyer); on constrained arcs they relate to the
BDD adjoints by lambda~ = lambda_BDD + sum_i eta_i grad_x S_i^(k-1) (Remark 5),
see :func:`bdd_from_direct`.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model import integrand
from ..problem import OBJECTIVES, Problem
from .cruise import cruise_expressions
from .families import NX, ParametricProblem, parametric, split_dynamics

JOINT_LAWS = ("bang+", "bang-", "velocity+", "velocity-", "angle+", "angle-", "stationary", "clip", "singular",
              "cruise", "held++", "held+-", "held-+", "held--", "holding")
"""The control laws a joint can follow on an arc."""

NY = 2 * NX + 2
"""ODE size of the BVP: states, adjoints, and the two integrals sum u^2, sum (qd u)^2."""


def check_law(law) -> tuple[str, str, str]:
    """Validate a per-joint control law (3 entries of :data:`JOINT_LAWS`)."""
    law = tuple(law)
    if len(law) != 3 or any(j not in JOINT_LAWS for j in law):
        raise ValueError(f"a control law needs one of {JOINT_LAWS} per joint, got {law!r}")
    return law


def law_side(entry: str) -> int:
    """+1 for an upper bound or +u_max, -1 for a lower bound or -u_max, 0 for 'stationary'; for a
    'held' law the side of its saturated control (its bound's is the arc's side)."""
    return {"+": 1, "-": -1}.get(entry[-1], 0)


def law_kind(entry: str) -> str:
    """'bang', 'velocity', 'angle', 'stationary', 'clip', 'singular', 'cruise', 'held' or 'holding'."""
    return entry.rstrip("+-")


def constraint_kind(entry: str) -> str | None:
    """The kind of the state constraint a law keeps active: 'velocity' (also for 'held'), 'angle' or None."""
    kind = law_kind(entry)
    return "velocity" if kind == "held" else kind if kind in ("velocity", "angle") else None


# --------------------------------------------------------------------------
# Building blocks (CasADi SX)
# --------------------------------------------------------------------------


def constraint_derivative(kind: str, q_i, qd_i, qdd_i):
    """S_{3+i}^(1) = 2 qd_i qdd_i (velocity) or S_i^(2) = 2 qd_i^2 + 2 q_i qdd_i (angle), eqs. 17-19."""
    if kind == "velocity":
        return 2 * qd_i * qdd_i
    return 2 * qd_i**2 + 2 * q_i * qdd_i


def constraint_target_qdd(kind: str, q_i, qd_i):
    """qdd_i that keeps the constraint active: 0 (velocity) or -qd_i^2 / q_i (angle)."""
    return 0 * qd_i if kind == "velocity" else -qd_i**2 / q_i


def lambda7(objective: str) -> float:
    """lambda_7 of eq. 23: 0 for J1 (no x7 term in eq. 16), 1 for J2, J3 and the regularized
    J1 + epsilon J2 (whose running cost carries the epsilon, :meth:`Problem.running_cost`)."""
    return 0.0 if objective == "time" else 1.0


def hamiltonian_free_expr(problem: Problem, x, u, lam):
    """H^free of eq. 16 (with lambda_7 = 1 for J2, J3 by eq. 23)."""
    a, b = split_dynamics(x, problem.load)
    qdd = a + ca.mtimes(b, u)
    return (
        ca.dot(lam[:3], x[3:])
        + ca.dot(lam[3:6], qdd)
        + lambda7(problem.objective) * problem.running_cost(x[3:], u)
    )


def hamiltonian_expr(problem: Problem, law, x, u, lam, eta):
    """H of eq. 20: H^free + sum over constrained joints of eta_i S^(k)_i."""
    a, b = split_dynamics(x, problem.load)
    qdd = a + ca.mtimes(b, u)
    h = hamiltonian_free_expr(problem, x, u, lam)
    for i, entry in enumerate(law):
        kind = constraint_kind(entry)
        if kind is not None:
            h += eta[i] * constraint_derivative(kind, x[i], x[3 + i], qdd[i])
    return h


DENOMINATOR_FLOOR = 1e-300
"""Keeps the clipped stationary control defined where W_i = c_i = 0 hold exactly at once."""


def quadratic_coefficients(h, u):
    """W = dH/du at u = 0 and c = (1/2) d^2H/du^2 of an H separable and quadratic in u (eq. 26)."""
    hu = ca.gradient(h, u)
    w = ca.substitute(hu, u, ca.DM.zeros(u.shape))
    c = ca.vertcat(*[ca.jacobian(hu[i], u[i]) / 2 for i in range(u.numel())])
    return w, c


def clipped_stationary_control(w, c, umax: float):
    """u = -W / max(2c, |W| / u_max): the minimizer of c u^2 + W u over |u| <= u_max (eqs. 22, 26).

    It equals the stationary control -W / (2c) where that is within the bound and
    +-u_max beyond it, and it stays finite where c = qd_i^2 vanishes (J3).
    """
    return -w / ca.fmax(ca.fmax(2 * c, ca.fabs(w) / umax), DENOMINATOR_FLOOR)


def free_quadratic_coefficients(problem: Problem, x, lam):
    """W and c of H^free = ... + W^T u + sum_i c_i u_i^2 (eqs. 16, 26) for the energy and power
    objectives (H separable and quadratic in u): the clip law and its saturation margin use them."""
    u_sym = ca.SX.sym("u", 3)
    return quadratic_coefficients(hamiltonian_free_expr(problem, x, u_sym, lam), u_sym)


def _clipped_controls(problem: Problem, law, x, lam):
    """u of the clip law for every joint: the minimizer of H over |u_i| <= u_max (eqs. 22, 26), for an
    H separable and quadratic in u, on an arc without active state constraints."""
    if problem.objective == "time" or any(constraint_kind(e) for e in law):
        raise ValueError(f"the clip law needs the energy or power objective and no state constraint, got {law}")
    w, c = free_quadratic_coefficients(problem, x, lam)
    return clipped_stationary_control(w, c, problem.umax)


def _solve_controls(problem: Problem, law, x, lam):
    """Controls u and multipliers eta on an arc with the given law (eqs. 20, 22, 24, 26), the
    singular ones from the second time derivative of their switching functions."""
    law = check_law(law)
    singular = singular_joints(law)
    if not singular:
        return solve_controls_given(problem, law, x, lam, {})
    u, eta, _ = _singular_solution(problem, law, x, lam, singular)
    return u, eta


def singular_joints(law) -> list[int]:
    """The joints (0-based) with a singular control under ``law``."""
    return [i for i, e in enumerate(law) if law_kind(e) == "singular"]


def flow_expr(problem: Problem, law, x, lam, u, eta):
    """(x', lambda') of eqs. 13 and 21 for given controls u and multipliers eta (expressions)."""
    a, b = split_dynamics(x, problem.load)
    us, es = ca.SX.sym("us", 3), ca.SX.sym("es", 3)
    h_x = ca.gradient(hamiltonian_expr(problem, law, x, us, lam, es), x)
    return ca.vertcat(x[3:], a + ca.mtimes(b, u)), -ca.substitute(h_x, ca.vertcat(us, es), ca.vertcat(u, eta))


def singular_derivatives(problem: Problem, law, x, lam, u, eta, joints: list[int]):
    """phi0 = W~_j, phi1 = dW~_j/dt and phi2 = d^2 W~_j/dt^2 along the extremal, for the joints
    ``joints`` (0-based), with u and eta given as expressions (minimum time, H linear in u).

    On a singular arc W~_j vanishes on an interval, so do all its time derivatives.  For the
    robot phi1 does not contain u (the first derivative brings in lambda^1 and qd only) and
    phi2 is affine in u: the singular arc is of order 1, u_j follows from phi2 = 0, and the
    generalized Legendre-Clebsch (Kelley) condition reads -d(phi2)/du_j >= 0.
    """
    if problem.objective != "time":
        raise ValueError("singular arcs are a minimum-time law (H linear in u); J2 and J3 have stationary controls")
    y = ca.vertcat(x, lam)
    ydot = ca.vertcat(*flow_expr(problem, law, x, lam, u, eta))
    us = ca.SX.sym("us", 3)
    hu = ca.gradient(hamiltonian_expr(problem, law, x, us, lam, eta), us)
    phi0 = ca.vertcat(*[hu[j] for j in joints])
    phi1 = ca.jtimes(phi0, y, ydot)
    return phi0, phi1, ca.jtimes(phi1, y, ydot)


def _singular_solution(problem: Problem, law, x, lam, singular: list[int]):
    """u and eta with the singular controls from phi2 = 0, and (phi0, phi1, d phi2/du_s)."""
    u_s = ca.SX.sym("u_s", len(singular))
    zero = ca.DM.zeros(u_s.shape)
    u_vec, eta_vec = solve_controls_given(problem, law, x, lam, {i: u_s[k] for k, i in enumerate(singular)})
    phi0, phi1, phi2 = singular_derivatives(problem, law, x, lam, u_vec, eta_vec, singular)
    gain = ca.substitute(ca.jacobian(phi2, u_s), u_s, zero)
    u_sol = -ca.solve(gain, ca.substitute(phi2, u_s, zero))
    rest = [ca.substitute(e, u_s, u_sol) for e in (u_vec, eta_vec, phi0, phi1)]
    return rest[0], rest[1], (rest[2], rest[3], gain)


@parametric
def _singular_functions(problem: ParametricProblem, law) -> list[ca.Function]:
    """(y, d) -> (phi0, phi1, gain), see :func:`singular_functions`."""
    y = ca.SX.sym("y", NY)
    _, _, (phi0, phi1, gain) = _singular_solution(problem, law, y[:NX], y[NX : 2 * NX], singular_joints(law))
    return [ca.Function("singular", [y, problem.d], [phi0, phi1, gain], ["y", "d"], ["phi0", "phi1", "gain"])]


def singular_functions(problem: Problem, law) -> ca.Function:
    """y -> (phi0, phi1, gain) on an arc with singular joints: W~_s, its time derivative (both
    vanish at the entry of a singular arc and on it) and gain = d(phi2)/du_s, whose negative is
    the matrix of the generalized Legendre-Clebsch condition (:func:`singular_derivatives`)."""
    return _singular_functions(problem, check_law(law))[0]


def solve_controls_given(problem: Problem, law, x, lam, given: dict):
    """Controls and eta of the non-singular joints (eqs. 20, 22, 24, 26), the singular ones
    ``given`` as expressions.

    Bang controls are fixed; boundary controls keep qdd_i at its target,
    eta_i makes dH/du_i = 0 for constrained joints, stationary controls make
    dH/du_j = 0; a held joint's control is fixed and its eta_i makes dH/du_k = 0 of the
    holding joint k, whose control keeps qdd_i at its target.  All of it is linear in the
    unknowns (u_A, u_S, eta_A).
    """
    umax = problem.umax
    a, b = split_dynamics(x, problem.load)
    u_sym = ca.SX.sym("u", 3)
    eta_sym = ca.SX.sym("eta", 3)
    unknowns, residuals = [], []
    u_parts, eta_parts, clipped = [], [], None
    h = hamiltonian_expr(problem, law, x, u_sym, lam, eta_sym)
    hu = ca.gradient(h, u_sym)
    qdd = a + ca.mtimes(b, u_sym)
    for i, entry in enumerate(law):
        kind = law_kind(entry)
        if kind in ("bang", "singular"):
            u_parts.append(given[i] if kind == "singular" else law_side(entry) * umax)
            eta_parts.append(0)
            continue
        if kind == "held":  # u_i on its bound; S^(1) = 0 kept by the holding joint's control
            u_parts.append(law_side(entry) * umax)
            residuals.append(qdd[i])
            unknowns.append(eta_sym[i])
            eta_parts.append(eta_sym[i])
            continue
        if kind == "clip":
            clipped = _clipped_controls(problem, law, x, lam) if clipped is None else clipped
            u_parts.append(clipped[i])
            eta_parts.append(0)
            continue
        unknowns.append(u_sym[i])
        u_parts.append(u_sym[i])
        if kind in ("stationary", "holding"):
            if (kind == "stationary") == (problem.objective == "time"):
                raise ValueError(f"a {kind!r} control law needs the " + ("energy or power objective (eq. 26)"
                                 if kind == "stationary" else "minimum-time objective"))
            residuals.append(hu[i])
            eta_parts.append(0)
        else:
            residuals.append(qdd[i] - constraint_target_qdd(kind, x[i], x[3 + i]))
            residuals.append(hu[i])
            unknowns.append(eta_sym[i])
            eta_parts.append(eta_sym[i])
    u_vec, eta_vec = ca.vertcat(*u_parts), ca.vertcat(*eta_parts)
    if not unknowns:
        return u_vec, eta_vec
    z = ca.vertcat(*unknowns)
    r = ca.substitute(ca.vertcat(*residuals), u_sym, u_vec)
    jac = ca.jacobian(r, z)
    r0 = ca.substitute(r, z, ca.DM.zeros(z.shape))
    z_sol = -ca.solve(jac, r0)
    u_vec = ca.substitute(u_vec, z, z_sol)
    eta_vec = ca.substitute(eta_vec, z, z_sol)
    return u_vec, eta_vec


# --------------------------------------------------------------------------
# Arc functions (what shooting integrates)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class ArcFunctions:
    """CasADi functions of one arc, y = (x[6], lambda[6], int sum u^2, int sum (qd u)^2).

    ``rhs(y) -> y'`` (eqs. 13, 14, 21), ``controls(y) -> (u, eta)``,
    ``hamiltonian(y) -> H`` (eq. 20), ``switching(y) -> (W, W~)`` where
    W~_j = dH/du_j includes the eta terms of the constrained joints.
    """

    law: tuple[str, str, str]
    rhs: ca.Function
    controls: ca.Function
    hamiltonian: ca.Function
    switching: ca.Function


def quadratures(x, u):
    return ca.vertcat(integrand("energy", x[3:], u), integrand("power", x[3:], u))


def _arc_expressions(problem: ParametricProblem, law: tuple[str, str, str], x, lam) -> dict:
    """u, eta, x', lambda', H, W and W~ of an arc (eqs. 13, 20, 21, 24); a cruise law's come from
    :func:`~r3lib.indirect.cruise.cruise_expressions`."""
    if "cruise" in law:
        return cruise_expressions(problem, law, x, lam)
    u, eta = _solve_controls(problem, law, x, lam)
    us = ca.SX.sym("us", 3)
    xdot, lamdot = flow_expr(problem, law, x, lam, u, eta)
    return {"u": u, "eta": eta, "xdot": xdot, "lamdot": lamdot, "h": hamiltonian_expr(problem, law, x, u, lam, eta),
            "w": ca.mtimes(split_dynamics(x, problem.load)[1].T, lam[3:6]),
            "w_tilde": ca.substitute(ca.gradient(hamiltonian_expr(problem, law, x, us, lam, eta), us), us, u)}


@parametric
def _arc_function_list(problem: ParametricProblem, law: tuple[str, str, str]) -> list[ca.Function]:
    """rhs, controls, H and W of :class:`ArcFunctions` as Functions of (y, d)."""
    y, d = ca.SX.sym("y", NY), problem.d
    x, lam = y[:NX], y[NX : 2 * NX]
    e = _arc_expressions(problem, law, x, lam)
    u, eta, xdot, lamdot, h, w, w_tilde = (e[k] for k in ("u", "eta", "xdot", "lamdot", "h", "w", "w_tilde"))
    return [
        ca.Function("rhs", [y, d], [ca.vertcat(xdot, lamdot, quadratures(x, u))], ["y", "d"], ["ydot"]),
        ca.Function("controls", [y, d], [u, eta], ["y", "d"], ["u", "eta"]),
        ca.Function("H", [y, d], [h], ["y", "d"], ["H"]),
        ca.Function("W", [y, d], [w, w_tilde], ["y", "d"], ["W", "W_tilde"]),
    ]


def arc_functions(problem: Problem, law, with_parameters: bool = False) -> ArcFunctions:
    """The arc functions for ``law`` (3 entries of :data:`JOINT_LAWS`) of ``problem``: built once
    per problem family (:meth:`Problem.arc_family`) with d = (load, u_max, cost parameter) as
    parameters, then bound to the problem's d; ``with_parameters=True`` returns the Functions of
    (y, d) themselves (for the compiled integrators)."""
    law = check_law(law)
    return ArcFunctions(law, *_arc_function_list(problem, law, with_parameters))


# --------------------------------------------------------------------------
# Junctions and the relation to the collocation's estimates (Remark 5)
# --------------------------------------------------------------------------


def entry_jump(kind: str, joint: int, x, nu):
    """lambda(t+) - lambda(t-) = -nu grad_x S (BDD) at the entry or touch point of a velocity
    bound, -nu grad_x S_{3+i} = -2 nu qd_i e_{3+i}, or at the touch point of an angle bound,
    -nu grad_x S_i = -2 nu q_i e_i (on the q-adjoint, S_i = q_i^2 - q_i,max^2 of eq. 10);
    ``joint`` 0-based; x and nu numbers or CasADi expressions.  The entry of an angle-bound
    arc has two multipliers, :func:`angle_entry_jump`."""
    if kind not in ("velocity", "angle"):
        raise ValueError(f"constraint kind must be 'velocity' or 'angle', got {kind!r}")
    index = 3 * (kind == "velocity") + joint
    unit = np.zeros(NX)
    unit[index] = 1.0
    if isinstance(x, (ca.MX, ca.SX)) or isinstance(nu, (ca.MX, ca.SX)):
        unit = ca.DM(unit)
    return -2 * nu * x[index] * unit


def angle_entry_jump(joint: int, x, nu1, nu2):
    """lambda(t1+) - lambda(t1-) = -nu1 grad_x S_i - nu2 grad_x S_i^(1) at the entry of an
    angle-bound arc (second order, BDD; Jacobson, Lele, Speyer 1971; Hartl, Sethi, Vickson 1995,
    sec. 5), S_i = q_i^2 - q_i,max^2, S_i^(1) = 2 q_i qd_i: -2 (nu1 q_i + nu2 qd_i) on lambda_i and
    -2 nu2 q_i on lambda_{3+i} (:func:`~r3lib.indirect.symbolic.boundary_arc_formulas`).  With
    W~_i(t1-) = 0, dH/du_i(t1+) = 0 gives eta_i(t1+) = nu2.  ``joint`` 0-based."""
    return entry_jump("angle", joint, x, nu1) + _s1_gradient(joint, x, nu2)


def _s1_gradient(joint: int, x, nu2):
    """-nu2 grad_x S_i^(1) = -2 nu2 (qd_i e_i + q_i e_{3+i})."""
    unit_q, unit_v = np.zeros(NX), np.zeros(NX)
    unit_q[joint], unit_v[3 + joint] = 1.0, 1.0
    if isinstance(x, (ca.MX, ca.SX)) or isinstance(nu2, (ca.MX, ca.SX)):
        unit_q, unit_v = ca.DM(unit_q), ca.DM(unit_v)
    return -2 * nu2 * (x[3 + joint] * unit_q + x[joint] * unit_v)


def regular_hamiltonian(objective: str) -> bool:
    """True for J2, J3 and the regularized J1 + epsilon J2: H contains sum u_i^2 or
    sum (qd_i u_i)^2 and is strictly convex in u (for J3 where qd_i != 0, e.g. on a velocity
    bound); False for J1 (H linear in u)."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {tuple(OBJECTIVES)}, got {objective!r}")
    return objective != "time"


def control_continuity(problem: Problem, law_before, law_after, joint: int, y_minus, y_plus):
    """u_j(t+) - u_j(t-) at a junction of joint ``joint`` (0-based) for a regular Hamiltonian.

    For H strictly convex in u and a first order state constraint the optimal
    control is continuous at the junctions (Jacobson, Lele, Speyer 1971; Maurer
    1977; Hartl, Sethi, Vickson 1995, sec. 4), so H is continuous too.  With
    the BDD jump lambda(t_e+) = lambda(t_e-) - nu dS_{3+i}/dx this gives, per
    law pair of joint j:

    * stationary -> velocity (entry; with tangency qd_i = +-qd_i,max): the
      stationary and the boundary control agree; since u(t_e+) depends on
      lambda_{3+i} only through (eta_i - nu), this is S^(1)(t_e-) = 2 qd_i qdd_i = 0
      and then eta_i(t_e+) = nu; nu itself is fixed by the exit condition.
    * velocity -> stationary (exit): the same as eta_i(t_x-) = 0.
    * bang <-> stationary (switch): the stationary control reaches +-u_max.
    * bang <-> velocity: the boundary control equals +-u_max at the junction.

    ``y_minus``, ``y_plus``: y (14 entries) before and after the junction (CasADi or numbers).
    """
    u_minus, _ = arc_functions(problem, law_before).controls(y_minus)
    u_plus, _ = arc_functions(problem, law_after).controls(y_plus)
    return u_plus[joint] - u_minus[joint]
