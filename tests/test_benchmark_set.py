"""The benchmark set and its checker (issue 14): ``python -m r3lib export`` and ``check``.

One export (two of the paper's cases) into a temporary directory is shared by the module.
"""
import json

import numpy as np
import pytest

import r3lib
from r3lib import cli
from r3lib.benchmark import TOLERANCES, check_against
from r3lib.benchmark.cases import power_case
from r3lib.benchmark.export import CSV_COLUMNS, FORMAT_VERSION
from r3lib.benchmark.simulate import simulate
from r3lib.collocation import PAPER_GRIDS, refine
from r3lib.studies.table3 import ROWS, bang_bang_energy, row_problem

CASES = ("paper-time-unconstrained", "paper-energy")


@pytest.fixture(scope="module")
def bench_set(tmp_path_factory):
    folder = tmp_path_factory.mktemp("benchmark-set")
    assert cli.main(["export", str(folder), "--cases", ",".join(CASES)]) == 0
    return folder


def run_check(capsys, folder, csv_path, case, *extra):
    """``check`` through the CLI with a JSON report; returns (exit code, report or None, stdout, stderr)."""
    out = csv_path.parent / f"{csv_path.stem}-report.json"
    code = cli.main(["check", str(csv_path), "--case", case, "--set", str(folder), "--json", str(out), *extra])
    captured = capsys.readouterr()
    report = json.loads(out.read_text()) if out.exists() else None
    return code, report, captured.out, captured.err


def write_csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    return path


def load_case(folder, name):
    return json.loads((folder / f"{name}.json").read_text())


# --------------------------------------------------------------------------
# The set
# --------------------------------------------------------------------------


def test_export_writes_index_json_csv_and_readme(bench_set):
    index = json.loads((bench_set / "index.json").read_text())
    assert index["format_version"] == FORMAT_VERSION and index["r3lib_version"] == r3lib.__version__
    assert [c["name"] for c in index["cases"]] == list(CASES) and index["certified"] == list(CASES)
    readme = (bench_set / "README.md").read_text()
    for name in CASES:
        case = load_case(bench_set, name)
        assert case["certified"] and case["verification"]["passed"]
        assert {"problem", "tf", "objective_values", "structure", "switching_times", "multipliers",
                "verification", "r3lib_version", "format_version"} <= set(case)
        header = (bench_set / f"{name}.csv").read_text().splitlines()[0]
        assert header.split(",") == list(CSV_COLUMNS)
        assert f"`{name}`" in readme
    assert load_case(bench_set, "paper-energy")["problem"]["tf"] == 0.53
    assert load_case(bench_set, "paper-time-unconstrained")["problem"]["bounds"]["qd"] is None


def test_switching_points_are_row_pairs(bench_set):
    """Every switching time of the bang-bang motion appears as two rows (left and right limit), and
    only there: the controls jump between the two rows of a pair and nowhere else."""
    case = load_case(bench_set, "paper-time-unconstrained")
    data = np.loadtxt(bench_set / "paper-time-unconstrained.csv", delimiter=",", skiprows=1)
    pairs = np.flatnonzero(np.diff(data[:, 0]) == 0)
    np.testing.assert_allclose(data[pairs, 0], case["switching_times"], rtol=0, atol=1e-14)
    jumps = np.flatnonzero(np.any(np.diff(data[:, 7:10], axis=0) != 0, axis=1))
    np.testing.assert_array_equal(jumps, pairs)


def test_power_case_is_not_certified_and_says_why():
    """paper-power by collocation (here on three small grids, to keep the test short)."""
    case = power_case(PAPER_GRIDS[:3])
    assert not case.certified and "singular point" in case.facts["reason_not_certified"]
    assert case.facts["grid"] == PAPER_GRIDS[2] and case.adjoints.shape == (PAPER_GRIDS[2], 6)
    assert case.optimum == case.values["power"] and case.values["tf"] == 0.53


# --------------------------------------------------------------------------
# The checker on exact and on approximate solutions
# --------------------------------------------------------------------------


