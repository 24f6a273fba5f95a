"""A design study over the workspace (issue 13): many maneuvers solved on Dask, one results row each.

* :mod:`~r3lib.sweep.maneuvers`: seeded random maneuvers, a slice of targets, a user's CSV;
* :mod:`~r3lib.sweep.row`: one maneuver by the hybrid method as one row (tf, active velocity
  bounds, structure, sensitivities from the NLP multipliers);
* :mod:`~r3lib.sweep.store`: ``results.csv``, keyed, appended row by row, resumable;
* :mod:`~r3lib.sweep.run`: the Dask client (local cluster or a scheduler) and the sweep;
* :mod:`~r3lib.sweep.fd_check`: the sensitivities against finite differences.
"""
from . import fd_check
from .maneuvers import INPUT_COLUMNS, Maneuver, random_maneuvers, read_maneuvers, slice_maneuvers, write_maneuvers
from .row import ENERGY_STRETCH, solve_maneuver
from .run import SweepReport, dask_client, run_sweep
from .store import COLUMNS, RESULTS_FILE, ResultStore, load_results

__all__ = ["COLUMNS", "ENERGY_STRETCH", "INPUT_COLUMNS", "RESULTS_FILE", "Maneuver", "ResultStore", "SweepReport",
           "dask_client", "load_results", "random_maneuvers", "read_maneuvers", "run_sweep", "slice_maneuvers",
           "solve_maneuver", "write_maneuvers"]
