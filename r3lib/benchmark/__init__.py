"""The benchmark set of r3book (issue 14) and a checker for trajectories of other solvers.

* :mod:`~r3lib.benchmark.cases`: the cases (the paper's four motions of Table 3 and the
  certified non-paper maneuvers), computed by r3lib's methods;
* :mod:`~r3lib.benchmark.export`: ``python -m r3lib export DIR`` writes them as JSON and CSV;
* :mod:`~r3lib.benchmark.submission`, :mod:`~r3lib.benchmark.simulate`,
  :mod:`~r3lib.benchmark.check`: ``python -m r3lib check FILE --case NAME`` reads a trajectory,
  integrates its controls with the model and reports bounds, terminal error, objective and gap.
"""
from .check import TOLERANCES, check_against, check_file, format_report
from .submission import DEFAULT_SET, CheckInputError

__all__ = ["TOLERANCES", "DEFAULT_SET", "CheckInputError", "check_against", "check_file", "format_report"]
# r3lib.benchmark.export (the cases, computed by the studies) is imported where it is used