@pytest.mark.parametrize("controls", ["linear", "constant"])
def test_bang_bang_optimum_reproduced_to_integration_accuracy(bench_set, capsys, controls):
    """The unconstrained minimum-time controls are bang-bang, and the CSV has a row pair at every
    switch, so both readings of the rows are the exact control: the gap is 0 (t_f is read from the
    file), the terminal error is the integration error (certified 1e-10, the checker's CVODES 1e-12),
    and the integrals are 168.75 t_f and the shooting's J3."""
    case = load_case(bench_set, "paper-time-unconstrained")
    code, report, out, _ = run_check(capsys, bench_set, bench_set / "paper-time-unconstrained.csv",
                                     "paper-time-unconstrained", "--controls", controls)
    assert code == 0 and "feasible: yes" in out
    assert abs(report["gap"]) < 1e-15 and report["feasible"]
    assert report["terminal_error"] < 1e-9
    assert report["values"]["energy"] == pytest.approx(bang_bang_energy(case["tf"]), rel=1e-12)
    assert report["values"]["power"] == pytest.approx(case["objective_values"]["power"], rel=1e-9)
    assert max(v["max_abs"] for v in report["state_difference"].values()) < 1e-9
    assert report["max_bound_violation"]["qd"] is None and report["max_bound_violation"]["u"]["relative"] == 0


def test_smooth_optimum_gap_within_interpolation_error(bench_set, capsys):
    """The minimum-energy controls are smooth between the junctions (rows there), so reading them
    piecewise linearly between rows h ~ 4e-4 s apart errs by O(h^2): the terminal error is a few 1e-6
    and the gap, to first order insensitive to the controls at the optimum, stays below 1e-8."""
    code, report, _, _ = run_check(capsys, bench_set, bench_set / "paper-energy.csv", "paper-energy")
    assert code == 0 and report["feasible"]
    assert abs(report["gap"]) < 1e-8
    assert report["terminal_error"] < TOLERANCES["terminal_error"]
    assert set(report["ignored_columns"]) == {f"lambda{i}" for i in range(1, 7)}


def test_collocation_81_points_small_positive_gap(bench_set, capsys, tmp_path):
    """r3lib's 81-point collocation of the minimum-energy motion, integrated exactly with its
    piecewise-linear controls: feasible, with J2 about 9.9e-7 (relative) above the optimum.
    Read piecewise constant, the same rows miss x_f by more than 0.1 rad/s: infeasible."""
    sol = refine(row_problem(ROWS[2]))[-1]
    path = write_csv(tmp_path / "colloc81.csv", ("t", "u1", "u2", "u3", "q1", "q2", "q3", "qd1", "qd2", "qd3"),
                     np.column_stack([sol.t, sol.u, sol.x[:, :6]]).tolist())
    code, report, _, _ = run_check(capsys, bench_set, path, "paper-energy")
    assert code == 0 and report["feasible"]
    assert 9.0e-7 < report["gap"] < 1.1e-6
    assert report["terminal_error"] < 1e-8
    code, const, _, _ = run_check(capsys, bench_set, path, "paper-energy", "--controls", "constant")
    assert code == 0 and not const["feasible"] and const["terminal_error"] > 0.1 and const["gap"] > report["gap"]


