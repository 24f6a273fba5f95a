"""The structure hypotheses of the hybrid method (:func:`r3lib.hybrid.solve`): the readings of a
collocation solution that ``solve`` tries in turn on each mesh, each accepted only when Newton
converges and the verification passes."""
from __future__ import annotations

from dataclasses import replace

from .grid_runs import BRIDGING_TOLERANCES, Tolerances

ANGLE_ARC_TOLERANCES = replace(Tolerances(), angle_touch=1)
"""The second hypothesis on a short run of q_i on its angle bound (minimum time): the default
reader takes up to ``Tolerances.angle_touch`` grid points on the bound for a touch point (tried
first), this one any run of two or more points for an angle-bound arc.  The verification decides."""

CRUISE_SWITCHING = 0.02
"""The reader's cruise test (``Tolerances.cruise``): on a velocity-bound arc of joint c the other
joints' switching function estimates stay below this share of their largest magnitude
(:mod:`r3lib.indirect.cruise`: on a cruise they vanish; on the maneuvers met they are below 0.5 %
there, and above 5 % where a neighbour is on a bang arc)."""

CRUISE_TOLERANCES = tuple(replace(tol, cruise=CRUISE_SWITCHING) for tol in (Tolerances(), BRIDGING_TOLERANCES))
"""The default and the bridging reader with long velocity-bound arcs whose neighbours' switching
functions vanish read as cruises (:mod:`r3lib.indirect.cruise`)."""

CRUISE_NOISY_SWITCHING = 0.15
"""The reader's cruise test once more, looser: on a long cruise the collocation's switching function
estimates of the free joints are noisy (up to 10 % of their largest magnitude over a 1.6 s cruise
of ``benchmarks/maneuvers.py``, maneuver 42, with no consistent sign against their ringing
controls).  Tried after every other hypothesis of a mesh; the verification judges."""

HELD_TOLERANCES = tuple(replace(tol, held=True) for tol in (Tolerances(), BRIDGING_TOLERANCES))
"""The default and the bridging reader with velocity-bound runs on which the joint's own control is
saturated read as held arcs (:mod:`r3lib.indirect.held`)."""

READER_TOLERANCES = (Tolerances(), BRIDGING_TOLERANCES, *CRUISE_TOLERANCES, ANGLE_ARC_TOLERANCES,
                     *(replace(tol, cruise=CRUISE_NOISY_SWITCHING) for tol in (Tolerances(), BRIDGING_TOLERANCES)),
                     *HELD_TOLERANCES)
"""The structure hypotheses tried on every mesh, in order: the default reader, then the one that
bridges Remark 4's oscillations of qd on a velocity-bound arc, then both with cruises, then short
angle-bound runs read as arcs, then cruises read with the looser :data:`CRUISE_NOISY_SWITCHING`,
then held velocity bounds (a hypothesis that reads the same arcs as an earlier one is not tried
again).  Reading two unsaturated
grid points between opposite bounds as one switch certified none more of the 60 of
``benchmarks/maneuvers.py`` (0.2.10, tried and removed)."""

FREE_BOUNDS_TOLERANCES = tuple(replace(tol, free_bounds=True) for tol in CRUISE_TOLERANCES)
"""Tried on the last mesh of a minimum time only, before the singular hypotheses: the cruise readers
with the free joints' own velocity bounds read as long cruises allow (``Tolerances.free_bounds``).
On every mesh they certified a worse extremal of maneuver 46 of ``benchmarks/maneuvers.py``."""

SINGULAR_CONTROL_TOLERANCE = 1e-2
"""Relative distance to u_max that the first singular hypothesis counts as saturated.  Where a
joint barely affects tf its switching function is small (a few percent of the others' at most)
and IPOPT's barrier keeps its bang control about mu / |W| inside the bound (0.3 to 0.4 % on the
maneuver of chapter 5), which the default 1e-3 reads as a singular arc."""

SINGULAR_TOLERANCES = tuple(replace(tol, singular=True, control=c, cruise=cruise)
                            for cruise in (0.0, CRUISE_SWITCHING) for tol in (Tolerances(), BRIDGING_TOLERANCES)
                            for c in (SINGULAR_CONTROL_TOLERANCE, tol.control))
"""Hypotheses tried on the last mesh where a minimum-time control lies between its bounds: the
default and the bridging reader with such runs read as singular arcs, bang arcs first read
with :data:`SINGULAR_CONTROL_TOLERANCE`, then with the default; then the same with cruises
(singular arcs outside them)."""
