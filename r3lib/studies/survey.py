"""The hybrid method on several maneuvers (chapter 4): one pass of sec. 3.4 each, refusals kept.

:func:`survey` runs collocation 7 -> 81, the structure reader and the multiple shooting of
:func:`r3lib.hybrid.hybrid` once per maneuver, and keeps a refusal of the reader or of the shooting
as that maneuver's :class:`ManeuverOutcome` instead of stopping.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..collocation import refine
from ..errors import StructureError
from ..hybrid import HybridResult, hybrid
from ..indirect import Structure, read_structure, without_failure_details
from ..problem import Problem


@dataclass
class ManeuverOutcome:
    """What the hybrid method made of one maneuver: the 81-point collocation tf, the structure it
    read (None if refused), the hybrid result (None if refused) and, if refused, the message."""

    name: str
    collocation_tf: float
    structure: Structure | None
    result: HybridResult | None
    refusal: str | None

    def row(self) -> tuple[str, str, str, str]:
        """(maneuver, collocation tf, structure, outcome) as text, for a table."""
        tf = f"{self.collocation_tf:.5f}"
        if self.structure is None:
            return self.name, tf, "refused", without_failure_details(self.refusal)
        if self.result is None:
            return self.name, tf, f"{self.structure.ns} points, shooting refused", without_failure_details(self.refusal)
        events = ", ".join(f"{e.kind[:2]}{e.joint}" for e in self.structure.events)
        r, gap = self.result, self.result.cross_check_gap()
        cross = "no cross-check (not square)" if gap is None else f"cross-check gap < 1e-9: {gap < 1e-9}"
        return (self.name, tf, f"{self.structure.ns} points: {events}",
                f"shooting tf = {r.tf:.8f}, verified: {r.shooting.verification['passed']}, {cross}")


def survey(cases: dict[str, Problem]) -> list[ManeuverOutcome]:
    """The hybrid method (sec. 3.4) on several maneuvers: collocation 7 -> 81, the structure read off
    the last grid, multiple shooting; a StructureError of the reader or of the shooting is kept as
    the maneuver's outcome instead of stopping the survey."""
    outcomes = []
    for name, problem in cases.items():
        sols = refine(problem)
        try:
            structure = read_structure(sols[-1])
        except StructureError as err:
            outcomes.append(ManeuverOutcome(name, sols[-1].tf, None, None, str(err)))
            continue
        try:
            result = hybrid(problem, collocation=sols, estimated=structure)
        except StructureError as err:
            outcomes.append(ManeuverOutcome(name, sols[-1].tf, structure, None, str(err)))
            continue
        outcomes.append(ManeuverOutcome(name, sols[-1].tf, structure, result, None))
    return outcomes
