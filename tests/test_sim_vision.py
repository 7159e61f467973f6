"""simulator.vision: geometry, field of view, noise model, line clipping, players, cheats, speed."""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from simulator import field, vision

HEAD_Z = 0.54


def rot_z(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])


def rot_x(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[1.0, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def facing(heading_deg: float, pitch_deg: float = 0.0) -> np.ndarray:
    """World-from-head rotation of a head whose forward axis points at ``heading_deg`` (world)."""
    return rot_z(heading_deg - 90.0) @ rot_x(pitch_deg)


def obs(pos, rot, ball=(0.0, 0.0, 0.042), noise=False, seed=0, cal=(0.0, 0.0, 0.0), **kw):
    pos = np.atleast_2d(np.asarray(pos, float))
    n = len(pos)
    rot = np.broadcast_to(rot, (n, 3, 3))
    return vision.observe(
        pos, rot, np.asarray(ball, float), np.random.default_rng(seed), np.broadcast_to(np.asarray(cal, float), (n, 3)), noise=noise, **kw
    )


def test_field_tables() -> None:
    assert field.LINE_SEGMENTS_M.shape == (21, 2, 3)
    chords = np.linalg.norm(field.LINE_SEGMENTS_M[11:, 1] - field.LINE_SEGMENTS_M[11:, 0], axis=1)
    np.testing.assert_allclose(chords, 1.2360679774997897, atol=1e-12)
    assert field.LANDMARK_NAMES == ("G1L", "G2L", "G2R", "G1R", "F1L", "F2L", "F1R", "F2R")
    assert field.LEFT_PENALTY_AREA.contains(-14.0, 2.9) and not field.LEFT_PENALTY_AREA.contains(-13.0, 0.0)
    assert field.CORNER_KICK_Y_M == pytest.approx(5.483)
    assert field.init_position_m(0, 0) == pytest.approx((-14.2, 9.2, 0.4))
    assert field.init_position_m(1, 2) == pytest.approx((14.2, 6.8, 0.4))
    assert field.init_position_m(0, 16)[0] == pytest.approx(-13.4)  # column wrap
    with pytest.raises(ValueError):
        field.LINE_SEGMENTS_M[0, 0, 0] = 1.0


def test_known_landmark_geometry() -> None:
    """Standing at (-14, 0) facing +x: the right goal posts straight ahead."""
    o = obs((-14.0, 0.0, HEAD_Z), facing(0.0))
    j = field.LANDMARK_NAMES.index("G1R")
    rel = np.array([29.0, 1.05, 0.8 - HEAD_Z])
    d, h, v = o["landmark_pol"][0, j]
    assert o["landmark_seen"][0, j]
    assert d == pytest.approx(np.linalg.norm(rel), abs=0.005)
    assert h == pytest.approx(math.degrees(math.atan2(1.05, 29.0)), abs=0.005)  # positive = left
    assert v == pytest.approx(math.degrees(math.atan2(0.8 - HEAD_Z, math.hypot(29.0, 1.05))), abs=0.005)
    # the left-half landmarks are behind
    assert not o["landmark_seen"][0, :2].any() and not o["landmark_seen"][0, 4:6].any()
    assert o["ball_seen"][0] and o["ball_pol"][0, 1] == pytest.approx(0.0, abs=0.005)


def test_head_pitch_and_yaw_move_angles() -> None:
    ball = (-13.0, 0.0, 0.042)
    level = obs((-14.0, 0.0, HEAD_Z), facing(0.0), ball=ball)["ball_pol"][0]
    down = obs((-14.0, 0.0, HEAD_Z), facing(0.0, pitch_deg=-20.0), ball=ball)["ball_pol"][0]
    turned = obs((-14.0, 0.0, HEAD_Z), facing(30.0), ball=ball)["ball_pol"][0]
    assert down[2] == pytest.approx(level[2] + 20.0, abs=0.02)
    assert turned[1] == pytest.approx(-30.0, abs=0.02)  # ball now to the right
    assert down[0] == level[0] == turned[0]


@pytest.mark.parametrize(
    "ang_deg,seen",
    [(59.9, True), (60.1, False), (-59.9, True), (-60.1, False), (120.0, False), (180.0, False)],
)
def test_horizontal_fov(ang_deg: float, seen: bool) -> None:
    a = math.radians(ang_deg + 90.0)  # head facing +y (identity rotation)
    ball = (3.0 * math.cos(a), 3.0 * math.sin(a), HEAD_Z)
    o = obs((0.0, 0.0, HEAD_Z), np.eye(3), ball=ball)
    assert bool(o["ball_seen"][0]) is seen
    if seen:
        assert o["ball_pol"][0, 1] == pytest.approx(ang_deg, abs=0.006)


@pytest.mark.parametrize("ang_deg,seen", [(59.9, True), (60.1, False), (-59.9, True), (-60.1, False)])
def test_vertical_fov(ang_deg: float, seen: bool) -> None:
    a = math.radians(ang_deg)
    ball = (0.0, 2.0 * math.cos(a), HEAD_Z + 2.0 * math.sin(a))
    o = obs((0.0, 0.0, HEAD_Z), np.eye(3), ball=ball)
    assert bool(o["ball_seen"][0]) is seen


def test_min_distance_uses_perturbed_vector() -> None:
    head = (0.0, 0.0, HEAD_Z)
    assert not obs(head, np.eye(3), ball=(0.0, 0.099, HEAD_Z))["ball_seen"][0]
    assert obs(head, np.eye(3), ball=(0.0, 0.101, HEAD_Z))["ball_seen"][0]
    # an offset that shortens the vector below 0.1 m hides it (noise on)
    o = obs(head, np.eye(3), ball=(0.0, 0.103, HEAD_Z), noise=True, cal=(0.0, -0.005, 0.0))
    assert not o["ball_seen"][0]


def test_noise_statistics() -> None:
    n = 20000
    ball = (0.0, 10.0, HEAD_Z)
    o = obs(np.tile((0.0, 0.0, HEAD_Z), (n, 1)), np.eye(3), ball=ball, noise=True, seed=3)
    d, h, v = o["ball_pol"].T
    assert d.std() / 10.0 * 100 == pytest.approx(vision.SIGMA_DIST_PERCENT, rel=0.05)
    assert h.std() == pytest.approx(vision.SIGMA_H_DEG, rel=0.04)
    assert v.std() == pytest.approx(vision.SIGMA_V_DEG, rel=0.04)
    assert abs(h.mean()) < 0.005 and abs(v.mean()) < 0.005 and abs(d.mean() - 10.0) < 0.002
    lp = o["line_pol"][:, : int(o["line_count"].min())]
    assert lp[..., 1].std(axis=0).mean() == pytest.approx(vision.SIGMA_H_DEG, rel=0.1)


def test_calibration_offset_semantics() -> None:
    """Landmark/ball distance: unperturbed vector; angles shifted; line distance includes it."""
    n = 4000
    heads = np.tile((0.0, 0.0, HEAD_Z), (n, 1))
    cal = (0.005, 0.0, 0.0)  # world +x = head right (identity rotation)
    o = obs(heads, np.eye(3), ball=(0.0, 1.0, HEAD_Z), noise=True, seed=5, cal=cal)
    d, h, _ = o["ball_pol"].T
    assert d.mean() == pytest.approx(1.0, abs=0.0005)  # not sqrt(1 + 0.005^2)... and no shift
    assert h.mean() == pytest.approx(-math.degrees(math.atan2(0.005, 1.0)), abs=0.01)
    # line distance includes the offset: halfway line seen from (-1, 0) facing +x, offset along +x
    o = obs(np.tile((-1.0, 0.0, HEAD_Z), (n, 1)), facing(0.0), noise=True, seed=6, cal=(0.005, 0.0, 0.0))
    d_clip = o["line_pol"][:, 0, :, 0].mean()
    o0 = obs((-1.0, 0.0, HEAD_Z), facing(0.0))
    assert d_clip == pytest.approx(o0["line_pol"][0, 0, :, 0].mean() * 1.005 / 1.0, abs=0.004)
    assert d_clip > o0["line_pol"][0, 0, :, 0].mean() + 0.002


def test_line_clipped_at_cone() -> None:
    """Halfway line 5 m ahead: endpoints (0, ±10) are at ±63.4° and get clipped to ±60°."""
    o = obs((-5.0, 0.0, HEAD_Z), facing(0.0))
    lines = o["line_pol"][0, : o["line_count"][0]]
    first = lines[0]  # halfway line is the first segment and visible
    y = 5.0 * math.tan(math.radians(60.0))
    d = math.sqrt(25.0 + y * y + HEAD_Z**2)
    np.testing.assert_allclose(np.sort(first[:, 1]), [-60.0, 60.0], atol=0.006)
    np.testing.assert_allclose(first[:, 0], d, atol=0.006)
    assert np.all(o["line_pol"][0, o["line_count"][0] :] == 0.0)


def test_line_behind_is_clipped_by_focal_plane() -> None:
    """Standing next to the +y side line facing +x: the line runs from behind to far ahead.

    The near end is clipped at y = 0.1 m, then at the image rectangle (here its bottom edge,
    where the elevation is below 60° because the point is off-centre: the server's quirk)."""
    o = obs((-5.0, 9.9, HEAD_Z), facing(0.0))
    seg = field.LINE_SEGMENTS_M[3]  # (15, 10) -> (-15, 10)
    assert o["line_count"][0] >= 1
    lines = o["line_pol"][0, : o["line_count"][0]]
    far = math.dist((-5.0, 9.9, HEAD_Z), seg[0])
    # the far end is the real endpoint, the near end is on the cone border
    match = [ln for ln in lines if abs(ln[0, 0] - far) < 0.01]
    assert match, lines
    d, h, v = match[0][1]
    hr, vr = math.radians(h + 90.0), math.radians(v)
    x, y, z = math.cos(vr) * math.cos(hr), math.cos(vr) * math.sin(hr), math.sin(vr)
    # clipped onto the border of the image rectangle (±tan 60° in x and in z at the focal plane)
    assert max(abs(x), abs(z)) / y == pytest.approx(math.tan(math.radians(60.0)), rel=2e-3)


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-16, 16), y=st.floats(-11, 11), heading=st.floats(-180, 180), pitch=st.floats(-45, 45)
)
def test_clipped_endpoints_lie_on_segments_inside_cone(x: float, y: float, heading: float, pitch: float) -> None:
    pos = np.array([[x, y, HEAD_Z]])
    rot = facing(heading, pitch)[None]
    pol, ok = vision._lines(pos, rot, None)
    for k in np.nonzero(ok[0])[0]:
        for e in range(2):
            d, h, v = pol[0, k, e]
            assert abs(h) <= 60.0 + 1e-6 and abs(v) <= 60.0 + 1e-6
            hr, vr = math.radians(h + 90.0), math.radians(v)
            p_head = d * np.array([math.cos(vr) * math.cos(hr), math.cos(vr) * math.sin(hr), math.sin(vr)])
            p = pos[0] + rot[0] @ p_head
            a, b = field.LINE_SEGMENTS_M[k]
            t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
            assert np.linalg.norm(p - (a + t * (b - a))) < 1e-6