def test_bounds_are_checked_between_rows(bench_set, tmp_path):
    """With rows 0.053 s apart the peak of |qd1| falls between rows; a bound that the rows meet
    exactly is reported as violated by the sampled peak, at a time that is not a row."""
    case = load_case(bench_set, "paper-energy")
    data = np.loadtxt(bench_set / "paper-energy.csv", delimiter=",", skiprows=1)
    rows = data[np.searchsorted(data[:, 0], np.linspace(0, 0.53, 11))]
    path = write_csv(tmp_path / "coarse.csv", ("t", "u1", "u2", "u3"), rows[:, [0, 7, 8, 9]].tolist())
    sim = simulate(0.0, np.r_[case["problem"]["q0"], 0, 0, 0], rows[:, 0], rows[:, 7:10])
    at_rows, peak = np.abs(sim.row_x[:, 3]).max(), np.abs(sim.x[:, 3]).max()
    assert peak > at_rows * (1 + 1e-3)
    case["problem"]["bounds"]["qd"][0] = float(at_rows)
    report = check_against(case, path)
    qd = report["max_bound_violation"]["qd"]
    assert qd["joint"] == 1 and qd["relative"] == pytest.approx(peak / at_rows - 1, rel=1e-12)
    assert np.min(np.abs(rows[:, 0] - qd["t"])) > 1e-3 and not report["feasible"]


# --------------------------------------------------------------------------
# Bad input: exit 2, a message naming the row or column, no report written
# --------------------------------------------------------------------------

GOOD = [(0.0, 1.0, 0.0, -1.0), (0.2, 1.0, 0.0, -1.0), (0.53, 0.0, 0.0, 0.0)]


def _bad(rows=GOOD, header=("t", "u1", "u2", "u3")):
    return lambda path: write_csv(path, header, rows)


def _binary(path):
    path.write_bytes(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR")
    return path


def _json(path):
    path.write_text(json.dumps({"t": [0, 0.53], "u1": [0, 0]}))
    return path


BAD_INPUT = {
    "missing column": (_bad(header=("t", "u1", "u3", "u4")), "paper-energy", "missing column u2"),
    "NaN": (_bad([GOOD[0], (0.2, 1.0, "nan", -1.0), GOOD[2]]), "paper-energy", "row 2 (line 3), column u2"),
    "not a number": (_bad([GOOD[0], (0.2, "x1", 0.0, -1.0), GOOD[2]]), "paper-energy", "column u1: 'x1' is not"),
    "field count": (_bad([GOOD[0], (0.2, 1.0, 0.0), GOOD[2]]), "paper-energy", "row 2 (line 3) has 3 fields"),
    "t decreasing": (_bad([GOOD[0], GOOD[1], (0.1, 1.0, 0.0, 0.0), GOOD[2]]), "paper-energy",
                     "row 3 (line 4), column t"),
    "three equal t": (_bad([GOOD[0], GOOD[1], GOOD[1], GOOD[1], GOOD[2]]), "paper-energy", "three rows with t"),
    "t not from 0": (_bad([(0.01, 1.0, 0.0, -1.0)] + GOOD[1:]), "paper-energy", "row 1 (line 2), column t"),
    "tf mismatch": (_bad(GOOD[:2] + [(0.5, 0.0, 0.0, 0.0)]), "paper-energy", "does not match the prescribed tf"),
    "unknown case": (_bad(), "paper-speed", "unknown case 'paper-speed'"),
    "binary file": (_binary, "paper-energy", "not a CSV file"),
    "JSON file": (_json, "paper-energy", "not a CSV trajectory"),
    "one row": (_bad(GOOD[:1]), "paper-time-unconstrained", "at least two"),
}


@pytest.mark.parametrize("kind", list(BAD_INPUT))
def test_bad_input_exits_2_and_writes_nothing(bench_set, capsys, tmp_path, kind):
    make, case, message = BAD_INPUT[kind]
    code, report, out, err = run_check(capsys, bench_set, make(tmp_path / "bad.csv"), case)
    assert code == 2 and report is None and out == ""
    assert message in err, err


def test_missing_set_and_unknown_export_case(capsys, tmp_path):
    path = write_csv(tmp_path / "x.csv", ("t", "u1", "u2", "u3"), GOOD)
    code, report, _, err = run_check(capsys, tmp_path / "nowhere", path, "paper-energy")
    assert code == 2 and report is None and "no benchmark set" in err and "export" in err
    assert cli.main(["export", str(tmp_path / "set"), "--cases", "paper-time,paper-speed"]) == 2
    assert "paper-speed" in capsys.readouterr().err and not (tmp_path / "set").exists()
