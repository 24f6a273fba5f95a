"""Tests of ``python -m r3lib solve`` (issue 3)."""
import json
import subprocess
import sys

import pytest

from r3lib import cli, paper

ROW_KEYS = {"grid", "ny", "nleq", "iterations", "nzjac", "seconds", "tf", "objective"}


def run(argv, capsys) -> tuple[int, str, str]:
    code = cli.main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_paper_case_json_to_stdout(capsys):
    """The paper's maneuver on 7, 13: JSON keys, one progress line per grid, Table 1's 13-point tf."""
    code, out, err = run(["solve", "--grids", "7,13", "--json", "-"], capsys)
    assert code == 0
    result = json.loads(out)
    assert {"tf", "objective", "integrals", "collocation", "method"} <= set(result)
    assert set(result["integrals"]) == {"energy", "power"}
    rows = result["collocation"]
    assert [r["grid"] for r in rows] == [7, 13] and all(ROW_KEYS <= set(r) for r in rows)
    assert rows[1]["ny"] == paper.TABLE1_COLLOCATION[1][1] and rows[1]["nleq"] == paper.TABLE1_COLLOCATION[1][2]
    assert result["tf"] == pytest.approx(paper.TABLE1_COLLOCATION[1][-1], abs=5e-8)
    assert result["objective"] == result["tf"]
    assert sum(line.startswith("grid") for line in err.splitlines()) == 2


def test_negative_values_and_file_output(capsys, tmp_path):
    """--q0 -0.5,-1.0,0.8 is a value, not a flag; energy with a prescribed tf; JSON to a file."""
    target = tmp_path / "result.json"
    code, out, _ = run(
        ["solve", "--q0", "-0.5,-1.0,0.8", "--objective", "energy", "--tf", "0.8", "--grids", "7",
         "--json", str(target)],
        capsys,
    )
    assert code == 0 and out == ""
    result = json.loads(target.read_text())
    assert result["tf"] == 0.8
    assert result["objective"] == pytest.approx(result["integrals"]["energy"], rel=1e-9)
    assert "(-0.5, -1.0, 0.8)" in result["problem"]


def test_bounds_switched_off(capsys):
    code, out, _ = run(["solve", "--no-velocity-limits", "--no-angle-limits", "--grids", "13", "--json", "-"], capsys)
    assert code == 0
    assert "velocity bounds" not in json.loads(out)["problem"]
    assert json.loads(out)["tf"] < paper.TABLE1_COLLOCATION[1][-1]  # fewer constraints, faster motion


@pytest.mark.parametrize(
    "argv, code, message",
    [
        (["solve", "--objective", "energy", "--tf", "0.3", "--grids", "7"], 2, "infeasible"),
        (["solve", "--json", "/nonexistent-dir/out.json"], 2, "cannot be written"),
        (["solve", "--q0", "0,-2.5,0"], 2, "angle bound"),
        (["solve", "--objective", "energy"], 2, "prescribed final time"),
        (["solve", "--load", "20"], 2, "load"),
    ],
)
def test_errors_exit_with_message(capsys, argv, code, message):
    got, _, err = run(argv, capsys)
    assert got == code and message in err


@pytest.mark.parametrize("argv", [["solve", "--q0", "1,2"], ["solve", "--grids", "7,x"], ["solve", "--method", "x"]])
def test_malformed_options_are_usage_errors(capsys, argv):
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    assert info.value.code == 2


def test_methods_table_is_extensible(capsys, monkeypatch):
    """A method is a name -> function(problem, args) entry, as a later 'hybrid' will be."""
    monkeypatch.setitem(cli.METHODS, "fake", lambda problem, args: {"tf": 1.0, "objective": 1.0, "integrals": {}})
    code, out, _ = run(["solve", "--method", "fake", "--json", "-"], capsys)
    assert code == 0 and json.loads(out)["method"] == "fake"


def test_module_entry_point():
    proc = subprocess.run(
        [sys.executable, "-m", "r3lib", "solve", "--grids", "7", "--json", "-"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["collocation"][0]["grid"] == 7
    assert "grid   7:" in proc.stderr


def test_summary_line_without_json(capsys):
    """Without --json the result is one line on stdout, saying it is not certified (collocation only)."""
    code, out, _ = run(["solve", "--grids", "7"], capsys)
    assert code == 0 and len(out.strip().splitlines()) == 1
    assert out.startswith("collocation on 7 points: tf = ") and "not certified" in out


def test_json_followed_by_an_option_is_a_usage_error(capsys):
    """``--json --grids 7`` must not write to a file named '--grids'."""
    with pytest.raises(SystemExit) as info:
        cli.main(["solve", "--json", "--grids", "7"])
    assert info.value.code == 2


def test_hybrid_uncertified_result_has_a_reason(capsys, monkeypatch):
    """A maneuver whose structure cannot be certified still gives the finest collocation (exit 0)."""
    from r3lib import hybrid
    from r3lib.errors import StructureError

    def refuse(*args, **kwargs):
        raise StructureError("a structure the test refuses")

    monkeypatch.setattr(hybrid, "hybrid", refuse)
    code, out, err = run(["solve", "--method", "hybrid", "--grids", "7,13", "--json", "-"], capsys)
    result = json.loads(out)
    assert code == 0 and result["certified"] is False
    assert "a structure the test refuses" in result["reason"] and "13 points" in result["reason"]
    assert result["obstacle"] and len(result["obstacle"]) < len(result["reason"])  # the reason in short: some attempts
    assert all(part in result["reason"].split("; ") for part in result["obstacle"].split("; "))
    assert result["obstacle"] in result["summary"] and "attempts, listed in the reason" in result["summary"]
    grids = [row["grid"] for row in result["collocation"]]
    assert grids[:2] == [7, 13] and len(grids) == 2 + hybrid.REFINEMENT_ROUNDS and grids == sorted(grids)
    assert result["tf"] == pytest.approx(result["collocation"][-1]["tf"])  # the finest mesh
    assert len(result["trajectory"]["t"]) == grids[-1] and len(result["trajectory"]["u"][0]) == 3


def test_the_summary_words_of_the_minimum_times_collocation_check():
    from r3lib.cli import cross_check_words

    block = {"value": 0.5, "estimate": 3e-8, "agrees": True, "within_estimate": True}
    assert cross_check_words(block) == "Radau cross-check tf = 0.5000000000 s agrees within its error estimate 3.0e-08 s"
    assert cross_check_words({**block, "within_estimate": False}).endswith("agrees to 8 significant digits")
    assert "DISAGREES" in cross_check_words({**block, "within_estimate": False, "agrees": False})
    assert "failed" in cross_check_words({"method": "Radau", "failure": "IPOPT: Maximum_Iterations_Exceeded"})
