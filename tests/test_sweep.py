"""``python -m r3lib sweep`` (issue 13): through a Dask scheduler with two workers, on a local cluster,
resumable, refusing foreign files and bad maneuvers."""
from __future__ import annotations

import csv
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from r3lib import cli
from r3lib.problem import PAPER_Q0, PAPER_QF
from r3lib.sweep import COLUMNS, Maneuver, ResultStore, load_results, random_maneuvers, write_maneuvers
from r3lib.sweep import row as row_module
from r3lib.sweep import run as run_module

ROOT = Path(__file__).resolve().parents[1]
DASK = str(Path(sys.executable).parent / "dask")
PAPER_TF = 0.4951890358  # the certified minimum time of the paper's maneuver, chapter 5 (10 digits)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(procs: list[subprocess.Popen]) -> None:
    """SIGTERM to each process group we started (a worker's nanny and its worker), SIGKILL after 15 s."""
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


@pytest.fixture(scope="module")
def scheduler():
    """``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1; their address."""
    from distributed import Client

    address = f"tcp://127.0.0.1:{_free_port()}"
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env, "start_new_session": True}
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
                               "--no-dashboard"], **quiet)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen([DASK, "worker", address, "--nthreads", "1", "--nworkers", "1",
                                           "--no-dashboard"], **quiet))
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        _stop(procs[::-1])


@pytest.fixture(scope="module")
def maneuvers_file(tmp_path_factory) -> Path:
    """The paper's maneuver and two random ones that solve in seconds."""
    path = tmp_path_factory.mktemp("maneuvers") / "maneuvers.csv"
    write_maneuvers([Maneuver(PAPER_Q0, PAPER_QF), *random_maneuvers(2, 3)], path)
    return path


def sweep(*argv: str) -> int:
    return cli.main(["sweep", "--no-progress", *argv])


def test_sweep_through_a_scheduler_with_two_workers(scheduler, maneuvers_file, tmp_path, capsys):
    """Three rows with the columns of the issue; the paper's maneuver certified at chapter 5's tf; a second
    run computes nothing and leaves the file as it is."""
    assert sweep("--maneuvers", str(maneuvers_file), "--out", str(tmp_path), "--scheduler", scheduler) == 0
    assert "3 computed" in capsys.readouterr().out
    text = (tmp_path / "results.csv").read_text()
    rows = list(csv.DictReader(text.splitlines()))
    assert len(rows) == 3 and len({r["key"] for r in rows}) == 3 and list(rows[0]) == list(COLUMNS)
    assert all(r["status"] in ("certified", "uncertified") and float(r["tf"]) > 0 for r in rows)
    paper = next(r for r in rows if float(r["q0_2"]) == PAPER_Q0[1] and float(r["load"]) == 0)
    assert paper["certified"] == "true" and float(paper["tf"]) == pytest.approx(PAPER_TF, abs=1e-9)
    assert paper["active_source"] == "shooting" and paper["structure"].startswith("1: b- v+ b+")
    assert float(paper["dtf_dvmax1"]) < 0 and 0 < float(paper["active_share_qd2"]) < 1
    assert sweep("--maneuvers", str(maneuvers_file), "--out", str(tmp_path), "--scheduler", scheduler) == 0
    assert "3 already in the store, 0 computed" in capsys.readouterr().out
    assert (tmp_path / "results.csv").read_text() == text


def test_a_killed_sweep_computes_only_the_missing_rows(maneuvers_file, tmp_path, capsys):
    """A local cluster with one worker: after losing two rows (and a half-written line) the rerun computes two."""
    assert sweep("--maneuvers", str(maneuvers_file), "--out", str(tmp_path), "--workers", "1") == 0
    path = tmp_path / "results.csv"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:2]) + lines[2][:40])  # header, one row, a write cut off by the kill
    capsys.readouterr()
    assert sweep("--maneuvers", str(maneuvers_file), "--out", str(tmp_path), "--workers", "1") == 0
    assert "1 already in the store, 2 computed" in capsys.readouterr().out
    assert len(load_results(path)) == 3 and path.read_text().count("\n") == 4


@pytest.mark.parametrize("content", ["foo,bar\n1,2\n", ",".join(COLUMNS) + "\nnot,a,row\n" + "x" * 10 + "\n"])
def test_foreign_or_corrupt_results_exit_2_and_stay(tmp_path, capsys, content):
    path = tmp_path / "results.csv"
    path.write_text(content)
    assert sweep("--count", "1", "--seed", "1", "--out", str(tmp_path), "--workers", "1") == 2
    assert "results.csv" in capsys.readouterr().err
    assert path.read_text() == content


HEADER = "q0_1,q0_2,q0_3,qf_1,qf_2,qf_3,load,umax\n"


@pytest.mark.parametrize("content, message", [
    ("a,b\n1,2\n", "header lacks"),
    (HEADER + "0,-1.5,0,1,-1.95,1,0,7.5\n0,-1.5,0,1,x,1,0,7.5\n", "line 3"),
    (HEADER + "0,-1.5,0,1,-1.95,1,20,7.5\n", "load"),
    (HEADER + "0,-1.5,0,3.5,-1.95,1,0,7.5\n", "angle bound"),
    (HEADER + "0,-1.5,0,1,-1.95,1,0\n", "must be a number"),
    (HEADER, "no maneuvers"),
])
def test_bad_maneuvers_exit_2(tmp_path, capsys, content, message):
    path = tmp_path / "m.csv"
    path.write_text(content)
    assert sweep("--maneuvers", str(path), "--out", str(tmp_path / "out")) == 2
    assert message in capsys.readouterr().err


def test_random_sweep_needs_count_and_seed(tmp_path, capsys):
    assert sweep("--count", "3", "--out", str(tmp_path)) == 2
    assert "--seed" in capsys.readouterr().err


def test_random_maneuvers_are_seeded_and_admissible():
    a, b = random_maneuvers(20, 7), random_maneuvers(5, 7)
    assert a[:5] == b and a != random_maneuvers(20, 8)
    assert all(0 <= m.load <= 15 and m.umax == 7.5 for m in a)
    for m in a:
        m.problem()  # raises for an angle on or beyond its bound


def test_a_maneuver_that_raises_is_a_failed_row(monkeypatch):
    def broken(problem, **options):
        raise RuntimeError("solver exploded\nsecond line")

    monkeypatch.setattr(row_module, "solve", broken)
    row = row_module.solve_maneuver(Maneuver(PAPER_Q0, PAPER_QF))
    assert row["status"] == "failed" and row["certified"] is False and "solver exploded" in row["error"]


def test_a_task_dask_gives_up_on_is_lost_and_computed_again(tmp_path, monkeypatch):
    """A future that ends in an error is a row 'lost' (with the error); a rerun computes it again."""
    from distributed import Client

    def lost(maneuver, objective):
        raise RuntimeError("worker died")

    maneuvers = [Maneuver(PAPER_Q0, PAPER_QF)]
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=":0") as client:
        monkeypatch.setattr(run_module, "solve_maneuver", lost)
        report = run_module.run_sweep(client, maneuvers, "time", tmp_path, progress=False)
        assert report.statuses == {"lost": 1}
        assert "worker died" in load_results(tmp_path)[0]["error"]
        assert run_module.pending(maneuvers, "time", ResultStore(tmp_path))
