"""Reading and validating a trajectory to check, and the case it is checked against.

A trajectory is a CSV file with a header; the columns ``t,u1,u2,u3`` (s, V)
are required, ``q1..q3, qd1..qd3`` (rad, rad/s) are optional (the solver's
own states), other columns are ignored.  t starts at 0 and increases; two
rows with the same t mark a jump of the controls there (left and right
limit, as the benchmark set's own CSV files hold them at switching points).
Every violation raises :class:`CheckInputError` with a message that names
the row (and file line) or the column.
"""
from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REQUIRED_COLUMNS = ("t", "u1", "u2", "u3")
STATE_COLUMNS = ("q1", "q2", "q3", "qd1", "qd2", "qd3")

TF_TOLERANCE = 1e-9
"""A fixed-tf case (energy, power) accepts a final row time within this of its tf [s]."""

START_TOLERANCE = 1e-12
"""The first row must have |t| <= this [s]."""

DEFAULT_SET = "benchmark-set"
"""The set directory the checker reads when --set is not given (relative to the working directory)."""

SET_FORMAT_MAJOR = "1"
"""The major format version of the benchmark set this checker reads."""


class CheckInputError(ValueError):
    """Bad input to the checker: the message says what and where (CLI exit 2)."""


@dataclass(frozen=True)
class Submission:
    """A parsed trajectory: ``t`` (K,), ``u`` (K, 3), ``states`` {column: (K,)} for the optional
    state columns present, ``lines`` (K,) the file line of each row, ``ignored`` columns."""

    path: str
    t: np.ndarray
    u: np.ndarray
    states: dict
    lines: np.ndarray
    ignored: tuple[str, ...]

    def where(self, k: int) -> str:
        """'row k+1 (line L)' for the 0-based row index k."""
        return f"row {k + 1} (line {int(self.lines[k])})"


def _text(path: Path) -> str:
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise CheckInputError(f"cannot read {path}: {err.strerror}") from None
    if b"\0" in raw:
        raise CheckInputError(f"{path} is not a CSV file (it holds binary data)")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise CheckInputError(f"{path} is not a CSV file (not UTF-8 text)") from None


def _header(path: Path, header: list[str] | None) -> list[str]:
    if header is None:
        raise CheckInputError(f"{path} is empty: expected a CSV header with the columns {','.join(REQUIRED_COLUMNS)}")
    names = [h.strip() for h in header]
    if not set(REQUIRED_COLUMNS) & set(names):
        raise CheckInputError(f"{path} is not a CSV trajectory: its first line {','.join(header)[:80]!r} is not a "
                              f"header with the columns {','.join(REQUIRED_COLUMNS)}")
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise CheckInputError(f"missing column {', '.join(missing)} in {path} (the header has {','.join(names)}; "
                              f"required: {','.join(REQUIRED_COLUMNS)})")
    repeated = sorted({n for n in names if names.count(n) > 1 and n in REQUIRED_COLUMNS + STATE_COLUMNS})
    if repeated:
        raise CheckInputError(f"column {', '.join(repeated)} appears more than once in the header of {path}")
    return names


def _number(text: str, where: str, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise CheckInputError(f"{where}, column {column}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise CheckInputError(f"{where}, column {column}: {text.strip()} is not a finite number")
    return value


def read_submission(path) -> Submission:
    """Parse and validate the CSV file ``path`` (header, numbers; not yet the times against a case)."""
    path = Path(path)
    try:
        rows = list(csv.reader(io.StringIO(_text(path))))
    except csv.Error as err:
        raise CheckInputError(f"{path} is not a CSV file: {err}") from None
    names = _header(path, rows[0] if rows else None)
    used = [c for c in REQUIRED_COLUMNS + STATE_COLUMNS if c in names]
    col = {c: names.index(c) for c in used}
    values, lines = [], []
    for line, row in enumerate(rows[1:], start=2):
        if not row or all(not f.strip() for f in row):
            continue  # blank line
        where = f"row {len(values) + 1} (line {line})"
        if len(row) != len(names):
            raise CheckInputError(f"{where} has {len(row)} fields, the header has {len(names)}")
        values.append([_number(row[col[c]], where, c) for c in used])
        lines.append(line)
    if len(values) < 2:
        raise CheckInputError(f"{path} has {len(values)} data row(s): a trajectory needs at least two (t = 0 and t_f)")
    data = np.array(values)
    get = {c: data[:, i] for i, c in enumerate(used)}
    return Submission(str(path), get["t"], np.column_stack([get[c] for c in REQUIRED_COLUMNS[1:]]),
                      {c: get[c] for c in STATE_COLUMNS if c in get}, np.array(lines),
                      tuple(n for n in names if n not in used))


def check_times(sub: Submission, case: dict) -> None:
    """t starts at 0, never decreases, holds at most two rows per time (a jump), ends at the
    case's tf if it prescribes one (within :data:`TF_TOLERANCE`)."""
    t = sub.t
    if abs(t[0]) > START_TOLERANCE:
        raise CheckInputError(f"{sub.where(0)}, column t: the motion must start at t = 0, got t = {t[0]!r}")
    dt = np.diff(t)
    if np.any(dt < 0):
        k = int(np.flatnonzero(dt < 0)[0]) + 1
        raise CheckInputError(f"{sub.where(k)}, column t: t = {t[k]!r} is less than t = {t[k - 1]!r} of the row "
                              "before (t must increase)")
    triple = np.flatnonzero((dt[:-1] == 0) & (dt[1:] == 0))
    if len(triple):
        k = int(triple[0])
        raise CheckInputError(f"{sub.where(k)} to {sub.where(k + 2)}, column t: three rows with t = {t[k]!r}; a jump "
                              "of the controls is two rows with the same t (left and right limit)")
    if not t[-1] > 0:
        raise CheckInputError(f"column t: the final time t_f = {t[-1]!r} must be positive")
    tf = case["problem"]["tf"]
    if tf is not None and abs(t[-1] - tf) > TF_TOLERANCE:
        raise CheckInputError(f"{sub.where(len(t) - 1)}, column t: t_f = {t[-1]!r} does not match the prescribed "
                              f"tf = {tf:g} s of case {case['name']!r} (tolerance {TF_TOLERANCE:g} s)")


def load_case(set_dir, name: str) -> dict:
    """The case JSON ``name`` of the benchmark set in ``set_dir`` (written by ``python -m r3lib export``)."""
    folder = Path(set_dir)
    index_path = folder / "index.json"
    if not index_path.is_file():
        raise CheckInputError(f"no benchmark set in {folder}/ (no index.json): create it with "
                              f"'python -m r3lib export {folder}' or pass --set DIR")
    index = json.loads(index_path.read_text(encoding="utf-8"))
    if str(index.get("format_version", "")).split(".")[0] != SET_FORMAT_MAJOR:
        raise CheckInputError(f"{index_path} has format version {index.get('format_version')!r}; this checker reads "
                              f"{SET_FORMAT_MAJOR}.x: export the set again")
    names = [c["name"] for c in index["cases"]]
    if name not in names:
        raise CheckInputError(f"unknown case {name!r}: the set in {folder}/ has {', '.join(names)}")
    return json.loads((folder / f"{name}.json").read_text(encoding="utf-8"))
