"""simulator.referee: play modes, clock, beam, BeforeKickOff, kick-off, goals, ball out, fall rule."""

from __future__ import annotations

import numpy as np
import pytest

from simulator import field
from simulator.referee import (
    Referee,
    RuleConfig,
    apply_beam_noise,
    beam_allowed,
    check_team_composition,
    clamp_beam,
    reposition_outside_m,
    team_to_world,
)

BALL0 = np.array([0.0, 0.0, 0.042])


def ref(seed: int = 0, **kw) -> Referee:
    return Referee(np.random.default_rng(seed), RuleConfig(**kw))


def step(r: Referee, pos, side, unum, ball=BALL0, touch=None, n: int = 1):
    acts = None
    for _ in range(n):
        acts = r.update(np.asarray(pos, float), np.asarray(side), np.asarray(unum), ball, touch)
    return acts


def test_beam_rules() -> None:
    assert beam_allowed("BeforeKickOff") and beam_allowed("Goal_Left") and beam_allowed("Goal_Right")
    assert not beam_allowed("PlayOn") and not beam_allowed("KickOff_Left")
    rng = np.random.default_rng(1)
    draws = np.array([apply_beam_noise(-5.0, 2.0, 30.0, rng) for _ in range(4000)])
    assert np.all(np.abs(draws[:, 0] + 5.0) <= 0.05) and np.all(np.abs(draws[:, 2] - 30.0) <= 10.0)
    assert draws[:, 1].std() == pytest.approx(0.1 / np.sqrt(12), rel=0.05)  # uniform ±0.05
    assert clamp_beam(3.0, -12.0) == (0.0, -10.0) and clamp_beam(-20.0, 12.0) == (-15.0, 10.0)
    x, _, _ = apply_beam_noise(0.0, 0.0, 0.0, np.random.default_rng(2))
    assert x <= 0.0
    assert team_to_world(-3.0, 1.0, 0.0, 0) == (-3.0, 1.0, -90.0)
    assert team_to_world(-3.0, 1.0, 0.0, 1) == (3.0, -1.0, 90.0)


@pytest.mark.parametrize(
    "types,ok",
    [
        ([0] * 7 + [1, 1, 2, 2], True),  # 7 of one type, 9 in the two most used: allowed
        ([0] * 8 + [1, 2, 3], False),  # 8 of one type
        ([0] * 5 + [1] * 5 + [2], False),  # 10 in the two most used
        ([0] * 4 + [1] * 4 + [2] * 3, True),
        ([0] * 5 + [1] * 4 + [2, 3], True),
        ([0] * 11 + [1], False),  # 12 players
        ([0, 0, 1], True),  # partial team: can still reach 3 types
        ([0] * 5 + [1] * 4 + [1, 1], False),
    ],
)
def test_team_composition(types: list[int], ok: bool) -> None:
    msg = check_team_composition(types)
    assert (msg is None) is ok, msg


def test_clock_stops_in_before_kick_off_and_halves() -> None:
    r = ref()
    step(r, [[-5, 0, 0.4]], [0], [2], n=50)
    assert r.state.game_time_s == 0.0 and r.state.play_mode == "BeforeKickOff"
    r.kick_off("None")
    assert r.state.play_mode == "KickOff_Left"
    step(r, [[-5, 0, 0.4]], [0], [2], n=10)
    assert r.state.game_time_s == pytest.approx(0.2)
    r.set_play_mode("PlayOn")
    r.set_time(299.98)
    step(r, [[-5, 0, 0.4]], [0], [2])
    assert r.state.play_mode == "BeforeKickOff" and r.state.half == 2
    step(r, [[-5, 0, 0.4]], [0], [2], n=5)
    assert r.state.game_time_s == pytest.approx(300.0)
    r.kick_off("None")
    assert r.state.play_mode == "KickOff_Right"  # other team starts the second half
    r.set_play_mode("PlayOn")
    r.set_time(599.99)
    step(r, [[-5, 0, 0.4]], [0], [2])
    assert r.state.play_mode == "GameOver"
    t = r.state.game_time_s
    step(r, [[-5, 0, 0.4]], [0], [2], n=5)
    assert r.state.game_time_s == t


def test_before_kick_off_holds_ball_and_pushes_back() -> None:
    r = ref(seed=3)
    pos = [[2.0, -4.0, 0.4], [-0.05, 1.0, 0.4], [-3.0, 0.0, 0.4], [-1.0, 2.0, 0.4], [0.5, 0.0, 0.4]]
    side, unum = [0, 0, 0, 1, 1], [1, 2, 3, 1, 2]
    a = step(r, pos, side, unum, ball=np.array([1.0, 1.0, 0.042]))
    assert a.ball_pos_m == field.CENTRE_SPOT_M
    moved = {m.index: m.pos_m for m in a.robot_moves}
    assert set(moved) == {0, 1, 3}  # left robots reaching x > 0 (body ±0.1) and the right robot at x < 0
    for i in (0, 1):
        assert -4.4 <= moved[i][0] <= -2.2 and moved[i][1] == pos[i][1] and moved[i][2] == 0.4
    assert 2.2 <= moved[3][0] <= 4.4


