"""The DFVLR model 2 of the Manutec r3, first three joints (paper sec. 2, eqs. 1-4, 12-14, Fig. 1).

* :mod:`~r3lib.model.body_data`: the body data, bounds (eqs. 9-11) and the drive matrix D;
* :mod:`~r3lib.model.derivation`: the Lagrange derivation of M, chi_d, chi_g with sympy;
* :mod:`~r3lib.model.robot`: the CasADi functions of the model and :class:`Robot`.
"""
from .body_data import Q_MAX, QD_MAX, U_MAX, check_load, drive_matrix
from .robot import Robot, casadi_functions, eq2_check, fit_eq2_coefficients, integrand

__all__ = ["Q_MAX", "QD_MAX", "U_MAX", "Robot", "casadi_functions", "check_load", "drive_matrix",
           "eq2_check", "fit_eq2_coefficients", "integrand"]
