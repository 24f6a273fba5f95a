"""The model's numeric functions: CasADi functions of eqs. 1-4 and 12-14, and :class:`Robot`.

The sympy derivation of :mod:`r3lib.model.derivation` is turned once into CasADi
SX functions that serve the numerics (and CasADi's automatic differentiation)
everywhere else, with the load mass as a parameter.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy as sp

from . import body_data as rb
from .body_data import drive_matrix
from .derivation import (coriolis_symbolic, gravity_symbolic, kinematics, mass_matrix_symbolic, potential_energy, symbols,
                         trig_normal)

_CASADI_MODULES = [{"sin": ca.sin, "cos": ca.cos, "ImmutableDenseMatrix": ca.blockcat}, "math"]


def _to_casadi(expr: sp.Matrix, args: list, arg_syms: list) -> ca.SX:
    fun = sp.lambdify(arg_syms, expr.tolist(), modules=_CASADI_MODULES, cse=True)
    rows = fun(*args)
    return ca.vertcat(*[ca.horzcat(*row) for row in rows])


@dataclass(frozen=True)
class ModelFunctions:
    """CasADi functions of the model, with the load mass as a parameter.

    ``mass_matrix(q, mL)``, ``coriolis(q, qd, mL)``, ``gravity(q, mL)``,
    ``qdd(q, qd, u, mL)``, ``tip(q)`` (load point in base coordinates).
    """

    mass_matrix: ca.Function
    coriolis: ca.Function
    gravity: ca.Function
    qdd: ca.Function
    tip: ca.Function
    joint3: ca.Function


@functools.lru_cache(maxsize=None)
def casadi_functions() -> ModelFunctions:
    """Turn the sympy derivation into CasADi SX functions (done once per process)."""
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


def _vector3(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"{name} must be an array of 3 numbers (one per joint), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


class Robot:
    """The Manutec r3 (first three joints) carrying a point load of ``load`` kg.

    ``Robot(load=0.0)`` is the paper's case.  Numeric methods take and return
    numpy arrays; :meth:`ode` gives the CasADi right-hand side of the first
    order system (eqs. 12-14).
    """

    def __init__(self, load: float = 0.0) -> None:
        self.load = rb.check_load(load)
        self._f = casadi_functions()

    def __repr__(self) -> str:
        return f"Robot(load={self.load:g})"

    # numeric evaluation ---------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """M(q), the symmetric positive definite 3x3 matrix of eq. 1 [kg m^2]."""
        return np.array(self._f.mass_matrix(_vector3("q", q), self.load))

    def coriolis(self, q, qd) -> np.ndarray:
        """chi_d(q, qd) of eq. 3 [Nm]."""
        return np.array(self._f.coriolis(_vector3("q", q), _vector3("qd", qd), self.load)).ravel()

    def gravity(self, q) -> np.ndarray:
        """chi_g(q) [Nm]."""
        return np.array(self._f.gravity(_vector3("q", q), self.load)).ravel()

    def qdd(self, q, qd, u) -> np.ndarray:
        """Angular accelerations M^-1 (D u + chi_d + chi_g) [rad/s^2]; u in volts."""
        return np.array(self._f.qdd(_vector3("q", q), _vector3("qd", qd), _vector3("u", u), self.load)).ravel()

    def kinetic_energy(self, q, qd) -> float:
        qd = _vector3("qd", qd)
        return float(0.5 * qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q) -> float:
        """V(q) up to a constant (zero at the height of joint 2)."""
        return float(_potential_function()(_vector3("q", q), self.load))

    def tip_position(self, q) -> np.ndarray:
        """Position of the load point (tool tip) in base coordinates [m]."""
        return np.array(self._f.tip(_vector3("q", q))).ravel()

    def elbow_position(self, q) -> np.ndarray:
        """Position of joint 3 in base coordinates [m]."""
        return np.array(self._f.joint3(_vector3("q", q))).ravel()

    # symbolic (CasADi) forms ------------------------------------------------
    def qdd_expr(self, q, qd, u):
        """qdd as a CasADi expression of CasADi q, qd, u (for use inside NLPs and ODEs)."""
        return self._f.qdd(q, qd, u, self.load)

    def ode(self, objective: str = "time") -> ca.Function:
        """Right-hand side f(x, u) of eqs. 13-14, x = (q, qd, x7).

        x7' = 0 for J1 ('time'), sum u_i^2 for J2 ('energy'),
        sum (qd_i u_i)^2 for J3 ('power').
        """
        return _ode_function(self.load, objective)


def integrand(objective: str, qd, u):
    """The running cost x7' of eq. 14 for an objective name (CasADi or numpy)."""
    if objective == "time":
        return 0 * u[0]
    if objective == "energy":
        return u[0] ** 2 + u[1] ** 2 + u[2] ** 2
    if objective == "power":
        return (qd[0] * u[0]) ** 2 + (qd[1] * u[1]) ** 2 + (qd[2] * u[2]) ** 2
    raise ValueError(f"unknown objective {objective!r}: expected 'time' (J1), 'energy' (J2) or 'power' (J3)")


