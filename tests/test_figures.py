"""Tests of the robot drawings (r3lib.plots.robot): what is drawn equals the model's kinematics."""
import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from r3lib import Robot
from r3lib.plots import robot as figures

Q0, QF = (0.0, -1.5, 0.0), (1.0, -1.95, 1.0)  # paper eq. 27


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot()


def lines_with_gid(fig, gid: str) -> list:
    return [line for ax in fig.axes for line in ax.lines if line.get_gid() == gid]


def drawn_points(line) -> np.ndarray:
    return np.column_stack(line.get_data_3d())


def motion(n: int = 41):
    """A smooth test motion from Q0 to QF in 0.5 s (not an optimal one)."""
    t = np.linspace(0.0, 0.5, n)
    s = (1 - np.cos(np.pi * t / t[-1])) / 2
    return t, np.asarray(Q0) + s[:, None] * (np.asarray(QF) - np.asarray(Q0))


def test_draw_robot_draws_the_forward_kinematics(robot):
    q = np.array([0.3, -0.8, 1.1])
    fig, ax = figures.new_axes3d()
    assert figures.draw_robot(ax, robot, q) is fig
    (arm,) = lines_with_gid(fig, "arm")
    expected = np.vstack([np.zeros(3), robot.elbow_position(q), robot.tip_position(q)])
    assert np.allclose(drawn_points(arm), expected, atol=1e-14)
    # arm lengths of the model: 0.5 m (joint 2 to 3) and 0.98 m (joint 3 to load)
    assert np.allclose(np.linalg.norm(np.diff(expected, axis=0), axis=1), [0.5, 0.98], atol=1e-14)


def test_poses_figure_draws_start_and_end_pose(robot):
    fig = figures.robot_poses_figure(robot, [Q0, QF], ["A", "B"])
    arms = lines_with_gid(fig, "arm")
    assert len(arms) == 2
    for arm, q in zip(arms, (Q0, QF)):
        assert np.allclose(drawn_points(arm)[-1], robot.tip_position(q), atol=1e-14)
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == [
        "A: q = (0, -1.5, 0)", "B: q = (1, -1.95, 1)"]
    # every drawn point lies inside the axis limits
    ax = fig.axes[0]
    limits = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    pts = np.vstack([drawn_points(a) for a in arms])
    assert np.all(pts >= limits[:, 0]) and np.all(pts <= limits[:, 1])


def test_poses_figure_rejects_label_mismatch(robot):
    with pytest.raises(ValueError, match="one label per pose"):
        figures.robot_poses_figure(robot, [Q0, QF], ["A"])


@pytest.mark.parametrize("as_callable", [False, True])
def test_snapshots_at_quarter_times_and_tip_path(robot, as_callable):
    t, q = motion()
    q_of_t = (lambda s: np.array([np.interp(s, t, q[:, i]) for i in range(3)])) if as_callable else q
    fig = figures.snapshots_figure(robot, t, q_of_t, n=5)
    arms = lines_with_gid(fig, "arm")
    assert len(arms) == 5
    snap_times = 0.5 * np.arange(5) / 4  # t = i tf / 4 (Fig. 6)
    assert [t_.get_text() for t_ in fig.axes[0].get_legend().get_texts()][:5] == [f"t = {s:.3f} s" for s in snap_times]
    for arm, s in zip(arms, snap_times):
        q_s = [np.interp(s, t, q[:, i]) for i in range(3)]
        assert np.allclose(drawn_points(arm)[-1], robot.tip_position(q_s), atol=1e-12)
    (path,) = lines_with_gid(fig, "tip_path")
    assert np.allclose(drawn_points(path), [robot.tip_position(row) for row in q], atol=1e-14)
    # the snapshots fade in: alpha increases with time
    alphas = [a.get_alpha() for a in arms]
    assert np.all(np.diff(alphas) > 0)


def test_snapshot_input_checks(robot):
    t, q = motion()
    with pytest.raises(ValueError, match="shape"):
        figures.snapshots_figure(robot, t, q[:-1])
    with pytest.raises(ValueError, match="increasing"):
        figures.snapshots_figure(robot, t[::-1], q)
    with pytest.raises(ValueError, match="at least 2 snapshots"):
        figures.snapshots_figure(robot, t, q, n=1)


