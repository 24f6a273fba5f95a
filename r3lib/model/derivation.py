"""The Lagrange derivation of the DFVLR model 2 of the Manutec r3 with sympy (paper eqs. 1-4).

The equations of motion M(q) qdd = D u + chi_d(q, qd) + chi_g(q) (eq. 1) are
derived from the body data of :mod:`r3lib.model.body_data` by Lagrange's
method: the kinetic energy T = 1/2 qd^T M(q) qd gives M, the Christoffel
symbols of eq. 4 give chi_d (eq. 3) and the potential energy V gives
chi_g = -dV/dq.  :mod:`r3lib.model.robot` turns the result into CasADi
functions for the numerics.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import sympy as sp
from sympy.simplify.fu import TR8

from . import body_data as rb
from .body_data import drive_matrix
from .functions import ModelFunctions

# --------------------------------------------------------------------------
# Symbolic derivation (sympy)
# --------------------------------------------------------------------------


def _rot_x(a: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_z(a: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _vee(skew: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([skew[2, 1], skew[0, 2], skew[1, 0]])


def trig_normal(expr: sp.Expr) -> sp.Expr:
    """Products of sines and cosines rewritten as sums (sympy's TR8), expanded.

    Entries of M, chi_d and chi_g become linear combinations of cos and sin of
    sums of angles; this is much faster than ``sympy.simplify`` and canonical.
    """
    return sp.expand(TR8(sp.expand(expr)))


def _nsimplify(values) -> sp.Matrix:
    return sp.Matrix([sp.nsimplify(v, rational=True) for v in values])


@dataclass(frozen=True)
class Symbols:
    """The sympy symbols of the model: angles q, velocities qd, controls u, load mass."""

    q: sp.Matrix
    qd: sp.Matrix
    u: sp.Matrix
    load: sp.Symbol


@functools.lru_cache(maxsize=None)
def symbols() -> Symbols:
    q = sp.Matrix(sp.symbols("q1:4", real=True))
    qd = sp.Matrix(sp.symbols("qd1:4", real=True))
    u = sp.Matrix(sp.symbols("u1:4", real=True))
    return Symbols(q, qd, u, sp.Symbol("m_L", nonnegative=True))


@dataclass(frozen=True)
class Kinematics:
    """Rotation matrices R_i (frame i in base coordinates) and points in base coordinates."""

    rotations: tuple[sp.Matrix, sp.Matrix, sp.Matrix]
    joint3: sp.Matrix
    com2: sp.Matrix
    com3: sp.Matrix
    tip: sp.Matrix


@functools.lru_cache(maxsize=None)
def kinematics() -> Kinematics:
    """Forward kinematics of Fig. 1: frames, centres of mass and the load point."""
    s = symbols()
    r1 = _rot_z(s.q[0])
    r2 = r1 * _rot_x(s.q[1])
    r3 = r2 * _rot_x(s.q[2])
    joint3 = r2 * sp.Matrix([0, 0, sp.nsimplify(rb.L2)])
    com2 = r2 * _nsimplify(rb.ARM2.com)
    com3 = joint3 + r3 * _nsimplify(rb.ARM3.com)
    tip = joint3 + r3 * sp.Matrix([0, 0, sp.nsimplify(rb.LOAD_OFFSET)])
    return Kinematics((r1, r2, r3), joint3, com2, com3, tip)


def _time_derivative(expr: sp.Matrix) -> sp.Matrix:
    """d/dt of an expression in q along qd (chain rule)."""
    s = symbols()
    return expr.jacobian(s.q) * s.qd


def _body_angular_velocity(rot: sp.Matrix) -> sp.Matrix:
    """Angular velocity in body coordinates, omega_b = vee(R^T dR/dt)."""
    rdot = sp.Matrix(3, 3, lambda i, j: (sp.Matrix([rot[i, j]]).jacobian(symbols().q) * symbols().qd)[0])
    return _vee(rot.T * rdot).applyfunc(trig_normal)


@functools.lru_cache(maxsize=None)
def kinetic_energy() -> sp.Expr:
    """T(q, qd): arms 1-3, load point mass and the rotor spin terms (body-data.md)."""
    s = symbols()
    kin = kinematics()
    half = sp.Rational(1, 2)
    qd1, qd2, qd3 = s.qd
    t = half * sp.nsimplify(rb.ARM1_INERTIA_Z) * qd1**2
    for body, rot, com in ((rb.ARM2, kin.rotations[1], kin.com2), (rb.ARM3, kin.rotations[2], kin.com3)):
        omega = _body_angular_velocity(rot)
        inertia = sp.Matrix(body.inertia).applyfunc(lambda v: sp.nsimplify(v, rational=True))
        v = _time_derivative(com)
        t += half * sp.nsimplify(body.mass) * (v.T * v)[0] + half * (omega.T * inertia * omega)[0]
    v_tip = _time_derivative(kin.tip)
    t += half * s.load * (v_tip.T * v_tip)[0]
    jm = sp.nsimplify(rb.ROTOR_INERTIA)
    r = [sp.nsimplify(g) for g in rb.GEAR_RATIO]
    t += half * jm * sum((ri * qdi) ** 2 for ri, qdi in zip(r, s.qd))
    t += jm * r[2] * qd3 * qd2  # rotor 3 spins in arm 2, whose rate about x2 is qd2
    return sp.expand(t)


@functools.lru_cache(maxsize=None)
def potential_energy() -> sp.Expr:
    """V(q) = g * sum of mass times height of the centres of mass (gravity along -z0)."""
    s = symbols()
    kin = kinematics()
    g = sp.nsimplify(rb.GRAVITY)
    v = g * (sp.nsimplify(rb.ARM2.mass) * kin.com2[2] + sp.nsimplify(rb.ARM3.mass) * kin.com3[2] + s.load * kin.tip[2])
    return trig_normal(v)


@functools.lru_cache(maxsize=None)
def mass_matrix_symbolic() -> sp.Matrix:
    """M(q) = d^2 T / d qd^2 (eq. 1)."""
    return sp.hessian(kinetic_energy(), symbols().qd).applyfunc(trig_normal)


@functools.lru_cache(maxsize=None)
def christoffel_symbolic() -> tuple:
    """Gamma[i][j][k] of eq. 4: -1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)."""
    s = symbols()
    m = mass_matrix_symbolic()
    q = s.q
    return tuple(
        tuple(
            tuple(
                sp.expand(-sp.Rational(1, 2) * (sp.diff(m[i, j], q[k]) + sp.diff(m[i, k], q[j]) - sp.diff(m[j, k], q[i])))
                for k in range(3)
            )
            for j in range(3)
        )
        for i in range(3)
    )


@functools.lru_cache(maxsize=None)
def coriolis_symbolic() -> sp.Matrix:
    """chi_d(q, qd) of eq. 3: sum_jk Gamma_ijk qd_k qd_j."""
    s = symbols()
    gam = christoffel_symbolic()
    return sp.Matrix(
        [sp.expand(sum(gam[i][j][k] * s.qd[k] * s.qd[j] for j in range(3) for k in range(3))) for i in range(3)]
    )


@functools.lru_cache(maxsize=None)
def gravity_symbolic() -> sp.Matrix:
    """chi_g(q) = -dV/dq."""
    s = symbols()
    v = potential_energy()
    return sp.Matrix([sp.expand(-sp.diff(v, qi)) for qi in s.q])


# --------------------------------------------------------------------------
# CasADi functions from the derivation
# --------------------------------------------------------------------------

_CASADI_MODULES = [{"sin": ca.sin, "cos": ca.cos, "ImmutableDenseMatrix": ca.blockcat}, "math"]


def _to_casadi(expr: sp.Matrix, args: list, arg_syms: list) -> ca.SX:
    fun = sp.lambdify(arg_syms, expr.tolist(), modules=_CASADI_MODULES, cse=True)
    rows = fun(*args)
    return ca.vertcat(*[ca.horzcat(*row) for row in rows])


@functools.lru_cache(maxsize=None)
def derive_casadi_functions() -> ModelFunctions:
    """Turn the sympy derivation into CasADi SX functions (seconds: the reader's path, chapter 1;
    the solvers load the result from the disk cache, :func:`r3lib.model.robot.casadi_functions`)."""
    s = symbols()
    kin = kinematics()
    q = ca.SX.sym("q", 3)
    qd = ca.SX.sym("qd", 3)
    u = ca.SX.sym("u", 3)
    ml = ca.SX.sym("mL")
    qs = [q[i] for i in range(3)]
    qds = [qd[i] for i in range(3)]
    m = _to_casadi(mass_matrix_symbolic(), qs + [ml], list(s.q) + [s.load])
    chi_d = _to_casadi(coriolis_symbolic(), qs + qds + [ml], list(s.q) + list(s.qd) + [s.load])
    chi_g = _to_casadi(gravity_symbolic(), qs + [ml], list(s.q) + [s.load])
    tip = _to_casadi(kin.tip, qs, list(s.q))
    joint3 = _to_casadi(kin.joint3, qs, list(s.q))
    rhs = ca.mtimes(ca.DM(drive_matrix()), u) + chi_d + chi_g
    qdd = ca.solve(m, rhs)
    return ModelFunctions(
        mass_matrix=ca.Function("M", [q, ml], [m], ["q", "mL"], ["M"]),
        coriolis=ca.Function("chi_d", [q, qd, ml], [chi_d], ["q", "qd", "mL"], ["chi_d"]),
        gravity=ca.Function("chi_g", [q, ml], [chi_g], ["q", "mL"], ["chi_g"]),
        qdd=ca.Function("qdd", [q, qd, u, ml], [qdd], ["q", "qd", "u", "mL"], ["qdd"]),
        tip=ca.Function("tip", [q], [tip], ["q"], ["tip"]),
        joint3=ca.Function("joint3", [q], [joint3], ["q"], ["joint3"]),
    )


@functools.lru_cache(maxsize=None)
def derive_potential_function() -> ca.Function:
    """V(q, mL) as a CasADi function, from the sympy potential energy."""
    s = symbols()
    q = ca.SX.sym("q", 3)
    ml = ca.SX.sym("mL")
    v = _to_casadi(sp.Matrix([potential_energy()]), [q[i] for i in range(3)] + [ml], list(s.q) + [s.load])
    return ca.Function("V", [q, ml], [v])


def eq2_exact(m11: sp.Expr) -> dict[str, sp.Expr]:
    """The four combinations of the constants of eq. 2 that M11 determines, read off the symbolic
    M11 (with TR8's sums of cosines): the coefficients of cos(2 q2 + 2 q3), cos q3 and cos 2 q2
    are -(c1 - c4)/2, c2/2 and -(c3 - c5)/2, and c4 + c5 + c6 = M11(q = 0)."""
    sym = symbols()
    q2, q3 = sym.q[1], sym.q[2]
    return {
        "c1 - c4": -2 * m11.coeff(sp.cos(2 * q2 + 2 * q3)),
        "c2": 2 * m11.coeff(sp.cos(q3)),
        "c3 - c5": -2 * m11.coeff(sp.cos(2 * q2)),
        "c4 + c5 + c6": m11.subs({q: 0 for q in sym.q}),
    }


def eq2_remainder(m11: sp.Expr) -> sp.Expr:
    """M11 minus eq. 2 rebuilt from :func:`eq2_exact` (choosing c4 = c5 = 0): zero exactly when M11
    has the structure of eq. 2."""
    sym = symbols()
    q2, q3 = sym.q[1], sym.q[2]
    c = eq2_exact(m11)
    rebuilt = (c["c1 - c4"] * sp.sin(q2 + q3) ** 2 + c["c2"] * sp.sin(q2 + q3) * sp.sin(q2)
               + c["c3 - c5"] * sp.sin(q2) ** 2 + c["c4 + c5 + c6"])
    return trig_normal(m11 - rebuilt)