def test_determinism_and_rng_consumption() -> None:
    pos = np.array([[-5.0, 1.0, HEAD_Z], [3.0, -2.0, HEAD_Z]])
    rot = np.stack([facing(10.0), facing(170.0)])
    cal = vision.draw_calibration_offset(np.random.default_rng(1), 2)
    assert np.all(np.abs(cal) <= 0.005)
    a = vision.observe(pos, rot, np.zeros(3), np.random.default_rng(42), cal)
    b = vision.observe(pos, rot, np.zeros(3), np.random.default_rng(42), cal)
    c = vision.observe(pos, rot, np.zeros(3), np.random.default_rng(43), cal)
    for k in ("landmark_pol", "ball_pol", "line_pol", "line_count", "landmark_seen"):
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(a["line_pol"], c["line_pol"])
    # rounding to 2 decimals
    vals = a["line_pol"][a["line_pol"] != 0]
    np.testing.assert_allclose(vals * 100, np.round(vals * 100), atol=1e-6)


def test_players_seen_with_own_parts() -> None:
    parts_a = np.array([[-5, 0, 0.54], [-4.902, 0.14, 0.469], [-5.098, 0.14, 0.469], [-4.945, 0.025, 0.01], [-5.055, 0.025, 0.01]])
    me = np.array([[-5.0, 0.0, 0.54]]) + 0  # robot A's head
    parts_b = parts_a + np.array([3.0, 0.5, 0.0])
    players = vision.Players(pos_m=np.stack([parts_a, parts_b]), team=("Us", "Them"), unum=(1, 4))
    rot = facing(90.0)[None]  # A looks along +y world ... B at +x is to the right (out of view at 80°)
    o = vision.observe(me, rot, np.zeros(3), np.random.default_rng(0), np.zeros((1, 3)), noise=False, players=players, own_index=np.array([0]))
    assert all(t != "Them" for t, _, _ in o["players"][0])
    rot = facing(0.0)[None]  # now B is ahead
    o = vision.observe(me, rot, np.zeros(3), np.random.default_rng(0), np.zeros((1, 3)), noise=False, players=players, own_index=np.array([0]))
    by_team = {t: (u, p) for t, u, p in o["players"][0]}
    assert by_team["Them"][0] == 4 and list(by_team["Them"][1]) == ["head", "rlowerarm", "llowerarm", "rfoot", "lfoot"]
    assert "Us" not in by_team or "head" not in by_team["Us"][1]  # own head is at 0 m
    d, h, v = by_team["Them"][1]["head"]
    assert d == pytest.approx(math.hypot(3.0, 0.5), abs=0.006) and h == pytest.approx(math.degrees(math.atan2(0.5, 3.0)), abs=0.006)
    o2 = vision.observe(me, rot, np.zeros(3), np.random.default_rng(0), np.zeros((1, 3)), noise=False, players=players, own_index=np.array([0]), include_self=False)
    assert [t for t, _, _ in o2["players"][0]] == ["Them"]
    assert o2["player_seen"].shape == (1, 2, 5)


