"""The numbers printed in von Stryk and Schlemmer (1993), for side-by-side tables.

This is the only place where the paper's results appear in r3lib: solver code
never reads them.  Chapters and tests compare what r3lib computes with these.
"""
from __future__ import annotations

TABLE1_COLLOCATION = (
    # NGRID, NY, NLEQ, NITER, NZJAC [%], CPU-Sec (SPARC station 2), tf [s]
    (7, 58, 42, 162, 33.3, 75, 0.56901402),
    (13, 118, 84, 6, 17.1, 43, 0.49689417),
    (21, 198, 140, 9, 10.4, 145, 0.49574811),
    (47, 458, 322, 6, 4.5, 960, 0.49521483),
    (81, 798, 560, 6, 2.6, 5248, 0.49523283),
)
"""Table 1, DIRCOL rows: convergence history of the state-constrained minimum-time motion."""

TABLE1_COLUMNS = ("NGRID", "NY", "NLEQ", "NITER", "NZJAC", "CPU-Sec", "tf")

TABLE1_SHOOTING = {"NDEQ": 19, "NKNOT": 15, "NS": 8, "NITER": 14, "CPU-Sec": 393, "tf": 0.49518904}
"""Table 1, BNDSCO row (multiple shooting)."""

TABLE2_ESTIMATED = (0.0495, 0.1114, 0.1733, 0.2538, 0.330, 0.359, 0.390, 0.464)
"""Table 2: switching points estimated from the 81-point collocation solution [s]."""

TABLE2_FINAL = (0.04248, 0.10585, 0.16965, 0.25243, 0.3289, 0.3556, 0.3919, 0.4638)
"""Table 2: final switching points of the multiple shooting solution [s]."""

TABLE3 = {
    # trajectory: (tf, integral sum u^2, integral sum (qd u)^2)
    "state constrained minimum time": (0.49518904, 51.351466, 248.56509),
    "unconstrained minimum time": (0.44551780, 75.179701, 906.30989),
    "minimum energy": (0.53000000, 20.404247, 43.089470),
    "minimum power": (0.53000000, 28.057499, 35.911668),
}
"""Table 3: comparison of the four motions (multiple shooting, except minimum power)."""

TABLE3_OPTIMA = {
    "state constrained minimum time": "tf",
    "unconstrained minimum time": "tf",
    "minimum energy": "energy",
    "minimum power": "power",
}
"""Which entry of each Table 3 row is the optimal value (marked * in the paper)."""

TABLE3_COLLOCATION_DIGITS = {
    "state constrained minimum time": ("tf", "0.495"),
    "minimum energy": ("energy", "20.4042"),
}
"""Digits the paper underlines as correct in its direct collocation result."""

MANEUVER = {"q0": (0.0, -1.5, 0.0), "qf": (1.0, -1.95, 1.0), "load": 0.0}
"""The paper's quarter rotation, eq. 27."""

ENERGY_TF = 0.53
"""The prescribed final time of the minimum-energy and minimum-power motions [s]."""
