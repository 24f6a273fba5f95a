"""The result store of a sweep: ``DIR/results.csv``, one row per maneuver, appended as results arrive.

The file starts with the header :data:`COLUMNS`; every row is written and
flushed on its own, so a killed sweep keeps every finished maneuver.  A rerun
reads the keys already there and skips them; a row with status ``lost`` (the
task never returned a row: Dask gave up on it, e.g. after its workers died)
is computed again, and the last row of a key is the one that counts.  A file
whose header is not :data:`COLUMNS`, or with a row of the wrong length before
its last line, is refused (ValueError) and left as it is; a last line without
its newline (a write cut off by a kill) is dropped and computed again.
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from .maneuvers import INPUT_COLUMNS

SENSITIVITY_COLUMNS = ("dtf_dvmax1", "dtf_dvmax2", "dtf_dvmax3", "dtf_dumax", "dtf_dload")
ACTIVE_COLUMNS = ("active_share_qd1", "active_share_qd2", "active_share_qd3")

COLUMNS = ("key", *INPUT_COLUMNS, "objective", "status", "certified", "tf", *ACTIVE_COLUMNS,
           *SENSITIVITY_COLUMNS, "objective_value", "J2", "t_min", "sensitivity_of", "sensitivity_grid",
           "active_source", "structure", "reason", "error", "seconds", "r3lib_version")
"""The columns of results.csv, in order."""

FLOAT_COLUMNS = (*INPUT_COLUMNS, "tf", *ACTIVE_COLUMNS, *SENSITIVITY_COLUMNS, "objective_value", "J2", "t_min",
                 "seconds")
STATUSES = ("certified", "uncertified", "failed", "lost")
RESULTS_FILE = "results.csv"


def _text(value) -> str:
    """A value as CSV text: floats with repr (they read back exactly), bools as true/false."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return "" if value is None else " ".join(str(value).splitlines())  # one line per row


class ResultStore:
    """``results.csv`` in a directory: the keys already done, and appending rows one by one."""

    def __init__(self, directory: str | Path) -> None:
        self.path = Path(directory) / RESULTS_FILE
        self.rows: dict[str, dict[str, str]] = {}
        if self.path.exists() and self.path.stat().st_size > 0:
            self._read()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.write_text(",".join(COLUMNS) + "\n", encoding="utf-8")

    def _read(self) -> None:
        """Read the existing rows; refuse a foreign or corrupt file; drop a cut-off last line."""
        raw = self.path.read_bytes()
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ValueError(f"{self.path}: not a results file of 'sweep' (not UTF-8 text); it was not changed, "
                             "move it away or choose another --out") from None
        lines = text.split("\n")
        header = lines[0].rstrip("\r")
        if header != ",".join(COLUMNS):
            raise ValueError(f"{self.path}: not a results file of this version of 'sweep' (header {header[:80]!r}, "
                             f"expected {','.join(COLUMNS[:4])},...); it was not changed, move it away or choose "
                             "another --out")
        complete = lines[1:-1]  # the part after the last newline is empty or a cut-off write
        for number, row in enumerate(csv.reader(io.StringIO("\n".join(complete))), start=2):
            if len(row) != len(COLUMNS) or row[COLUMNS.index("status")] not in STATUSES:
                raise ValueError(f"{self.path}, line {number}: a corrupt row ({len(row)} fields, "
                                 f"{len(COLUMNS)} expected); the file was not changed")
            self.rows[row[0]] = dict(zip(COLUMNS, row))
        if lines[-1]:
            with open(self.path, "r+b") as fh:
                fh.truncate(len(raw) - len(lines[-1].encode("utf-8")))

    def done(self, key: str) -> bool:
        """True when the key has a row that is not 'lost'."""
        return key in self.rows and self.rows[key]["status"] != "lost"

    def append(self, row: dict) -> None:
        """Write one row (missing columns empty) and flush it to the file."""
        unknown = set(row) - set(COLUMNS)
        if unknown:
            raise ValueError(f"unknown result columns {sorted(unknown)}")
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow([_text(row.get(c)) for c in COLUMNS])
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(buf.getvalue())
            fh.flush()
        self.rows[str(row["key"])] = {c: _text(row.get(c)) for c in COLUMNS}


def _typed(row: dict[str, str]) -> dict:
    """A stored row with numbers as floats (nan where empty) and ``certified`` as bool."""
    out = dict(row)
    for c in FLOAT_COLUMNS:
        out[c] = float(row[c]) if row[c] != "" else math.nan
    out["certified"] = row["certified"] == "true"
    out["sensitivity_grid"] = int(row["sensitivity_grid"]) if row["sensitivity_grid"] else 0
    return out


def load_results(path: str | Path) -> list[dict]:
    """The rows of a results.csv (a file or its directory), the last row of each key, typed."""
    path = Path(path)
    directory = path if path.is_dir() else path.parent
    if not (directory / RESULTS_FILE).is_file() or (path.is_file() and path.name != RESULTS_FILE):
        raise ValueError(f"{path}: no results file ({RESULTS_FILE}) there")
    return [_typed(r) for r in ResultStore(directory).rows.values()]