def test_own_lower_arms_visible_like_the_real_server() -> None:
    """Arms stretched forward (zero pose): own lower arms at ~0.15 m are seen (trace: d 0.18)."""
    head = np.array([-14.0, 0.0, 0.54])
    torso = head - np.array([0, 0, 0.155])
    parts = np.array([head, torso + (0.098, 0.14, 0.084), torso + (-0.098, 0.14, 0.084), torso + (0.055, 0.025, -0.375), torso + (-0.055, 0.025, -0.375)])
    rot = facing(0.0)  # forward = world +x: model (x right, y fwd) -> world (x -> -y, y -> +x)
    world = head + (parts - head) @ rot.T  # parts given in the model frame (x right, y forward)
    players = vision.Players(pos_m=world[None], team=("Rec",), unum=(1,))
    o = vision.observe(head[None], rot[None], np.zeros(3), np.random.default_rng(0), np.zeros((1, 3)), noise=False, players=players)
    (team, unum, seen), = o["players"][0]
    assert set(seen) == {"rlowerarm", "llowerarm"}
    assert seen["rlowerarm"][1] < 0 < seen["llowerarm"][1]


def test_cheats_team_frame() -> None:
    pos = np.array([[-14.0, 2.0, 0.54], [5.0, -1.0, 0.5]])
    rot = np.stack([facing(10.0), facing(170.0)])
    c = vision.cheats(pos, rot, np.array([1.0, 2.0, 0.042]), np.array([1.0, -1.0]))
    np.testing.assert_allclose(c["mypos"], [[-14.0, 2.0, 0.54], [-5.0, 1.0, 0.5]])
    np.testing.assert_allclose(c["myorien"], [10.0, -10.0], atol=1e-9)
    np.testing.assert_allclose(c["ballpos"], [[1.0, 2.0, 0.04], [-1.0, -2.0, 0.04]])


