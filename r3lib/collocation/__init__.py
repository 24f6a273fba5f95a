"""Direct collocation as in DIRCOL (paper sec. 3.3, Table 1, Remarks 1-5).

* :mod:`~r3lib.collocation.transcription`: the generic Hermite-Simpson NLP of any CasADi ODE;
* :mod:`~r3lib.collocation.solve`: IPOPT/SQP on it, the adjoint estimates, the Hermite states;
* :mod:`~r3lib.collocation.dircol`: the robot's NLP, :func:`solve_collocation`, :func:`refine`;
* :mod:`~r3lib.collocation.diagnostics`: active bounds, oscillations, sparsity and multistart for the book.
"""
from .diagnostics import active_velocity_bounds, control_oscillation, dense_block_nonzeros, multistart
from .dircol import PAPER_GRIDS, CollocationSolution, NLPStats, refine, solve_collocation
from .solve import InfeasibleProblemError

__all__ = ["PAPER_GRIDS", "CollocationSolution", "InfeasibleProblemError", "NLPStats", "active_velocity_bounds",
           "control_oscillation", "dense_block_nonzeros", "multistart", "refine", "solve_collocation"]