def test_kick_off_touch_goes_play_on_and_timeout_drops_ball() -> None:
    r = ref()
    r.kick_off("Left")
    a = step(r, [[-0.2, 0, 0.4], [3.0, 0, 0.4]], [0, 1], [9, 9])
    assert a.ball_pos_m == field.CENTRE_SPOT_M
    step(r, [[-0.2, 0, 0.4], [3.0, 0, 0.4]], [0, 1], [9, 9], touch=[True, False])
    assert r.state.play_mode == "PlayOn" and r.last_touch_side == 0
    r2 = ref()
    r2.kick_off("Right")
    step(r2, [[-3, 0, 0.4]], [0], [9], n=int(15 / 0.02) + 1)
    assert r2.state.play_mode == "PlayOn"


def test_kick_off_clears_defenders_from_centre_circle() -> None:
    r = ref(seed=5)
    r.kick_off("Left")
    a = step(r, [[-1.0, 0.5, 0.4], [2.5, 0.0, 0.4], [0.5, 0.0, 0.4]], [1, 0, 0], [3, 2, 3])
    moved = {m.index: m.pos_m for m in a.robot_moves}
    assert 0 in moved and moved[0][0] >= 2.2  # right-team defender: out of left half/circle
    assert 1 in moved and moved[1][0] <= -2.2  # kicker reaching out of the circle into the right half
    assert 2 not in moved  # kicker entirely inside the centre circle may stay


def test_goal_pause_then_kick_off_for_conceding_team() -> None:
    r = ref()
    r.set_play_mode("PlayOn")
    robots = ([[5.0, 0, 0.4]], [0], [9])
    step(r, *robots, ball=np.array([14.9, 0.2, 0.1]))
    a = step(r, *robots, ball=np.array([15.2, 0.3, 0.1]))
    assert r.state.play_mode == "Goal_Left" and r.state.score == [1, 0] and "goal left" in a.events
    step(r, *robots, ball=np.array([15.4, 0.3, 0.1]), n=149)
    assert r.state.play_mode == "Goal_Left"
    a = step(r, *robots, ball=np.array([15.4, 0.3, 0.1]))
    assert r.state.play_mode == "KickOff_Right" and a.ball_pos_m == field.CENTRE_SPOT_M
    # over the crossbar is no goal: goal kick
    r = ref()
    r.set_play_mode("PlayOn")
    step(r, *robots, ball=np.array([14.9, 0.2, 0.9]))
    a = step(r, *robots, ball=np.array([15.2, 0.2, 0.9]))
    assert r.state.play_mode == "goal_kick_right" and r.state.score == [0, 0]
    a = step(r, *robots, ball=np.array([15.2, 0.2, 0.9]))
    assert a.ball_pos_m == (field.GOAL_KICK_X_M, 0.0, field.BALL_RADIUS_M)


def test_ball_out_side_line_and_corner() -> None:
    r = ref()
    r.set_play_mode("PlayOn")
    robots = ([[5.0, 0, 0.4], [6.0, 0, 0.4]], [0, 1], [9, 9])
    step(r, *robots, ball=np.array([4.0, 9.0, 0.042]), touch=[True, False])
    step(r, *robots, ball=np.array([4.0, 10.1, 0.042]))
    assert r.state.play_mode == "KickIn_Right"
    a = step(r, *robots, ball=np.array([4.0, 10.1, 0.042]))
    assert a.ball_pos_m == pytest.approx((4.0, field.KICK_IN_Y_M, field.BALL_RADIUS_M))
    # touch within the first second does not start play, later it does
    step(r, *robots, ball=np.array([4.0, 9.958, 0.042]), touch=[False, True], n=10)
    assert r.state.play_mode == "KickIn_Right"
    step(r, *robots, ball=np.array([4.0, 9.958, 0.042]), n=45)
    step(r, *robots, ball=np.array([4.0, 9.958, 0.042]), touch=[False, True])
    assert r.state.play_mode == "PlayOn"
    # right team (defending +x) touches last and the ball crosses its goal line -> corner for left
    step(r, *robots, ball=np.array([14.0, -4.0, 0.042]), touch=[False, True])
    step(r, *robots, ball=np.array([15.1, -4.0, 0.042]))
    assert r.state.play_mode == "corner_kick_left"
    a = step(r, *robots, ball=np.array([15.1, -4.0, 0.042]))
    assert a.ball_pos_m == pytest.approx((field.CORNER_KICK_X_M, -field.CORNER_KICK_Y_M, field.BALL_RADIUS_M))


