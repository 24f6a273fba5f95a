"""Tests of r3lib.studies (Table 3, cross integrals, trade-off) and r3lib.plots.objectives."""
from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from r3lib.studies import table3 as ob
from r3lib.studies import tradeoff
from r3lib import paper
from r3lib.plots import objectives as po
from r3lib.problem import Problem


def _fake_motion(name: str, tf: float, scale: float) -> ob.Motion:
    """A smooth synthetic rest-to-rest motion (for table and plot tests, no solving)."""
    p = ob.row_problem(name)
    t = np.concatenate([np.linspace(0.0, tf / 2, 25), np.linspace(tf / 2, tf, 25)])  # a repeated time, as in shooting output
    s = 0.5 - 0.5 * np.cos(np.pi * t / tf)
    q = np.asarray(p.q0) + s[:, None] * (np.asarray(p.qf) - np.asarray(p.q0))
    qd = (0.5 * np.pi / tf * np.sin(np.pi * t / tf))[:, None] * (np.asarray(p.qf) - np.asarray(p.q0))
    u = scale * np.column_stack([np.cos(np.pi * t / tf)] * 3)
    return ob.Motion(name, p, "collocation", tf, {"energy": 10.0 * scale, "power": 20.0 * scale}, t,
                     np.column_stack([q, qd]), u)


@pytest.fixture(scope="module")
def fake_motions():
    return {name: _fake_motion(name, 0.5 + 0.01 * k, 1.0 + k) for k, name in enumerate(ob.ROWS)}


def test_row_problems():
    assert ob.row_problem(ob.ROWS[0]).velocity_limits and ob.row_problem(ob.ROWS[0]).angle_limits
    unc = ob.row_problem(ob.ROWS[1])
    assert not unc.velocity_limits and not unc.angle_limits and unc.objective == "time"
    assert ob.row_problem(ob.ROWS[2]).objective == "energy" and ob.row_problem(ob.ROWS[2]).tf == 0.53
    assert ob.row_problem(ob.ROWS[3]).objective == "power"
    with pytest.raises(ValueError, match="unknown Table 3 row"):
        ob.row_problem("fastest")


def test_bang_bang_energy():
    assert ob.bang_bang_energy(1.0) == pytest.approx(168.75, rel=1e-15)
    assert ob.bang_bang_energy(2.0, umax=1.0, joints=2) == pytest.approx(4.0)
    with pytest.raises(ValueError):
        ob.bang_bang_energy(-1.0)


def test_law_controls_keep_the_velocity_constant():
    p = Problem.paper("time")
    x = np.array([0.3, -1.7, 0.4, 2.9, -1.5, 4.0])
    for law in (("velocity+", "bang-", "bang+"), ("velocity+", "velocity-", "bang+"), ("velocity+", "velocity-", "velocity+")):
        u = ob.law_controls(p, law, x)
        qdd = p.robot.qdd(x[:3], x[3:], u)
        active = [j for j, e in enumerate(law) if e.startswith("velocity")]
        assert np.abs(qdd[active]).max() < 1e-10
        assert all(u[j] == (7.5 if law[j].endswith("+") else -7.5) for j in range(3) if j not in active)
    with pytest.raises(ValueError, match="adjoint-free"):
        ob.law_controls(p, ("stationary", "bang+", "bang+"), x)


def test_simulate_switching_checks_input():
    p = ob.row_problem(ob.ROWS[1])
    with pytest.raises(ValueError, match="one law per interval"):
        ob.simulate_switching(p, [("bang+",) * 3], [0.1], 0.4)
    with pytest.raises(ValueError):
        ob.simulate_switching(p, [("bang+",) * 3] * 2, [0.5], 0.4)


def test_unconstrained_minimum_time_and_the_bang_bang_identity():
    """Hybrid method for the unconstrained minimum time; the energy integral must be 168.75 tf,
    and the independent DOP853 re-integration must agree with the CVODES quadratures."""
    m = ob.solve_time_motion(ob.ROWS[1])
    assert abs(m.tf - paper.TABLE3[ob.ROWS[1]][0]) < 5e-9
    assert m.integrals["energy"] == pytest.approx(ob.bang_bang_energy(m.tf), rel=1e-10)
    sim = m.details["simulated"]
    assert sim["terminal_error"] < 1e-8
    assert sim["energy"] == pytest.approx(m.integrals["energy"], rel=1e-10)
    assert sim["power"] == pytest.approx(m.integrals["power"], rel=1e-9)
    assert np.all(np.abs(m.u) == pytest.approx(7.5))


def test_table3_assembly(fake_motions):
    rows = ob.table3(fake_motions)
    assert [r.name for r in rows] == list(ob.ROWS)
    for r in rows:
        assert r.paper == paper.TABLE3[r.name]
        assert r.difference == pytest.approx(tuple(o - p for o, p in zip(r.ours, r.paper)))
        d = r.as_dict()
        assert d["difference_energy"] == pytest.approx(r.ours[1] - r.paper[1])
    assert rows[2].optimum == "energy" and rows[0].optimum == "tf"
    text = ob.format_table3(rows)
    assert all(name in text for name in ob.ROWS)
    with pytest.raises(ValueError, match="missing"):
        ob.table3({ob.ROWS[0]: fake_motions[ob.ROWS[0]]})