def test_speed_64_robots() -> None:
    rng = np.random.default_rng(0)
    n = 64
    pos = np.column_stack([rng.uniform(-15, 15, n), rng.uniform(-10, 10, n), np.full(n, HEAD_Z)])
    rot = np.stack([facing(h, p) for h, p in zip(rng.uniform(-180, 180, n), rng.uniform(-30, 30, n))])
    parts = pos[:, None, :] + rng.normal(0, 0.2, (n, 5, 3))
    players = vision.Players(parts, tuple("AB"[i % 2] for i in range(n)), tuple(range(n)))
    cal = vision.draw_calibration_offset(rng, n)
    vision.observe(pos, rot, np.zeros(3), rng, cal)
    reps = 20
    t0 = time.perf_counter()
    for _ in range(reps):
        vision.observe(pos, rot, np.zeros(3), rng, cal)
    us = (time.perf_counter() - t0) / reps / n * 1e6
    t0 = time.perf_counter()
    for _ in range(reps):
        vision.observe(pos, rot, np.zeros(3), rng, cal, players=players)
    us_p = (time.perf_counter() - t0) / reps / n * 1e6
    t0 = time.perf_counter()
    for _ in range(reps):
        vision.observe(pos, rot, np.zeros(3), rng, cal, players=players, player_lists=False)
    us_a = (time.perf_counter() - t0) / reps / n * 1e6
    logging.getLogger(__name__).info(
        "vision N=64: %.1f us/robot; seeing 64 robots' parts: %.1f us/robot (arrays only %.1f)", us, us_p, us_a
    )
    assert us < 200.0
