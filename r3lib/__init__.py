"""r3lib: the Manutec r3 robot and the optimal control methods of von Stryk and Schlemmer (1993).

The packages follow the paper: :mod:`r3lib.model` (sec. 2), :mod:`r3lib.problem`
(eqs. 5-14), :mod:`r3lib.collocation` (sec. 3.3), :mod:`r3lib.indirect`
(secs. 3.1, 3.2, 3.4), :mod:`r3lib.hybrid` (sec. 3.4, Fig. 2), then
:mod:`r3lib.studies` (Table 3, the trade-off, J3) and :mod:`r3lib.plots`.
The names below are what a reader imports in the chapters; the hybrid method itself is
:func:`r3lib.hybrid.hybrid`.
"""
from .collocation import CollocationSolution, refine, solve_collocation
from .errors import ConvergenceError, StructureError
from .hybrid import HybridResult
from .indirect import ShootingSolution, Structure, read_structure, shoot, solve_switching_times
from .model import Robot
from .problem import Problem
from .version import __version__

__all__ = ["CollocationSolution", "ConvergenceError", "HybridResult", "Problem", "Robot", "ShootingSolution",
           "Structure", "StructureError", "read_structure", "refine", "shoot", "solve_collocation",
           "solve_switching_times", "__version__"]
