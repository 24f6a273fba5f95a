"""Tables for the chapters: markdown that the book renders and nbval compares as text."""
from __future__ import annotations

import math

from IPython.display import Markdown
from tabulate import tabulate


def _escaped(cell):
    """A text cell with its pipes escaped (a bare '|' would split the markdown cell); other cells as given."""
    return cell.replace("|", r"\|") if isinstance(cell, str) else cell


def table(rows, headers, floatfmt: str = "g") -> Markdown:
    """A GitHub-style markdown table of ``rows`` under ``headers`` (cells kept as given, no number
    parsing; '|' in a text cell, as in 'max |W|', is escaped)."""
    rows = [[_escaped(c) for c in row] for row in rows]
    headers = [_escaped(h) for h in headers]
    return Markdown(tabulate(rows, headers=headers, tablefmt="github", floatfmt=floatfmt, disable_numparse=True))


def magnitude(value: float, floor: float | None = None) -> str:
    """An upper bound 10^k of a small number, '< 1e-12' (stable text for residuals at rounding level).

    With ``floor`` (a power of ten) every value below it reads '< floor': a round-off residual
    near a power of ten flips between two bounds from one run to the next, and the floor keeps
    such a table the same."""
    bound = decade_above(value, floor)
    return "0" if bound == 0 else f"< 1e{round(math.log10(bound))}"


def decade_above(value: float, floor: float | None = None) -> float:
    """The power of ten that :func:`magnitude` prints, as a number to glue: the smallest 10^k above
    |value| (``floor`` where |value| is below it; 0 for 0 without a floor)."""
    if floor is not None and abs(value) < floor:
        return floor
    return 0.0 if value == 0 else 10.0 ** (math.floor(math.log10(abs(value))) + 1)


def significant(value: float, digits: int) -> float:
    """``value`` rounded to ``digits`` significant digits, for a number glued into the prose or stored
    in an output that nbval compares: only the digits the computation determines, so that a machine
    whose rounding differs in the last digits of a result prints the same (0 stays 0)."""
    return 0.0 if value == 0 else float(f"{value:.{digits - 1}e}")

