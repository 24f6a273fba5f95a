"""The CasADi functions of the model, as one record (the derivation builds it, the cache stores it)."""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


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


MODEL_FUNCTION_NAMES = ("M", "chi_d", "chi_g", "qdd", "tip", "joint3")
"""The CasADi names of the fields of :class:`ModelFunctions`, in order."""
