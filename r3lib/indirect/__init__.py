"""The indirect method (paper secs. 3.1, 3.2, 3.4): necessary conditions, switching structure, multiple shooting.

The layers, from the paper's equations up:

* :mod:`~r3lib.indirect.conditions` (sec. 3.1): Hamiltonian, adjoint equations,
  control laws per arc, junction conditions (BDD); :mod:`~r3lib.indirect.symbolic`
  shows them to the reader with sympy;
* :mod:`~r3lib.indirect.structure` (sec. 3.4): the switching structure and its
  reader (one reader for every objective);
* the multipoint BVP core (sec. 3.2): :mod:`~r3lib.indirect.integrators` (one
  CVODES factory), :mod:`~r3lib.indirect.bvp` (segments, nodes, matching and
  junction conditions), :mod:`~r3lib.indirect.newton` (one damped Newton),
  :mod:`~r3lib.indirect.guess` (the start from collocation),
  :mod:`~r3lib.indirect.trajectory` and :mod:`~r3lib.indirect.verification`
  (dense output and the certificate), :mod:`~r3lib.indirect.solution`
  (:func:`shoot`, :class:`ShootingSolution`);
* :mod:`~r3lib.indirect.clip_law`: the structure-free control law for J2 and J3
  on the same core;
* :mod:`~r3lib.indirect.cross_check`: the adjoint-free cross-check of a
  minimum-time structure.
"""
from .bvp import Layout, make_layout
from .clip_law import Junction, junctions, node_times, shoot_clipped
from .cross_check import CrossCheck, solve_switching_times
from .guess import collocation_adjoints
from .integrators import CvodesOptions
from .newton import NewtonOptions, NewtonRecord, without_failure_details
from .solution import ShootingSolution, shoot
from .reader import Tolerances, read_structure
from .structure import Arc, Event, Structure, Touch
from .trajectory import Trajectory
from .verification import VERIFICATION_TOLERANCES, verify

__all__ = ["Arc", "CrossCheck", "CvodesOptions", "Event", "Junction", "Layout", "NewtonOptions", "NewtonRecord",
           "ShootingSolution", "Structure", "Tolerances", "Touch", "Trajectory", "VERIFICATION_TOLERANCES",
           "collocation_adjoints", "junctions", "make_layout", "node_times", "read_structure", "shoot",
           "shoot_clipped", "solve_switching_times", "verify", "without_failure_details"]
