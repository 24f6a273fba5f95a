"""The model's numeric functions: CasADi functions of eqs. 1-4 and 12-14, and :class:`Robot`.

The sympy derivation of :mod:`r3lib.model.derivation` is turned once into CasADi
SX functions that serve the numerics (and CasADi's automatic differentiation)
everywhere else, with the load mass as a parameter.  Derive once (issue 16): the
functions are serialized into the disk cache of :mod:`r3lib.codecache`, keyed by
the body data, the r3lib and CasADi versions and the derivation's source
(:func:`model_key`), so the solvers load them in milliseconds and sympy is
imported only when a derivation is shown or the key changes.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, fields
from pathlib import Path

import casadi as ca
import numpy as np

from .. import codecache
from ..version import __version__
from . import body_data as rb
from .functions import MODEL_FUNCTION_NAMES, ModelFunctions


MODEL_CACHE_NAME = "r3_model"
"""File name stem of the serialized model in :func:`r3lib.codecache.cache_dir`."""


def body_data_text() -> str:
    """Every constant of :mod:`r3lib.model.body_data` (masses, centres of mass, inertias, gears, bounds), as text."""
    return "\n".join(f"{name} = {getattr(rb, name)!r}" for name in sorted(dir(rb)) if name.isupper())


def model_key() -> str:
    """Cache key of the derived model: a hash of the body data, the r3lib and CasADi versions and
    the source of the derivation (so an edited derivation is derived anew too)."""
    source = (Path(__file__).parent / "derivation.py").read_text(encoding="utf-8")
    return codecache.digest(body_data_text(), __version__, ca.__version__, source)


def _derived_list() -> list[ca.Function]:
    """The derived model functions and V(q, mL), as the list that is serialized (imports sympy)."""
    from . import derivation

    f = derivation.derive_casadi_functions()
    return [getattr(f, fld.name) for fld in fields(f)] + [derivation.derive_potential_function()]


@functools.lru_cache(maxsize=None)
def _cached_model() -> dict[str, ca.Function]:
    return {f.name(): f for f in codecache.cached_functions(MODEL_CACHE_NAME, model_key(), _derived_list)}


@functools.lru_cache(maxsize=None)
def casadi_functions() -> ModelFunctions:
    """The CasADi functions of the model, once per process: from the disk cache when the key
    matches (milliseconds), else derived with sympy (seconds) and saved."""
    funs = _cached_model()
    return ModelFunctions(**{fld.name: funs[name] for fld, name in zip(fields(ModelFunctions), MODEL_FUNCTION_NAMES)})


def _potential_function() -> ca.Function:
    """V(q, mL) as a CasADi function, from the cache."""
    return _cached_model()["V"]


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

    def ode(self, objective: str = "time", weights: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> ca.Function:
        """Right-hand side f(x, u) of eqs. 13-14, x = (q, qd, x7).

        x7' = 0 for J1 ('time'), sum u_i^2 for J2 ('energy', or sum w_i u_i^2 with
        ``weights``), sum (qd_i u_i)^2 for J3 ('power').
        """
        return _ode_function(self.load, objective, tuple(float(w) for w in weights))


def integrand(objective: str, qd, u, weights: tuple[float, float, float] = (1.0, 1.0, 1.0)):
    """The running cost x7' of eq. 14 for an objective name (CasADi or numpy); ``weights`` weigh
    the joints' terms of the energy (sum w_i u_i^2, for a regularization of some joints only)."""
    if objective == "time":
        return 0 * u[0]
    if objective == "energy":
        return weights[0] * u[0] ** 2 + weights[1] * u[1] ** 2 + weights[2] * u[2] ** 2
    if objective == "power":
        return (qd[0] * u[0]) ** 2 + (qd[1] * u[1]) ** 2 + (qd[2] * u[2]) ** 2
    raise ValueError(f"unknown objective {objective!r}: expected 'time' (J1), 'energy' (J2) or 'power' (J3)")


@functools.lru_cache(maxsize=None)
def _ode_function(load: float, objective: str, weights: tuple[float, float, float]) -> ca.Function:
    f = casadi_functions()
    x = ca.SX.sym("x", 7)
    u = ca.SX.sym("u", 3)
    q, qd = x[0:3], x[3:6]
    rhs = ca.vertcat(qd, f.qdd(q, qd, u, load), integrand(objective, qd, u, weights))
    return ca.Function(f"r3_ode_{objective}", [x, u], [rhs], ["x", "u"], ["xdot"])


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


@dataclass
class Eq2Check:
    """The eq. 2 check of one load: exact combinations, their least-squares fit, the symbolic remainder."""

    load: float
    exact: dict[str, float]
    fit: Eq2Fit
    remainder: object  # a sympy expression, zero when M11 has eq. 2's structure

    @property
    def largest_gap(self) -> float:
        """Largest |fit - exact| over the four combinations."""
        return max(abs(self.fit.combinations[k] - v) for k, v in self.exact.items())


def eq2_check(load: float, q_samples) -> Eq2Check:
    """Check eq. 2 for one load: the symbolic M11 against its structure, and a least-squares fit of
    the constants at the sample poses against the exact combinations."""
    from . import derivation  # sympy: the reader's path

    m11 = derivation.mass_matrix_symbolic()[0, 0].subs(derivation.symbols().load, derivation.sp.nsimplify(load))
    exact = {k: float(v) for k, v in derivation.eq2_exact(m11).items()}
    return Eq2Check(load, exact, fit_eq2_coefficients(Robot(load), q_samples), derivation.eq2_remainder(m11))
