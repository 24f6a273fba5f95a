"""The necessary conditions for the reader: junction conditions in words and closed-form formulas (sympy).

Sec. 3.4 of the paper reports 630 and 3350 lines of MAPLE output for the
adjoint equations; :func:`fortran_size` measures ours the same way.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

from ..model.body_data import drive_matrix


def junction_conditions_text() -> list[tuple[str, str]]:
    """The junction and boundary conditions of the BDD multipoint BVP, as (event, conditions)."""
    return [
        ("entry of qd_i into its bound at t_e",
         "qd_i(t_e) = +-qd_i,max;  W~_i(t_e-) = 0;  lambda(t_e+) = lambda(t_e-) - nu_i dS_{3+i}/dx, nu_i >= 0"),
        ("exit of qd_i from its bound at t_x", "eta_i(t_x-) = 0;  lambda continuous"),
        ("bang-bang switch of u_j at t_s", "W~_j(t_s) = 0  (W~_j = dH/du_j, with the eta terms of active constraints)"),
        ("entry of u_j into a singular arc at t_1", "W~_j(t_1) = 0;  dW~_j/dt(t_1) = 0  (on the arc d^2W~_j/dt^2 = 0 "
         "gives u_j)"),
        ("exit of u_j from a singular arc at t_2", "none (W~_j and its derivative stay zero on the arc)"),
        ("touch of qd_i at t_k (first order, inside a bang arc)",
         "qd_i(t_k) = +-qd_i,max;  qdd_i(t_k) = 0;  lambda(t_k+) = lambda(t_k-) - nu dS_{3+i}/dx, nu >= 0"),
        ("touch of q_i at t_k (second order, inside a bang arc)",
         "q_i(t_k) = +-q_i,max;  qd_i(t_k) = 0;  lambda(t_k+) = lambda(t_k-) - nu dS_i/dx "
         "(lambda_i jumps by -2 nu q_i), nu >= 0"),
        ("entry of q_i into its bound at t_1 (second order, from a bang arc)",
         "q_i(t_1) = +-q_i,max;  qd_i(t_1) = 0;  W~_i(t_1-) = 0;  lambda(t_1+) = lambda(t_1-) - nu_1 dS_i/dx "
         "- nu_2 dS_i^(1)/dx, nu_1, nu_2 >= 0, then nu_2 = eta_i(t_1+)"),
        ("exit of q_i from its bound at t_2 (second order, into a bang arc)", "eta_i(t_2-) = 0;  lambda continuous"),
        ("hold: u_i reaches +-u_max on qd_i's bound, joint k takes the bound over",
         "u_i(t-) = +-u_max; where the controls switch instead, W~_k(t-) = 0"),
        ("release: the holder's u_k reaches +-u_max", "u_k(t-) = +-u_max; where the controls switch instead, "
         "W~_i(t-) = 0"),
        ("entry of qd_i into a held arc (u_i stays on its bound)",
         "as an entry, with W~_k(t_e-) = 0 of the holder k instead of W~_i (eta_k(t_e-) = 0 where k leaves its "
         "own bound there: a handover)"),
        ("exit of qd_i from a held arc", "eta_i(t_x-) = 0 (also where the holder reaches its own bound there: a "
         "handover)"),
        ("t = 0", "x(0) = x0"),
        ("t = tf", "x(tf) = xf;  H(tf) = -1 for the free final time (eq. 25)"),
    ]


def regular_junction_conditions_text() -> list[tuple[str, str]]:
    """The junction conditions for a regular Hamiltonian (energy, power), as (event, conditions)."""
    return [
        ("entry of qd_i into its bound at t_e",
         "qd_i(t_e) = +-qd_i,max;  u_i(t_e+) = u_i(t_e-) (from a free arc: S^(1)_{3+i}(t_e-) = 0);  "
         "lambda(t_e+) = lambda(t_e-) - nu_i dS_{3+i}/dx, nu_i >= 0, then nu_i = eta_i(t_e+)"),
        ("exit of qd_i from its bound at t_x",
         "u_i(t_x+) = u_i(t_x-) (to a free arc: eta_i(t_x-) = 0);  lambda continuous"),
        ("free control u_j reaches or leaves +-u_max at t_s", "u_j(t_s) = +-u_max (continuity of u_j)"),
        ("t = 0", "x(0) = x0"),
        ("t = tf", "x(tf) = xf;  tf prescribed, H constant"),
    ]


def touch_point_formulas(order: int) -> dict:
    """A touch point of S_i = q_i^2 - q_i,max^2 (``order`` 2) or S_{3+i} = qd_i^2 - qd_i,max^2
    (order 1) in BDD form, for one joint x = (q_i, qd_i), f = (qd_i, qdd_i) (sympy, eqs. 17-19):
    S and its time derivatives up to the order, grad_x S, the jump lambda+ - lambda- = -nu grad_x S
    and the change of H = lambda^T f + ... across it, -nu grad_x S . f = -nu S^(1).  The touch
    conditions are S = S^(1) = 0; the second makes that change zero, so H is continuous."""
    import sympy as sp

    q, qd, qdd, qmax, qdmax, nu, t = sp.symbols("q_i qdot_i qddot_i q_max qdot_max nu t", real=True)
    path = sp.Function("q_i")(t)
    bounded, bound = (path, qmax) if order == 2 else (path.diff(t), qdmax)
    names = [(path.diff(t, 2), qdd), (path.diff(t), qd), (path, q)]  # highest derivative first
    derivatives = [sp.expand((bounded**2 - bound**2).diff(t, k).subs(names)) for k in range(order + 1)]
    x, f = sp.Matrix([q, qd]), sp.Matrix([qd, qdd])
    s = derivatives[0]
    grad = sp.Matrix([s]).jacobian(x).T
    jump = -nu * grad
    return {"S": s, "derivatives": derivatives, "grad": grad, "jump": jump,
            "dH": sp.factor((jump.T * f)[0]), "nu": nu}


def touch_switch_formulas() -> dict:
    """A touch-switch: S_{3+i} = qd_i^2 - qd_i,max^2 touched where u_i switches from u- to u+, for
    one joint x = (q_i, qd_i) with qdd_i = a + b u_i and H = lambda^T f + ... linear in u_i (sympy).
    With the jump lambda+ = lambda- - nu grad_x S (BDD, as at a touch point),

        H(t+) - H(t-) = W(t-) (u+ - u-) - nu S^(1)(t+),   W = lambda_qd b,

    (``dH``, ``identity`` the difference of the two sides, zero): H continuous ties nu to the switch,
    where qdd_i, and so S^(1) = 2 qd_i qdd_i, changes sign; with S = 0 that is two conditions for the
    instant and nu (:func:`r3lib.indirect.bvp.touch_switch_conditions`)."""
    import sympy as sp

    q, qd, qdmax, a, b, u_minus, u_plus, lam_q, lam_qd, nu = sp.symbols(
        "q_i qdot_i qdot_max a b u_- u_+ lambda_q lambda_qdot nu", real=True)
    x, lam = sp.Matrix([q, qd]), sp.Matrix([lam_q, lam_qd])
    f_minus, f_plus = sp.Matrix([qd, a + b * u_minus]), sp.Matrix([qd, a + b * u_plus])
    grad = sp.Matrix([qd**2 - qdmax**2]).jacobian(x).T
    lam_plus = lam - nu * grad
    dh = sp.expand((lam_plus.T * f_plus)[0] - (lam.T * f_minus)[0])
    w, s1_plus = lam_qd * b, 2 * qd * (a + b * u_plus)
    return {"dH": dh, "W": w, "S1_plus": s1_plus, "jump": lam_plus - lam,
            "identity": sp.simplify(dh - (w * (u_plus - u_minus) - nu * s1_plus))}


def boundary_arc_formulas() -> dict:
    """The entry of an angle-bound arc (S_i = q_i^2 - q_i,max^2, order 2) in BDD form, for one
    joint x = (q_i, qd_i) with qdd_i = a + b u_i and H linear in u_i (minimum time), by sympy.

    Jump (Bryson, Denham, Dreyfus 1963; Jacobson, Lele, Speyer 1971; Hartl, Sethi, Vickson 1995,
    sec. 5): lambda(t1+) = lambda(t1-) - nu1 grad_x S - nu2 grad_x S^(1), grad_x S = (2 q_i, 0),
    grad_x S^(1) = (2 qd_i, 2 q_i).  With the tangency S = S^(1) = 0 (q_i = +-q_i,max, qd_i = 0)
    and the boundary control u+ (S^(2)(u+) = 0) on the arc, H(t1+) - H(t1-) = W(t1-) (u+ - u-)
    (``dH``; W = lambda_qd b, the switching function before the entry): H continuous is
    W~_i(t1-) = 0 as at a velocity entry.  dH/du_i(t1+) = 0 then gives eta_i(t1+) = nu2
    (``eta_plus``).  Returned with the intermediate expressions."""
    import sympy as sp

    q, qd, qmax, a, b, u_m, u_p, nu1, nu2, eta, lq, lv = sp.symbols(
        "q_i qdot_i q_max a b u_i^- u_i^+ nu_1 nu_2 eta lambda_q_i lambda_qdot_i", real=True)
    s = q**2 - qmax**2
    x = sp.Matrix([q, qd])

    def rate(expr, u):
        return (sp.Matrix([expr]).jacobian(x) * sp.Matrix([qd, a + b * u]))[0]

    s1 = sp.expand(rate(s, u_m))
    s2 = sp.expand(rate(s1, u_p))
    grad, grad1 = sp.Matrix([s]).jacobian(x).T, sp.Matrix([s1]).jacobian(x).T
    lam = sp.Matrix([lq, lv])
    lam_plus = lam - nu1 * grad - nu2 * grad1
    h_minus = (lam.T * sp.Matrix([qd, a + b * u_m]))[0]
    h_plus = (lam_plus.T * sp.Matrix([qd, a + b * u_p]))[0] + eta * s2
    tangent = {qd: 0, q: qmax}
    u_bound = sp.solve(s2.subs(tangent), u_p)[0]
    dh = sp.factor((h_plus - h_minus).subs(tangent).subs(u_p, u_bound))
    eta_plus = sp.solve(sp.diff(h_plus, u_p).subs(tangent).subs(lv, 0), eta)[0]  # with W(t1-) = lv b = 0
    return {"S": s, "S1": s1, "S2": s2, "grad": grad, "grad1": grad1,
            "jump": sp.simplify(lam_plus - lam), "u_boundary": u_bound, "dH": dh,
            "W_minus": lv * b, "eta_plus": sp.simplify(eta_plus), "nu1": nu1, "nu2": nu2,
            "u_minus": u_m, "u_plus": u_p, "symbols": (q, qd, qmax, a, b)}


def held_bound_formulas() -> dict:
    """The junctions of a held velocity bound (:mod:`r3lib.indirect.held`) for two coupled joints
    i (held, u_i = ubar on its bound) and k (holding), qdd = a + B u, minimum time, by sympy.

    *Handover*: joint k reaches its own velocity bound while it holds qd_i; after it u_k is k's
    boundary control, u_i stays ubar and lambda_qd_k jumps by -2 nu qd_k.  H(t+) - H(t-) is
    ``dH_handover``, which equals -eta_i(t-) S_i^(1)(t+) (``handover_claim``): H is continuous
    only if eta_i(t-) = 0.  *Entry* of joint i into a held arc from a bang arc (u_i = ubar kept,
    u_k from its bang value ukbar to the holding control, lambda_qd_i jumping): ``dH_entry`` =
    W_k(t-) (u_k+ - ukbar), so W~_k(t-) = 0.  Both are independent of nu."""
    import sympy as sp

    a_i, a_k, b_ii, b_ik, b_ki, b_kk, l_i, l_k, c_i, c_k, ubar, ukbar, nu, eta, u_k = sp.symbols(
        "a_i a_k b_ii b_ik b_ki b_kk lambda_qdot_i lambda_qdot_k qdot_i qdot_k ubar ukbar nu eta_i u_k", real=True)
    a, b = sp.Matrix([a_i, a_k]), sp.Matrix([[b_ii, b_ik], [b_ki, b_kk]])
    lam = sp.Matrix([l_i, l_k])

    def qdd(uk):
        return a + b * sp.Matrix([ubar, uk])

    def h(lam_, uk, eta_, joint):  # lambda_qd^T qdd + eta S^(1)_joint (the lambda_q^T qd part is continuous)
        return (lam_.T * qdd(uk))[0] + eta_ * 2 * (c_i, c_k)[joint] * qdd(uk)[joint]

    holding = sp.solve(qdd(u_k)[0], u_k)[0]  # keeps qdd_i = 0
    eta_held = sp.solve(sp.diff(h(lam, u_k, eta, 0), u_k).subs(u_k, holding), eta)[0]  # W~_k = 0
    boundary_k = sp.solve(qdd(u_k)[1], u_k)[0]  # k's own boundary control: qdd_k = 0
    lam_k_jump = lam + sp.Matrix([0, -2 * nu * c_k])
    dh_handover = sp.simplify(h(lam_k_jump, boundary_k, 0, 1) - h(lam, holding, eta_held, 0))
    claim = -eta_held * 2 * c_i * qdd(boundary_k)[0]
    lam_i_jump = lam + sp.Matrix([-2 * nu * c_i, 0])
    dh_entry = sp.simplify(h(lam_i_jump, holding, eta_held, 0) - h(lam, ukbar, 0, 0))
    w_k = (lam.T * b)[1]
    return {"holding_control": holding, "eta_held": sp.simplify(eta_held), "dH_handover": dh_handover,
            "handover_claim": claim, "handover_gap": sp.simplify(dh_handover - claim),
            "dH_entry": dh_entry, "W_k_minus": w_k, "entry_gap": sp.simplify(dh_entry - w_k * (holding - ukbar))}


# --------------------------------------------------------------------------
# Formulas for the reader (sympy) and their size (sec. 3.4: 630 and 3350 lines of MAPLE output)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class SymbolicConditions:
    """The conditions in closed form for load 0: M^-1 = adj(M) / det(M), the
    Hamiltonian H^free of eq. 16 for J1, and the adjoint right-hand sides -dH/dx (eq. 21)."""

    adjugate: "sp.Matrix"
    determinant: "sp.Expr"
    lam: "sp.Matrix"
    hamiltonian: "sp.Expr"
    adjoint_rhs: tuple


@functools.lru_cache(maxsize=None)
def symbolic_conditions() -> SymbolicConditions:
    """Derive M^-1, H^free and the adjoint equations with sympy (J1, load 0; a few seconds)."""
    import sympy as sp

    from ..model import derivation as model

    s = model.symbols()
    m = model.mass_matrix_symbolic().subs(s.load, 0)
    adj = m.adjugate().applyfunc(model.trig_normal)
    det = model.trig_normal(m.det())
    d = sp.diag(*[sp.nsimplify(v) for v in drive_matrix().diagonal()])
    r = d * s.u + model.coriolis_symbolic().subs(s.load, 0) + model.gravity_symbolic().subs(s.load, 0)
    lam = sp.Matrix(sp.symbols("lambda1:7", real=True))
    h = (lam[:3, 0].T * s.qd)[0] + (lam[3:, 0].T * (adj * r))[0] / det
    rhs = tuple(-sp.diff(h, xi) for xi in list(s.q) + list(s.qd))
    return SymbolicConditions(adj, det, lam, h, rhs)


def fortran_size(exprs, name: str, cse: bool) -> dict:
    """Size of fixed-form Fortran 77 code (72 columns, as MAPLE wrote) assigning ``exprs``
    to name(1..n): lines, characters and sympy operation count; optionally after
    common subexpression elimination."""
    import sympy as sp

    exprs = list(exprs)
    assignments: list[tuple] = []
    if cse:
        reps, exprs = sp.cse(exprs)
        assignments += list(reps)
    assignments += [(sp.Symbol(f"{name}({i + 1})"), e) for i, e in enumerate(exprs)]
    code = "\n".join(sp.fcode(e, assign_to=lhs, source_format="fixed", standard=77) for lhs, e in assignments)
    return {
        "lines": len(code.splitlines()),
        "characters": len(code),
        "operations": int(sum(sp.count_ops(e) for _, e in assignments)),
        "assignments": len(assignments),
    }


def symbolic_arc_formulas(active: tuple[int, ...]):
    """Boundary controls and multipliers on a velocity arc of the joints ``active`` (0-based),
    in terms of the symbols a_i, B_ij (qdd = a + B u), W_j, qd_i and the free controls.

    Returns (u_A, eta_A, W~) as sympy matrices: u_A = -B_AA^-1 (a_A + B_AF u_F),
    eta_A = -(B_AA^T)^-1 W_A / (2 qd_A), W~_j = W_j + sum_i 2 qd_i eta_i B_ij.
    """
    import sympy as sp

    a = sp.Matrix(sp.symbols("a1:4"))
    b = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"B{i + 1}{j + 1}"))
    w = sp.Matrix(sp.symbols("W1:4"))
    qd = sp.Matrix(sp.symbols("qd1:4"))
    u = sp.Matrix(sp.symbols("u1:4"))
    free = [j for j in range(3) if j not in active]
    b_aa = b.extract(list(active), list(active))
    b_af = b.extract(list(active), free) if free else sp.zeros(len(active), 0)
    u_f = u.extract(free, [0]) if free else sp.zeros(0, 1)
    u_a = (-b_aa.inv() * (a.extract(list(active), [0]) + b_af * u_f)).applyfunc(sp.simplify)
    g = sp.diag(*[2 * qd[i] for i in active])
    eta = (-(g.inv() * b_aa.T.inv()) * w.extract(list(active), [0])).applyfunc(sp.simplify)
    eta_full = sp.zeros(3, 1)
    for k, i in enumerate(active):
        eta_full[i] = eta[k]
    w_tilde = sp.Matrix([w[j] + sum(2 * qd[i] * eta_full[i] * b[i, j] for i in active) for j in range(3)])
    return u_a, eta, w_tilde.applyfunc(sp.simplify)


def one_joint_singular_arc() -> dict:
    """A single joint, q'' = a(q, qd) + b(q) u, minimum time (H = lambda1 qd + lambda2 qdd): the
    switching function W = lambda2 b and its time derivatives along the extremal (sympy).

    Returns W, dW/dt, d^2W/dt^2 and the coefficient of u in d^2W/dt^2.  dW/dt does not contain
    u (a singular arc would be of order 1); but W = dW/dt = 0 with b != 0 forces
    lambda1 = lambda2 = 0 and H = 0, which contradicts H = -1 (eq. 25): a single joint has no
    singular arc in minimum time, only the coupling of several joints allows one.
    """
    import sympy as sp  # sympy only for the formulas shown to the reader

    t = sp.Symbol("t")
    u = sp.Symbol("u")
    q, qd, l1, l2 = (sp.Function(n)(t) for n in ("q", "qd", "lambda1", "lambda2"))
    a, b = sp.Function("a")(q, qd), sp.Function("b")(q)
    h = l1 * qd + l2 * (a + b * u)
    flow = {q.diff(t): qd, qd.diff(t): a + b * u, l1.diff(t): -h.diff(q), l2.diff(t): -h.diff(qd)}
    w = sp.expand(h.diff(u))
    w1 = sp.expand(w.diff(t).subs(flow))
    w2 = sp.expand(w1.diff(t).subs(flow))
    return {"W": w, "dW": w1, "d2W": w2, "gain": sp.simplify(w2.coeff(u)), "dW_has_u": w1.has(u)}