def test_tradeoff_energy_falls_with_tf():
    pts = tradeoff.tradeoff([0.56, 0.53])
    assert [p.tf for p in pts] == [0.53, 0.56]
    assert pts[0].energy > pts[1].energy
    assert all(p.method == "hybrid" for p in pts)
    assert pts[0].energy == pytest.approx(ob.solve_integral_motion(ob.ROWS[2]).integrals["energy"], rel=1e-9)
    assert all(np.all(np.array(p.peak_velocity) < np.array([3.0, 1.5, 5.2])) for p in pts)
    with pytest.raises(ValueError):
        tradeoff.tradeoff([])


def test_figure5_panels_and_styles(fake_motions):
    fig = po.figure5(fake_motions, bounds={"qd": (3.0, 1.5, 5.2), "u": (7.5,) * 3})
    assert isinstance(fig, Figure)
    axes = fig.get_axes()
    assert len(axes) == 9
    for ax in axes:
        gids = [ln.get_gid() for ln in ax.get_lines()]
        assert all(name in gids for name in ob.ROWS)
    solid = next(ln for ln in axes[0].get_lines() if ln.get_gid() == ob.ROWS[0])
    dotted = next(ln for ln in axes[0].get_lines() if ln.get_gid() == ob.ROWS[1])
    assert solid.get_linestyle() == "-" and dotted.get_linestyle() == ":"
    assert sum(ln.get_gid() == "bound" for ln in axes[3].get_lines()) == 2
    assert sum(ln.get_gid() == "bound" for ln in axes[0].get_lines()) == 0
    assert [ax.get_ylabel() for ax in axes[:4]] == ["$q_{1}$ [rad]", "$q_{2}$ [rad]", "$q_{3}$ [rad]",
                                                     r"$\dot q_{1}$ [rad/s]"]


def test_figure6_and_tradeoff_figures(fake_motions):
    snap = po.figure6_snapshots(fake_motions[ob.ROWS[0]])
    paths = po.figure6_tip_paths(fake_motions)
    assert isinstance(snap, Figure) and isinstance(paths, Figure)
    gids = [ln.get_gid() for ax in paths.get_axes() for ln in ax.get_lines()]
    assert gids.count("tip_path") == 4 and gids.count("tip_path_top") == 4  # 3D and top view
    assert len(snap.get_axes()) == 2 and snap.get_axes()[1].get_aspect() == 1.0
    anim = po.figure6_animation(fake_motions, frames=2)
    assert sum(ln.get_gid() == "arm" for ln in anim._fig.axes[0].get_lines()) == 4
    assert anim.to_jshtml().count("data:image/png;base64") == 2
    pts = [tradeoff.TradeoffPoint(0.5 + 0.01 * k, 30.0 - k, 50.0, (2.0, 1.0, 3.0), (7.5, 3.0, 4.0),
                            "hybrid" if k % 2 else "collocation") for k in range(4)]
    fig = po.tradeoff_figure(pts, 0.495, (3.0, 1.5, 5.2), energy_at_min_time=51.0)
    ax_e, ax_v = fig.get_axes()
    lines = {ln.get_gid(): ln for ln in ax_e.get_lines()}
    assert len(lines["energy_hybrid"].get_xdata()) == 2 and len(lines["energy_collocation"].get_xdata()) == 2
    assert list(lines["energy_min_time"].get_xdata()) == [1.0]
    assert np.allclose(lines["energy"].get_xdata(), np.array([0.5, 0.51, 0.52, 0.53]) / 0.495)


def test_cli_has_a_table3_command():
    from r3lib.cli import build_parser

    args = build_parser().parse_args(["table3", "--json", "out.json"])
    assert args.command == "table3" and args.json == "out.json"


def test_cli_table3_prints_and_writes_the_rows(fake_motions, monkeypatch, tmp_path, capsys):
    """``table3`` puts the four motions next to the paper's numbers, on stdout and as JSON."""
    import json

    from r3lib.cli import main

    monkeypatch.setattr(ob, "table3_motions", lambda: fake_motions)
    out = tmp_path / "t3.json"
    assert main(["table3", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert all(name in printed for name in ob.ROWS) and "0.49518904" in printed  # the paper's tf
    rows = json.loads(out.read_text())["table3"]
    assert [r["trajectory"] for r in rows] == list(ob.ROWS)
    assert rows[0]["tf"] == 0.5 and rows[0]["paper_tf"] == paper.TABLE3[ob.ROWS[0]][0]
    assert rows[2]["difference_energy"] == pytest.approx(30.0 - paper.TABLE3[ob.ROWS[2]][1])