def test_fall_rule_lift_and_reposition() -> None:
    r = ref()
    r.set_play_mode("PlayOn")
    lying = ([[-5.0, 2.0, 0.1]], [0], [4])
    limit = int(15 / 0.02)
    for _ in range(limit):
        a = step(r, *lying, ball=np.array([0.0, 3.0, 0.042]))
        assert not a.robot_moves
    a = step(r, *lying, ball=np.array([0.0, 3.0, 0.042]))
    assert a.robot_moves[0].pos_m == (-5.0, 2.0, 1.0) and a.robot_moves[0].reason == "foul hold"
    for k in range(1, 25):
        a = step(r, [[-5.0, 2.0, 1.0]], [0], [4], ball=np.array([0.0, 3.0, 0.042]))
        assert a.robot_moves[0].pos_m[2] == pytest.approx(1.0 + 0.01 * k)
    a = step(r, [[-5.0, 2.0, 1.0]], [0], [4], ball=np.array([0.0, 3.0, 0.042]))
    assert a.robot_moves[0].pos_m == pytest.approx((-0.6 * 3, -10.5, 0.4))
    assert reposition_outside_m(1, 1, -1.0) == pytest.approx((3.6, 10.5, 0.4))


def test_fall_rule_goalie_and_standing_reset_and_paused() -> None:
    r = ref()
    r.set_play_mode("PlayOn")
    sitting = ([[-14.0, 0.0, 0.2]], [0], [1])  # goalie not standing: 60 s limit
    step(r, *sitting, n=int(30 / 0.02) + 5)
    assert r.fall.hold[0, 1] < 0
    # standing up > 0.5 s resets the not-standing counter
    step(r, [[-14.0, 0.0, 0.35]], [0], [1], n=26)
    assert r.fall.not_standing[0, 1] == 0
    # paused modes reset counters
    step(r, *sitting, n=100)
    r.set_play_mode("Goal_Right")
    step(r, *sitting)
    assert r.fall.not_standing[0, 1] == 0


def test_trainer_commands_and_drop_ball() -> None:
    r = ref(seed=2)
    r.set_score(2, 1)
    assert r.state.score == [2, 1]
    r.set_score(-1, 0)
    assert r.state.score == [2, 1]
    r.set_time(-3)
    assert r.state.game_time_s == 0.0
    r.set_play_mode("PlayOn")
    with pytest.raises(ValueError):
        r.set_play_mode("Halftime")
    r.drop_ball((-14.5, 1.0, 0.042))  # inside the left penalty area: moved to its front corner
    a = step(r, [[-13.5, 1.5, 0.4], [-13.0, 2.5, 0.4], [-8.0, 0.0, 0.4]], [0, 1, 0], [2, 2, 3])
    assert a.ball_pos_m == pytest.approx((-13.2, 3.0, 0.042)) and r.state.play_mode == "PlayOn"
    moved = {m.index: m.pos_m for m in a.robot_moves}
    assert set(moved) == {0, 1}  # both within 2 m of the ball, the far robot stays
    assert -13.2 + 2.2 <= moved[1][0] <= -13.2 + 4.2  # right team moved towards its own goal
    assert moved[0][0] == -13.5 and moved[0][1] < 1.0  # left team: would leave the field, moved sideways


def test_push_back_matches_real_server_trace() -> None:
    """nao0_turns/nao0_look_h120: a left robot put at x > 0 in BeforeKickOff ends at x ∈ [-4.4, -2.2]."""
    import json
    import re

    from agent.paths import traces_dir

    path = traces_dir() / "nao0_turns.jsonl"
    if not path.exists():
        pytest.skip("traces not available")
    xs = []
    with open(path) as fh:
        next(fh)
        for line in fh:
            m = re.search(r"mypos ([-\d.]+) ([-\d.]+)", json.loads(line)["recv"])
            if m:
                xs.append(float(m.group(1)))
    pushed = [x for x in xs if -4.4 <= x <= -2.2]
    assert pushed and max(xs[-20:]) < 0.0  # robot teleported to (0, 0) and (6, 6) never stays at x >= 0
    r = ref(seed=11)
    a = step(r, [[6.0, 6.0, 0.4]], [0], [1])
    assert len(a.robot_moves) == 1 and -4.4 <= a.robot_moves[0].pos_m[0] <= -2.2
    a = step(r, [[0.0, 0.0, 0.4]], [0], [1])  # on the halfway line: body reaches x > 0
    assert len(a.robot_moves) == 1
