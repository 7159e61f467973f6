"""evaluation.metrics on synthetic trajectories whose answers are known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from evaluation import metrics as m

DT = 0.02


def _run(v_mps: float, x0_m: float, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(int(round(duration_s / DT)) + 1) * DT
    return t, x0_m + v_mps * t


def test_fall_rule_is_the_league_tools():
    assert not m.is_fallen(0.30, 0.99)
    assert m.is_fallen(0.249, 0.99)
    assert m.is_fallen(0.30, 0.59)
    assert not m.is_fallen(0.25, 0.6)
    np.testing.assert_array_equal(m.is_fallen(np.array([0.3, 0.2, 0.3]), np.array([1.0, 1.0, 0.5])), [False, True, True])
    assert m.first_fall_index(np.array([0.3, 0.3, 0.2, 0.3]), np.ones(4)) == 2
    assert m.first_fall_index(np.full(4, 0.3), np.ones(4)) == -1


def test_magma_constant_two_mps_is_two():
    t, x = _run(2.0, -13.5, 16.0)
    r = m.magma_speed(t, x, np.zeros(t.size, bool))
    # the clock starts at the first sample past -13.0 (t = 0.26 s, x = -12.98) and the run
    # ends at the first sample with x >= 14.5 (t = 14.0 s): (14.5 + 13) / 13.74
    assert r.complete and not r.fell
    assert r.start_time_s == pytest.approx(0.26)
    assert r.run_time_s == pytest.approx(13.74)
    assert r.speed_mps == pytest.approx(27.5 / 13.74)
    assert r.speed_mps == pytest.approx(2.0, abs=0.005)


def test_magma_twenty_second_limit():
    t, x = _run(1.0, -13.5, 30.0)
    r = m.magma_speed(t, x, np.zeros(t.size, bool))
    # starts at t = 0.52 (x = -12.98), ends at the first sample with run time > 20 s
    assert r.run_time_s == pytest.approx(20.02)
    assert r.speed_mps == pytest.approx((x[np.searchsorted(t, 20.54 - 1e-9)] + 13.0) / 20.02)
    assert r.speed_mps == pytest.approx(1.0, abs=0.01)


def test_magma_fall_takes_two_metres_and_divides_by_twenty():
    t, x = _run(2.0, -13.5, 16.0)
    fallen = np.zeros(t.size, bool)
    k = int(round(5.0 / DT))  # falls at t = 5 s, x = -3.5
    fallen[k:] = True
    r = m.magma_speed(t, x, fallen)
    assert r.fell and r.run_time_s == 20.0
    assert r.end_x_m == pytest.approx(-3.5)
    assert r.speed_mps == pytest.approx((-3.5 + 13.0 - 2.0) / 20.0)


def test_magma_early_fall_scores_zero_and_wait_start():
    t = np.arange(400) * DT
    x = np.full(t.size, -13.5)  # never moves: the clock starts after 4 s
    r = m.magma_speed(t, x, np.zeros(t.size, bool))
    assert not r.complete and r.start_time_s == pytest.approx(4.02)
    fallen = np.zeros(t.size, bool)
    fallen[10:] = True
    r = m.magma_speed(t, x, fallen)
    assert r.fell and r.speed_mps == 0.0


def test_start_line_speeds_of_a_constant_run():
    t, x = _run(2.5, -14.0, 28.0 / 2.5)
    v = m.start_line_speeds(t, x, np.array([0.0, 0.5, 10.0, 27.9, 40.0]))
    np.testing.assert_allclose(v[:4], 2.5, rtol=1e-9)
    assert np.isnan(v[4])


def test_start_line_speeds_count_the_standstill_at_line_zero():
    # 1 s standing, then 2 m/s for 10 s: line 0 = 20 m / 11 s, line 1 = 2 m/s
    t = np.arange(551) * DT
    x = -14.0 + 2.0 * np.clip(t - 1.0, 0.0, None)
    v = m.start_line_speeds(t, x, np.array([0.0, 1.0]))
    assert v[0] == pytest.approx(20.0 / 11.0)
    assert v[1] == pytest.approx(2.0)


def test_remaining_average_and_instantaneous_speed():
    t = np.arange(6) * DT
    x = np.array([0.0, 0.0, 0.02, 0.06, 0.12, 0.20])
    ra = m.remaining_average_speed(t, x)
    assert ra[0] == pytest.approx(0.20 / 0.10)
    assert ra[3] == pytest.approx((0.20 - 0.06) / 0.04)
    assert np.isnan(ra[-1])
    vi = m.instantaneous_speed(t, x)
    assert np.isnan(vi[:3]).all()
    assert vi[3] == pytest.approx(0.06 / 0.06)
    assert vi[5] == pytest.approx((0.20 - 0.02) / 0.06)
    assert m.max_speed_mps(t, x) == pytest.approx(3.0)


def test_heading_deviation_and_rotation():
    assert m.heading_deviation_deg(np.array([-3.0, -3.0, -3.0])) == pytest.approx(-3.0)
    assert abs(m.heading_deviation_deg(np.array([179.0, -179.0]))) == pytest.approx(180.0)
    assert m.absolute_rotation_deg(np.array([0.0, 90.0, 170.0, -170.0])) == pytest.approx(190.0)
    assert m.absolute_rotation_deg(np.array([10.0, -100.0])) == pytest.approx(110.0)
    assert m.travel_direction_deg(np.array([[0.0, 0.0], [1.0, 1.0]])) == pytest.approx(45.0)


def test_flight_fraction_and_stop_distance():
    c = np.array([[True, False], [False, False], [False, True], [False, False]])
    assert m.flight_fraction(c) == pytest.approx(0.5)
    xy = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 0.4]])
    assert m.stop_distance_m(xy) == pytest.approx(0.5)
    assert m.path_length_m(xy) == pytest.approx(0.7)
    assert m.mean_sd(np.array([1.0, 3.0, np.nan])) == (2.0, 1.0)


def test_fig3_is_drawn_only_from_finished_runs(tmp_path):
    from evaluation.plots import plot_sprint

    line = [0.0, 0.5, 1.0]
    res = {"episodes": 4, "finished": 2, "trace": {},
           "fig3": {"line_m": line, "mean_mps": [2.0, 2.1, 2.2], "min_mps": [1.9, 2.0, 2.1], "max_mps": [2.1, 2.2, 2.3]}}
    assert [p.name for p in plot_sprint(res, tmp_path / "a")] == ["fig3_start_line_speed.png"]
    res = dict(res, finished=0, fig3={"line_m": line, "mean_mps": [None] * 3, "min_mps": [None] * 3, "max_mps": [None] * 3})
    assert plot_sprint(res, tmp_path / "b") == [] and not (tmp_path / "b" / "fig3_start_line_speed.png").exists()


def test_fall_direction_is_relative_to_the_torso_heading():
    # facing +y (yaw 90), the torso moves +y then tips on: a forward fall
    xy = np.array([[0.0, 0.0], [0.0, 0.1], [0.0, 0.3]])
    assert m.fall_direction_deg(xy, np.full(3, 90.0), 2) == pytest.approx(0.0)
    assert m.fall_side(m.fall_direction_deg(xy, np.full(3, 90.0), 2)) == "forward"
    # facing +x, moving -x: backward; moving +y: to its left; -y: to its right
    assert m.fall_side(m.fall_direction_deg(np.array([[0.0, 0.0], [-0.2, 0.0]]), np.zeros(2), 5)) == "backward"
    assert m.fall_direction_deg(np.array([[0.0, 0.0], [0.0, 0.2]]), np.zeros(2), 1) == pytest.approx(90.0)
    assert m.fall_side(-100.0) == "right" and m.fall_side(44.0) == "forward" and m.fall_side(190.0) == "backward"
    # only the last window counts: a run forward, then a fall to the left
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 0.3]])
    assert m.fall_side(m.fall_direction_deg(xy, np.zeros(4), 1)) == "left"
    assert np.isnan(m.fall_direction_deg(np.zeros((3, 2)), np.zeros(3), 2)) and m.fall_side(float("nan")) == ""


def test_stop_summary_counts_falls_after_the_hand_over_with_time_and_side():
    from types import SimpleNamespace

    from evaluation import summary as s

    t = np.arange(101) * DT
    x = np.minimum(t, 1.0)  # runs 1 m/s for 1 s (hand-over at sample 50), then moves on 0.3 m and falls
    x[50:] = 0.5 + np.linspace(0.0, 0.3, 51)
    xyz = np.stack([x, np.zeros_like(x), np.full_like(x, 0.3)], axis=1)
    fell = SimpleNamespace(t_s=t, xyz_m=xyz, up_z=np.ones_like(t), yaw_deg=np.zeros_like(t), feet_contact=np.ones((t.size, 2), bool),
                           fell=True, end_reason="fall", handover=50, success=False)
    up = np.ones_like(t)
    up[50] = np.cos(np.radians(30.0))  # leant 30 deg at the hand-over
    fell.up_z = up
    stood = SimpleNamespace(**dict(vars(fell), fell=False, end_reason="success", success=True, up_z=np.ones_like(t)))
    e = s.stop_episode_metrics(fell)
    assert e["handover_tilt_deg"] == pytest.approx(30.0) and s.stop_episode_metrics(stood)["handover_tilt_deg"] == pytest.approx(0.0, abs=1e-6)
    assert e["fall_after_handover_s"] == pytest.approx(1.0) and e["fall_side"] == "forward"
    assert np.isnan(s.stop_episode_metrics(stood)["fall_after_handover_s"])
    row = s.stop_extent_summary(1.0, [e, s.stop_episode_metrics(stood)])
    assert row["falls"] == 1 and row["fall_times_s"] == [1.0] and row["fall_sides"] == {"forward": 1}
    assert row["sprint_falls"] == 0 and not e["fell_before_handover"]
    sprinted = SimpleNamespace(**dict(vars(fell), t_s=t[:51], xyz_m=xyz[:51], up_z=up[:51], yaw_deg=np.zeros(51),
                                      feet_contact=np.ones((51, 2), bool)))  # fell during the run-up: no stop phase
    pre = s.stop_episode_metrics(sprinted)
    assert pre["fell_before_handover"] and np.isnan(pre["fall_after_handover_s"])
    both = s.stop_summary([s.stop_extent_summary(1.0, [e, pre])])
    assert both["falls"] == 2 and both["sprint_falls"] == 1 and both["extents"][0]["fall_times_s"] == [1.0]
    assert row["handover_tilt_fell_deg"] == pytest.approx(30.0) and row["handover_tilt_stood_deg"] == pytest.approx(0.0, abs=1e-6)
    assert row["handover_tilt_deg"] == pytest.approx(15.0)


def test_gated_episodes_take_each_robots_first_open_phase():
    from agent.handover_gate import HandoverGate
    from evaluation import summary as s

    lean = [[30.0, 20.0, 40.0], [25.0, 35.0, 41.0], [10.0, 10.0, 42.0]]  # phase k, robot r
    by_phase = [[{"handover_lean_deg": v, "phase": k} for v in row] for k, row in enumerate(lean)]
    got = s.gated_episodes(by_phase, HandoverGate(26.0), 0.06)
    assert [e["phase"] for e in got] == [1, 0, 2]  # robot 2 never opens: the last phase
    assert [e["gate_delay_s"] for e in got] == pytest.approx([0.06, 0.0, 0.12])
    np.testing.assert_array_equal(s.first_open_phase(np.array(lean) <= 26.0), [1, 0, 2])
    for k, phase in enumerate(by_phase):  # robot 1's phase 0 is pushed forward (+4 m/s^2), later ones not
        for r, e in enumerate(phase):
            e["handover_acc_y_mps2"] = 4.0 if (k, r) == (0, 1) else -5.0
    assert [e["phase"] for e in s.gated_episodes(by_phase, HandoverGate(26.0, 0.0), 0.06)] == [1, 2, 2]


def test_sprint_summary_lists_where_the_runs_fell():
    from types import SimpleNamespace

    from evaluation import summary as s

    def episode(v_mps: float, duration_s: float, fell: bool) -> SimpleNamespace:
        t, x = _run(v_mps, -14.0, duration_s)
        xyz = np.stack([x, np.zeros_like(x), np.full_like(x, 0.3)], axis=1)
        return SimpleNamespace(t_s=t, xyz_m=xyz, up_z=np.ones_like(t), yaw_deg=np.zeros_like(t),
                               feet_contact=np.ones((t.size, 2), bool), fell=fell,
                               end_reason="fall" if fell else "finish")

    lines = s.start_lines_m()
    eps = [episode(2.0, 14.0, False), episode(2.0, 5.0, True), episode(1.0, 2.0, True)]
    res = s.sprint_summary([s.paper_episode_metrics(e, lines) for e in eps], [], lines)
    assert res["falls"] == 2 and res["finished"] == 1
    # sorted by distance: the 2 m fall (after 2 s) before the 10 m one (after 5 s)
    assert res["fall_distance_x_m"] == [2.0, 10.0] and res["fall_time_s"] == [2.0, 5.0]
    # magma runs: one tilts past the magmaChallenge's ~53 deg after 3 s (6 m), one torso drops below 0.25 m after 1.5 s
    tilted, dropped, upright = episode(2.0, 10.0, False), episode(2.0, 10.0, False), episode(2.0, 10.0, False)
    tilted.up_z[tilted.t_s >= 3.0] = 0.5
    dropped.xyz_m[dropped.t_s >= 1.5, 2] = 0.2
    res = s.sprint_summary([], [s.magma_episode_metrics(e) for e in (tilted, dropped, upright)], lines)
    assert res["magma_falls"] == 2 and res["magma_fall_distance_x_m"] == [3.0, 6.0] and res["magma_fall_time_s"] == [1.5, 3.0]


@pytest.mark.parametrize("axis, angle_deg, direction", [
    ("x", -30.0, "forward"), ("x", 30.0, "backward"), ("y", 30.0, "right"), ("y", -30.0, "left")])
def test_fall_direction_reads_the_torsos_lean(axis, angle_deg, direction):
    """Torso frame x right, y forward, z up. Pitching forward about x by -30 deg tips +y down;
    rolling about y by +30 deg tips +x (the right side) down."""
    from evaluation.fall_traces import fall_direction, leans_deg

    a = np.radians(angle_deg)
    c, s = np.cos(a), np.sin(a)
    rot = (np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) if axis == "x" else np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]))
    fwd, right = leans_deg(rot)
    assert fall_direction(rot) == direction
    assert abs(float(fwd if axis == "x" else right)) == pytest.approx(30.0)
    assert float(right if axis == "x" else fwd) == pytest.approx(0.0, abs=1e-9)