def test_tip_paths_one_line_per_trajectory_with_style(robot):
    t, q = motion()
    other = q.copy()
    other[:, 1] += 0.2 * np.sin(np.pi * t / t[-1])
    fig, ax = figures.new_axes3d()
    figures.tip_paths(ax, robot, {"a": q, "b": other}, {"b": {"linestyle": "--", "color": "k"}})
    paths = lines_with_gid(fig, "tip_path")
    assert [p.get_label() for p in paths] == ["a", "b"]
    assert paths[1].get_linestyle() == "--"
    assert np.allclose(drawn_points(paths[1]), [robot.tip_position(row) for row in other], atol=1e-14)
    fig2 = figures.tip_paths_figure(robot, {"a": q, "b": other})
    assert len(lines_with_gid(fig2, "tip_path")) == 2 and len(lines_with_gid(fig2, "arm")) == 2
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        figures.tip_paths(ax, robot, {"bad": q[:, :2]})


def test_joint_axes_are_perpendicular_to_the_arm_plane(robot):
    """x1 = x2 is the common axis of joints 2 and 3: both arms turn in the plane normal to it."""
    rng = np.random.default_rng(7)
    for q in rng.uniform(-2.5, 2.5, (10, 3)):
        axes = figures.joint_axes(q)
        elbow, tip = robot.elbow_position(q), robot.tip_position(q)
        assert abs(elbow @ axes["x1"]) < 1e-13 and abs((tip - elbow) @ axes["x2"]) < 1e-13
        assert np.allclose(figures.arm_direction(q[0], q[1]), elbow / 0.5, atol=1e-13)
        assert np.allclose(figures.arm_direction(q[0], q[1] + q[2]), (tip - elbow) / 0.98, atol=1e-13)


def test_frames_figure_draws_the_three_joint_axes(robot):
    q = np.array([0.5, -0.8, 1.4])
    fig = figures.frames_figure(robot, q)
    gids = {c.get_gid() for c in fig.axes[0].collections}
    assert {"axis_z0", "axis_x1", "axis_x2"} <= gids
    arcs = {name: lines_with_gid(fig, f"arc_{name}")[0] for name in ("q1", "q2", "q3")}
    # the q2 arc ends on arm 2, the q3 arc ends on arm 3
    end2, end3 = drawn_points(arcs["q2"])[-1], drawn_points(arcs["q3"])[-1]
    elbow = robot.elbow_position(q)
    assert np.allclose(np.cross(end2, elbow), 0, atol=1e-12)
    assert np.allclose(np.cross(end3 - elbow, robot.tip_position(q) - elbow), 0, atol=1e-12)
    with pytest.raises(ValueError, match="3 joint angles"):
        figures.joint_axes([0.0, 1.0])


def test_figure6_has_snapshots_and_comparison_panels(robot):
    t, q = motion()
    other = q.copy()
    other[:, 2] -= 0.3 * np.sin(np.pi * t / t[-1])
    fig = figures.figure6(robot, t, q, {"one": q, "other": other})
    left, right = fig.axes
    assert sum(line.get_gid() == "arm" for line in left.lines) == 5
    assert [line.get_label() for line in right.lines if line.get_gid() == "tip_path"] == ["one", "other"]
    for ax in (left, right):
        labels = {text.get_gid(): text for text in ax.texts}
        assert np.allclose(labels["label_B"].get_position_3d(), robot.tip_position(QF) + [0, 0, 0.08])


def test_crossings_figure_has_one_column_per_crossing():
    from types import SimpleNamespace

    from r3lib.plots.objectives import crossings_figure

    t = np.linspace(0.0, 1.0, 201)
    qd = t - 0.5
    sol = SimpleNamespace(t=t, x=np.column_stack([np.zeros((201, 5)), qd, np.zeros(201)]),
                          u=np.zeros((201, 3)) + 5.0, switching_functions=lambda: np.outer(-10 * qd**2, np.ones(3)))
    fig = crossings_figure(sol, [0.5, 0.7], half_width=0.1)
    assert len(fig.axes) == 6
    ratio = fig.axes[4].get_lines()[0].get_ydata()  # row 3, column 1 (axes are row-major)
    assert np.allclose(ratio[np.isfinite(ratio)], -10.0)
    with pytest.raises(ValueError):
        crossings_figure(sol, [])