@functools.lru_cache(maxsize=None)
def _ode_function(load: float, objective: str) -> ca.Function:
    f = casadi_functions()
    x = ca.SX.sym("x", 7)
    u = ca.SX.sym("u", 3)
    q, qd = x[0:3], x[3:6]
    rhs = ca.vertcat(qd, f.qdd(q, qd, u, load), integrand(objective, qd, u))
    return ca.Function(f"r3_ode_{objective}", [x, u], [rhs], ["x", "u"], ["xdot"])


@functools.lru_cache(maxsize=None)
def _potential_function() -> ca.Function:
    s = symbols()
    q = ca.SX.sym("q", 3)
    ml = ca.SX.sym("mL")
    v = _to_casadi(sp.Matrix([potential_energy()]), [q[i] for i in range(3)] + [ml], list(s.q) + [s.load])
    return ca.Function("V", [q, ml], [v])


@dataclass(frozen=True)
class Eq2Fit:
    """Least-squares fit of M11 to the paper's eq. 2.

    ``coefficients`` are the minimum-norm c1..c6 (not unique, since
    sin^2 + cos^2 = 1 twice); ``combinations`` are the four that are
    determined; ``residual`` is the largest fit error at the sample points.
    """

    coefficients: np.ndarray
    combinations: dict[str, float]
    residual: float


def eq2_basis(q) -> np.ndarray:
    """The six functions of eq. 2 at the rows of q (angles q2, q3 used)."""
    q = np.atleast_2d(q)
    s23, s2 = np.sin(q[:, 1] + q[:, 2]), np.sin(q[:, 1])
    c23, c2 = np.cos(q[:, 1] + q[:, 2]), np.cos(q[:, 1])
    return np.column_stack([s23**2, s23 * s2, s2**2, c23**2, c2**2, np.ones(len(q))])


def fit_eq2_coefficients(robot: Robot, q_samples) -> Eq2Fit:
    """Fit M11(q) = c1 sin^2(q2+q3) + c2 sin(q2+q3) sin q2 + c3 sin^2 q2
    + c4 cos^2(q2+q3) + c5 cos^2 q2 + c6 (eq. 2) at sample poses."""
    q_samples = np.atleast_2d(q_samples)
    basis = eq2_basis(q_samples)
    m11 = np.array([robot.mass_matrix(q)[0, 0] for q in q_samples])
    c, *_ = np.linalg.lstsq(basis, m11, rcond=None)
    combos = {
        "c1 - c4": c[0] - c[3],
        "c2": c[1],
        "c3 - c5": c[2] - c[4],
        "c4 + c5 + c6": c[3] + c[4] + c[5],
    }
    return Eq2Fit(c, combos, float(np.abs(basis @ c - m11).max()))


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


@dataclass
class Eq2Check:
    """The eq. 2 check of one load: exact combinations, their least-squares fit, the symbolic remainder."""

    load: float
    exact: dict[str, float]
    fit: Eq2Fit
    remainder: sp.Expr

    @property
    def largest_gap(self) -> float:
        """Largest |fit - exact| over the four combinations."""
        return max(abs(self.fit.combinations[k] - v) for k, v in self.exact.items())


def eq2_check(load: float, q_samples) -> Eq2Check:
    """Check eq. 2 for one load: the symbolic M11 against its structure, and a least-squares fit of
    the constants at the sample poses against the exact combinations."""
    m11 = mass_matrix_symbolic()[0, 0].subs(symbols().load, sp.nsimplify(load))
    exact = {k: float(v) for k, v in eq2_exact(m11).items()}
    return Eq2Check(load, exact, fit_eq2_coefficients(Robot(load), q_samples), eq2_remainder(m11))
