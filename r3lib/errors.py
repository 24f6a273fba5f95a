"""Exceptions of r3lib."""
from __future__ import annotations


class ConvergenceError(RuntimeError):
    """A solver did not converge; ``diagnostics`` says how far it got.

    Raised instead of returning a trajectory that would look like a result.
    """

    def __init__(self, message: str, diagnostics: dict | None = None) -> None:
        super().__init__(message)
        self.diagnostics = dict(diagnostics or {})


class StructureError(ValueError):
    """A switching structure could not be read off, or is inconsistent.

    ``times`` (optional) are where in the motion the reader met what it could not
    classify: the hybrid method refines the collocation mesh there.
    """

    def __init__(self, message: str, times=()) -> None:
        super().__init__(message)
        self.times = tuple(float(v) for v in times)


class EmptyArcError(StructureError):
    """Newton shrank arcs of the structure to zero length; ``structure`` is the converged
    structure without them, to shoot again (None where they cannot be dropped)."""

    def __init__(self, message: str, structure=None) -> None:
        super().__init__(message)
        self.structure = structure