def test_top_view_shows_the_snapshots_from_above(robot):
    t, q = motion()
    fig = figures.snapshots_top_view_figure(robot, t, q, n=5)
    ax3, top = fig.axes
    assert sum(line.get_gid() == "arm" for line in ax3.lines) == 5
    arms = [line for line in top.lines if line.get_gid() == "arm_top"]
    assert len(arms) == 5
    for arm, s in zip(arms, 0.5 * np.arange(5) / 4):
        q_s = [np.interp(s, t, q[:, i]) for i in range(3)]
        assert np.allclose(np.column_stack(arm.get_data())[-1], robot.tip_position(q_s)[:2], atol=1e-12)
    (path,) = [line for line in top.lines if line.get_gid() == "tip_path_top"]
    assert np.allclose(np.column_stack(path.get_data()), [robot.tip_position(row)[:2] for row in q], atol=1e-14)
    assert top.get_aspect() == 1.0  # equal axes: lengths drawn true


def test_tip_paths_top_view(robot):
    t, q = motion()
    other = q.copy()
    other[:, 0] *= 0.8
    fig = figures.tip_paths_top_view_figure(robot, {"a": q, "b": other}, {"b": {"linestyle": "--"}})
    top = fig.axes[1]
    paths = [line for line in top.lines if line.get_gid() == "tip_path_top"]
    assert [p.get_label() for p in paths] == ["a", "b"] and paths[1].get_linestyle() == "--"
    with pytest.raises(ValueError, match="at least one trajectory"):
        figures.draw_tip_comparison_top(top, robot, {})


def test_animation_frames_draw_the_robot_at_the_frame_times(robot):
    from r3lib.plots import animation

    t, q = motion()
    slow_t = np.linspace(0.0, 0.6, 31)
    slow_q = np.column_stack([np.interp(slow_t / 0.6 * 0.5, t, q[:, i]) for i in range(3)])
    anim = animation.animate(robot, {"fast": (t, q), "slow": (slow_t, slow_q)}, {"slow": {"color": "k"}}, frames=3)
    fig = anim._fig
    ax3, top = fig.axes
    anim._func(1)  # t = 0.3 s: the slow motion at half way, the fast one at 0.3 of its 0.5 s
    arms = {line.get_label(): line for line in ax3.lines if line.get_gid() == "arm"}
    expected = figures.arm_points(robot, animation.sample_motion(t, q, np.array([0.3]))[0])
    assert np.allclose(np.column_stack(arms["fast"].get_data_3d()), expected, atol=1e-12)
    anim._func(2)  # t = 0.6 s: the fast motion has arrived and stays at its end pose
    assert np.allclose(np.column_stack(arms["fast"].get_data_3d())[-1], robot.tip_position(q[-1]), atol=1e-12)
    tops = [line for line in top.lines if line.get_gid() == "arm_top"]
    assert len(tops) == 2 and np.allclose(np.column_stack(tops[1].get_data())[-1], robot.tip_position(slow_q[-1])[:2])
    html = animation.animation_html(anim)
    assert html.count("data:image/png;base64") == 3  # one embedded frame per time, no video


def test_animation_input_checks(robot):
    from r3lib.plots import animation

    t, q = motion()
    with pytest.raises(ValueError, match="frames must be between"):
        animation.animate(robot, {"a": (t, q)}, frames=animation.MAX_FRAMES + 1)
    with pytest.raises(ValueError, match="shape"):
        animation.animate(robot, {"a": (t, q[:-1])}, frames=3)
    with pytest.raises(ValueError, match="at least one motion"):
        animation.animate(robot, {}, frames=3)


def test_adjoint_panels_get_units_and_a_readable_range():
    from matplotlib.figure import Figure

    from r3lib.plots.shooting import adjoint_units, readable_range

    assert adjoint_units("time") == (r"$\mathrm{s/rad}$", r"$\mathrm{s^2/rad}$")
    assert adjoint_units("energy")[1].startswith("$V^2")
    with pytest.raises(ValueError, match="unknown objective"):
        adjoint_units("speed")
    ax = Figure().add_subplot()
    readable_range(ax, [np.full(5, -0.33015), np.full(5, -0.33021)])  # lambda_1: a 2e-4 gap
    lo, hi = ax.get_ylim()
    assert hi - lo == pytest.approx(0.1 * 0.33021) and lo < -0.33021 and hi > -0.33015
    ax2 = Figure().add_subplot()
    ax2.plot([0, 1], [-1.0, 1.0])
    before = ax2.get_ylim()
    readable_range(ax2, [np.array([-1.0, 1.0])])  # a curve with a wide range is left alone
    assert ax2.get_ylim() == before
