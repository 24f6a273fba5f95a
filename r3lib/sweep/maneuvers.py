"""The maneuvers of a sweep (issue 13): seeded random rest-to-rest motions, a slice of targets, a user's CSV.

A :class:`Maneuver` is the input of one solve: q0, qf [rad], the load [kg] and
u_max [V]; its :meth:`~Maneuver.key` (with the objective and the r3lib version)
names its row in the result store.  Values are kept as floats that survive a
round trip through CSV text (``repr``), so that a key computed from a file is
the key computed from the drawn numbers.
"""
from __future__ import annotations

import csv
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model import Q_MAX, U_MAX
from ..problem import PAPER_Q0, PAPER_QF, Problem
from ..version import __version__

INPUT_COLUMNS = ("q0_1", "q0_2", "q0_3", "qf_1", "qf_2", "qf_3", "load", "umax")
"""The columns of a maneuvers CSV (``--maneuvers FILE``), in this order in the results."""

LOAD_RANGE = (0.0, 15.0)
"""Loads of the random maneuvers [kg], uniform (the model's admissible range)."""

DECIMALS = 4
"""Random angles are rounded to this many decimals [rad] (loads to 2 [kg])."""


@dataclass(frozen=True)
class Maneuver:
    """One rest-to-rest motion: start and target angles [rad], load [kg], control bound [V]."""

    q0: tuple[float, float, float]
    qf: tuple[float, float, float]
    load: float = 0.0
    umax: float = U_MAX

    def problem(self, objective: str = "time", tf: float | None = None) -> Problem:
        """The :class:`Problem` of this maneuver (raises ValueError for inadmissible values)."""
        return Problem(self.q0, self.qf, objective=objective, tf=tf, load=self.load, umax=self.umax)

    def as_row(self) -> dict[str, float]:
        """The input columns of a results row."""
        return dict(zip(INPUT_COLUMNS, (*self.q0, *self.qf, self.load, self.umax)))

    def key(self, objective: str, version: str = __version__) -> str:
        """A hash of the inputs, the objective and the r3lib version: the row's name in the store."""
        text = json.dumps([list(self.q0), list(self.qf), self.load, self.umax, objective, version])
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _draw_angles(rng: np.random.Generator) -> tuple[float, float, float]:
    """Angles uniform within the bounds of eq. 10, rounded, strictly inside them."""
    bound = np.array(Q_MAX)
    q = np.round(rng.uniform(-bound, bound), DECIMALS)
    inside = bound - 10.0 ** -DECIMALS
    return tuple(float(v) for v in np.clip(q, -inside, inside))


def random_maneuvers(count: int, seed: int, umax: float = U_MAX) -> list[Maneuver]:
    """``count`` seeded random maneuvers: q0 and qf uniform within the angle bounds, loads uniform
    in 0 to 15 kg, the control bound ``umax``.  The first k of a seed are the same for every count."""
    if count < 0:
        raise ValueError(f"--count must be a non-negative number of maneuvers, got {count}")
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        q0, qf = _draw_angles(rng), _draw_angles(rng)
        load = float(np.clip(round(float(rng.uniform(*LOAD_RANGE)), 2), *LOAD_RANGE))
        out.append(Maneuver(q0, qf, load, float(umax)))
    return out


def slice_maneuvers(n1: int, n2: int, margin: float = 0.05) -> list[Maneuver]:
    """A 2-D slice of the workspace: from the paper's start q0 (eq. 27) to the targets on an
    ``n1`` x ``n2`` grid of (q1, q2) within the angle bounds (``margin`` of each bound left out),
    q3 = the paper's target, load 0, u_max 7.5 V."""
    q1 = np.round(np.linspace(-1, 1, n1) * Q_MAX[0] * (1 - margin), DECIMALS)
    q2 = np.round(np.linspace(-1, 1, n2) * Q_MAX[1] * (1 - margin), DECIMALS)
    return [Maneuver(PAPER_Q0, (float(a), float(b), PAPER_QF[2])) for a in q1 for b in q2]


def write_maneuvers(maneuvers: list[Maneuver], path: str | Path) -> None:
    """Write maneuvers as a CSV that ``--maneuvers`` reads."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(INPUT_COLUMNS)
        for m in maneuvers:
            writer.writerow([repr(v) for v in m.as_row().values()])


def _parse_row(values: dict[str, str], line: int) -> Maneuver:
    """One CSV row as a Maneuver; ValueError naming the line for a bad value."""
    try:
        x = {k: float(values[k]) for k in INPUT_COLUMNS}
    except (TypeError, ValueError):
        raise ValueError(f"line {line}: every one of {', '.join(INPUT_COLUMNS)} must be a number, "
                         f"got {dict((k, values.get(k)) for k in INPUT_COLUMNS)}") from None
    m = Maneuver((x["q0_1"], x["q0_2"], x["q0_3"]), (x["qf_1"], x["qf_2"], x["qf_3"]), x["load"], x["umax"])
    try:
        m.problem()
    except ValueError as err:
        raise ValueError(f"line {line}: {err}") from None
    return m


def read_maneuvers(path: str | Path) -> list[Maneuver]:
    """Read a maneuvers CSV (header with the columns of :data:`INPUT_COLUMNS`, any order, more
    columns ignored).  Raises ValueError naming the file and line for a missing file, a missing
    column, a non-number, or a maneuver that violates a bound or has a load outside 0 to 15 kg."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"--maneuvers {path}: cannot be read ({err})") from None
    reader = csv.DictReader(text.splitlines())
    missing = [c for c in INPUT_COLUMNS if c not in (reader.fieldnames or [])]
    if missing:
        raise ValueError(f"--maneuvers {path}: the header lacks {', '.join(missing)} "
                         f"(expected the columns {','.join(INPUT_COLUMNS)})")
    try:
        out = [_parse_row(row, k + 2) for k, row in enumerate(reader)]
    except ValueError as err:
        raise ValueError(f"--maneuvers {path}, {err}") from None
    if not out:
        raise ValueError(f"--maneuvers {path}: no maneuvers after the header")
    return out
