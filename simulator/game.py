"""One match on the embedded server: the World, the referee, teams, say/hear, trainer commands.

The server (:mod:`simulator.server`) calls, per cycle: ``handle_agent_frame`` /
``handle_trainer_frame`` for every frame read at StartCycle, ``arm_training_placements``
once StartCycle has every reply it waits for, ``pre_physics`` (scene, init, beam requests), ``step`` (World step + referee) and ``end_cycle`` (every agent's
next message, already framed). Bodies come and go with connections: the World is a
fixed MuJoCo model, so adding or removing a robot rebuilds it and carries every other
robot's state (pose, velocities, joint commands, freeze flag, vision calibration) over.

Frames: world positions unless a name says team frame (right team: x, y negated).
"""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass

import mujoco
import numpy as np

from agent.perception import GameState as MsgGameState
from agent.perception import Hear
from agent.robot import ROBOT_TYPES, SEEN_PARTS
from simulator import field as fld
from simulator import referee as rules
from simulator.messages import Cheats, perception_from_batch, vision_from_batch
from simulator.monitor import MonitorGameState, MonitorRobot, MonitorScene
from simulator.session import AgentState, PendingInit, encode_frame

log = logging.getLogger(__name__)

#: Where a new body appears (torso centre, facing +y) before ``init`` moves it (§3.4).
SPAWN_POS_M = (0.0, -1.0, 1.5)
#: Where an agent whose ``init`` was rejected is put.
REJECTED_POS_M = (0.0, 0.0, 10.0)
SAY_MAX_CHARS = 20
SAY_RANGE_M = 50.0
MAX_UNUM = 11
_SIDES = ("left", "right")
_TRAINER_TEAMS = {"Left": 0, "Right": 1}


def _frame(text: str) -> bytes:
    return encode_frame(text.encode("ascii", errors="replace"))


@dataclass(frozen=True)
class TrainingPlacement:
    """A training-env reset of one agent's robot (``Game.request_training_placement``)."""

    unum: int
    side: str  # "left" | "right"
    x_m: float  # world frame
    y_m: float
    facing_deg: float  # 0 = +x
    pose_deg: tuple[float, ...]  # the robot's joint_names order
    ball_pos_m: tuple[float, float, float] | None = None
    noise_seed: int | None = None  # None: the game's seed


@dataclass
class Body:
    """A robot in the World, owned by one agent."""

    state: AgentState
    robot_type: int

    @property
    def side_index(self) -> int | None:
        return None if self.state.side is None else _SIDES.index(self.state.side)


def _valid_say(msg: str) -> bool:
    from agent.protocol import is_valid_say_message

    return is_valid_say_message(msg)


class Game:
    """World + referee + registrations for the server loop."""

    def __init__(self, seed: int = 0, vision_cheats: bool = False, play_mode: str = "BeforeKickOff",
                 cycle_s: float = 0.02) -> None:
        self.seed = int(seed)
        self.vision_cheats = bool(vision_cheats)
        self.cycle_s = float(cycle_s)
        self.rng = np.random.default_rng([self.seed, 1])
        self.referee = rules.Referee(np.random.default_rng([self.seed, 2]), rules.RuleConfig(cycle_s=self.cycle_s))
        self.referee.set_play_mode(play_mode)
        self.world = None  # simulator.world.World | None (no bodies: no World)
        self.bodies: list[Body] = []  # index = World robot index
        self.team_names: list[str | None] = [None, None]
        self._init_count = [0, 0]
        self.cycle = 0
        self.time_s = 0.0
        self.quit_requested = False
        self._kicked: list[int] = []
        self._full_state_requested = False
        self._selected: int | None = None  # agent id
        self._ball_pos = np.array(fld.CENTRE_SPOT_M)
        self._ball_vel = np.zeros(3)
        self._rebuilds = 0
        self._index: _WorldIndex | None = None
        self._placements: list[TrainingPlacement] = []  # requested (any thread)
        self._placements_lock = threading.Lock()
        self._armed: list[TrainingPlacement] = []  # taken at this cycle's StartCycle (after the sync wait)
        #: noise of the seen players' parts: its own stream, so that a robot's landmark and
        #: line noise does not depend on how many robots are on the field (batched parity)
        self._player_rng = np.random.default_rng([self.seed, 3])

    # ------------------------------------------------------------------ world bookkeeping
    def _body_of(self, state: AgentState) -> int | None:
        for i, b in enumerate(self.bodies):
            if b.state is state:
                return i
        return None

    def _rebuild(self, bodies: list[Body], carry: list[int | None]) -> None:
        """New World for ``bodies``; ``carry[k]`` = old index of body k (None: new body)."""
        from simulator.world import World

        old = self.world
        if old is not None:
            self._ball_pos, self._ball_vel = old.ball_pos_m(), old.ball_vel_mps()
        self.bodies = bodies
        for k, b in enumerate(bodies):
            b.state.robot_slot = k
        if not bodies:
            self.world = None
            return
        self._rebuilds += 1
        new = World([b.robot_type for b in bodies], independent=False, seed=self.seed * 7919 + self._rebuilds,
                    vision=True, vision_noise=True)
        cmd = np.zeros_like(new.joint_speed_commands())
        old_cmd = old.joint_speed_commands() if old is not None else None
        n_new = 0
        for k, src in enumerate(carry):
            if src is None or old is None:
                x, y, z = SPAWN_POS_M
                x += 1.0 * n_new  # several new bodies in one cycle must not overlap
                n_new += 1
                new.place(k, x, y, z, 0.0, keep_joints=False)
                continue
            qa, qb = old.qpos_range(src)
            va, vb = old.qvel_range(src)
            na, nb = new.qpos_range(k)
            ma, mb = new.qvel_range(k)
            new.data.qpos[na:nb] = old.data.qpos[qa:qb]
            new.data.qvel[ma:mb] = old.data.qvel[va:vb]
            for c, name in enumerate(new.layout.joint_names):
                if name in old.layout.joint_names and name in new.specs[k].joint_names:
                    cmd[k, c] = old_cmd[src, old.layout.joint_names.index(name)]
            new.frozen[k] = old.frozen[src]
            new.cal_offset_m[k] = old.cal_offset_m[src]
            # sensor memory (ACC lag, FRP hold, idle counter), so that the next readings do not jump
            new.load_sensor_state(k, old.sensor_state(src))
        new.set_joint_speeds(cmd)
        new.place_ball(self._ball_pos, self._ball_vel)
        mujoco.mj_forward(new.model, new.data)
        self.world = new
        self._index = _WorldIndex(new)
        log.info("world rebuilt with %d robot(s): types %s", len(bodies), [b.robot_type for b in bodies])

    def _translate(self, i: int, pos_m) -> None:
        """Move robot ``i`` so its torso centre is at ``pos_m``; orientation and joints kept, velocities zeroed.

        A robot frozen by the auto-disable emulation stays frozen (the real server's
        robot then hangs where it was put until a joint command wakes it, §10)."""
        w = self.world
        qa, _ = w.qpos_range(i)
        va, vb = w.qvel_range(i)
        w.data.qpos[qa:qa + 3] = pos_m
        w.data.qvel[va:vb] = 0.0
        mujoco.mj_kinematics(w.model, w.data)

    def _place(self, i: int, x: float, y: float, z: float, angle_deg: float) -> None:
        """Upright at (x, y, z), torso RotZ(angle_deg) (server move/beam), velocities zeroed."""
        w = self.world
        w.place(i, x, y, z, angle_deg, keep_joints=True)
        mujoco.mj_kinematics(w.model, w.data)

    def ball_pos_m(self) -> np.ndarray:
        return self.world.ball_pos_m() if self.world is not None else self._ball_pos.copy()

    def _set_ball(self, pos_m=None, vel_mps=None) -> None:
        if self.world is None:
            if pos_m is not None:
                self._ball_pos = np.asarray(pos_m, dtype=np.float64)
            if vel_mps is not None:
                self._ball_vel = np.asarray(vel_mps, dtype=np.float64)
            return
        pos = self.world.ball_pos_m() if pos_m is None else pos_m
        vel = self.world.ball_vel_mps() if vel_mps is None else vel_mps
        self.world.place_ball(pos, vel)

    # ------------------------------------------------------------------ agent commands
    def handle_agent_frame(self, state: AgentState, frame: bytes, label: str) -> None:
        """Parse one agent message and realise every command in it now (§3.2 StartCycle)."""
        from simulator.commands import agent_commands

        text = frame.decode("ascii", errors="replace")
        for cmd in agent_commands(text, label):
            try:
                self._agent_command(state, cmd, label)
            except Exception:
                log.exception("%s: command %r failed", label, cmd)

    def _agent_command(self, state: AgentState, cmd, label: str) -> None:
        kind = cmd[0]
        if kind == "syn":
            state.synced = True
        elif kind == "joint":
            _, effector, rad_s = cmd
            i = self._body_of(state)
            if i is None:
                return
            try:
                self.world.set_joint_speed(i, effector, rad_s)
            except (KeyError, ValueError):
                log.debug("%s: robot type %s has no effector %s", label, state.robot_type, effector)
        elif kind == "scene":
            _, robot_type = cmd
            if state.robot_type is not None or state.pending_scene is not None:
                log.warning("%s: second scene ignored", label)
            elif robot_type not in ROBOT_TYPES:
                log.warning("%s: unknown robot type %r in scene", label, robot_type)
            else:
                state.pending_scene = robot_type
        elif kind == "init":
            _, unum, team_name = cmd
            if state.side is not None:
                log.warning("%s: second init ignored", label)
            else:
                state.pending_init = PendingInit(unum=unum, team_name=team_name)
        elif kind == "beam":
            state.pending_beam = cmd[1:]
        elif kind == "say":
            self._say(state, cmd[1], label)

    def _say(self, state: AgentState, msg: str, label: str) -> None:
        """Broadcast at once; heard in the perception generated at the end of this cycle (§3.9)."""
        if not _valid_say(msg):
            if len(msg) > SAY_MAX_CHARS:
                log.debug("%s: say message longer than %d characters dropped", label, SAY_MAX_CHARS)
            else:
                log.warning("%s: say message %r has invalid characters: dropped", label, msg)
            return
        i = self._body_of(state)
        if i is None or state.side is None:
            return
        t = round(self.referee.state.game_time_s, 2)
        state.heard_self = Hear(team=state.team_name, game_time_s=t, direction_deg=None, message=msg)
        pos = self.world.torso_pos_m()
        for k, b in enumerate(self.bodies):
            lst = b.state
            if k == i or lst.side is None:
                continue
            d = pos[i] - pos[k]
            if float(np.linalg.norm(d)) > SAY_RANGE_M:
                continue
            sign = 1.0 if lst.side == "left" else -1.0
            direction = round(math.degrees(math.atan2(sign * d[1], sign * d[0])), 2)
            mate = lst.side == state.side
            budget = lst.hear_mate if mate else lst.hear_opp
            if not budget.try_spend():
                continue
            h = Hear(team=state.team_name, game_time_s=t, direction_deg=direction, message=msg)
            if mate:
                lst.heard_mate = h
            else:
                lst.heard_opp = h

    # ------------------------------------------------------------------ pre-physics
    def pre_physics(self, states: list[AgentState]) -> None:
        """Execute pending scene, init and beam requests (the real pre-physics pass)."""
        new = [s for s in states if s.pending_scene is not None and s.robot_type is None]
        if new:
            bodies = list(self.bodies)
            carry: list[int | None] = list(range(len(bodies)))
            for s in new:
                s.robot_type, s.pending_scene = s.pending_scene, None
                bodies.append(Body(state=s, robot_type=s.robot_type))
                carry.append(None)
            self._rebuild(bodies, carry)
        for s in states:
            if s.pending_init is not None:
                req, s.pending_init = s.pending_init, None
                if self._body_of(s) is None:
                    log.warning("agent %d: init before scene ignored", s.agent_id)
                else:
                    self._init(s, req)
            if s.pending_beam is not None:
                beam, s.pending_beam = s.pending_beam, None
                self._beam(s, *beam)

    def _init(self, s: AgentState, req: PendingInit) -> None:
        i = self._body_of(s)
        name = req.team_name
        if name in self.team_names:
            side = self.team_names.index(name)
        elif None in self.team_names:
            side = self.team_names.index(None)
        else:
            return self._reject(s, i, f"third team name {name!r}")
        members = [b for b in self.bodies if b.state.side == _SIDES[side]]
        used = {b.state.unum for b in members}
        unum = req.unum
        if unum == 0:
            free = [u for u in range(1, MAX_UNUM + 1) if u not in used]
            if not free:
                return self._reject(s, i, f"team {name} is full")
            unum = free[0]
        if not 1 <= unum <= MAX_UNUM or unum in used:
            return self._reject(s, i, f"uniform number {req.unum} not available in team {name}")
        problem = rules.check_team_composition([b.robot_type for b in members] + [self.bodies[i].robot_type])
        if problem:
            return self._reject(s, i, f"team {name}: {problem}")
        self.team_names[side] = name
        s.side, s.unum, s.team_name, s.announce_team = _SIDES[side], unum, name, True
        x, y, z = fld.init_position_m(side, self._init_count[side])
        self._init_count[side] += 1
        self._place(i, x, y, z, fld.init_yaw_deg(side))
        log.info("agent %d: %s #%d (%s), robot type %d", s.agent_id, name, unum, _SIDES[side], s.robot_type)

    def _reject(self, s: AgentState, i: int, why: str) -> None:
        log.error("agent %d: init rejected: %s", s.agent_id, why)
        self._translate(i, REJECTED_POS_M)

    def _beam(self, s: AgentState, x: float, y: float, deg: float) -> None:
        i = self._body_of(s)
        mode = self.referee.state.play_mode
        if i is None or s.side is None:
            return
        if not (math.isfinite(x) and math.isfinite(y)):
            return
        if not rules.beam_allowed(mode):
            log.debug("agent %d: beam ignored in %s", s.agent_id, mode)
            return
        if not math.isfinite(deg):
            deg = 0.0
        side = _SIDES.index(s.side)
        tx, ty, ta = rules.apply_beam_noise(x, y, deg, self.rng, self.referee.cfg)
        wx, wy, wa = rules.team_to_world(tx, ty, ta, side)
        self._place(i, wx, wy, fld.AGENT_RADIUS_M, wa)

    # ------------------------------------------------------------------ physics + referee
    def step(self) -> None:
        """One World step, then the referee's update (it may move robots and the ball)."""
        w = self.world
        if w is not None:
            w.step()
        teamed = [k for k, b in enumerate(self.bodies) if b.state.side is not None]
        if w is not None:
            pos = w.torso_pos_m()[teamed]
            side = np.array([self.bodies[k].side_index for k in teamed])
            unum = np.array([self.bodies[k].state.unum for k in teamed])
            touch = self._index.ball_touch(w)[teamed]
            act = self.referee.update(pos, side, unum, w.ball_pos_m(), ball_touch=touch,
                                      body_rect_m=self._index.body_rects(w, teamed))
            for mv in act.robot_moves:
                self._translate(teamed[mv.index], mv.pos_m)
            if act.ball_pos_m is not None:
                w.place_ball(act.ball_pos_m, (0.0, 0.0, 0.0))
                mujoco.mj_kinematics(w.model, w.data)
            for ev in act.events:
                log.info("referee: %s", ev)
            self._apply_training_placements()
        else:  # no agent body: only the clock runs
            self.referee.state.tick(self.referee.cfg)
        self.cycle += 1
        self.time_s = round(self.cycle * self.cycle_s, 6)

    # ------------------------------------------------------------------ training placement
    def request_training_placement(self, placement: TrainingPlacement) -> None:
        """Queue a training-env reset (thread-safe; an extension, not a SimSpark command).

        Armed at the end of the next StartCycle (``arm_training_placements``: after the
        server read every agent's reply of that cycle; in sync mode, a request made before a
        lock-step agent sends its reply to message M_j is armed in the cycle that reply
        releases, placed after that cycle's step, and M_{j+2} is the placement message) and
        applied after that cycle's physics step, so its message is the
        placed robot at rest, exactly as ``training.simloop.SimBatch.reset_rows`` perceives
        it: ``simulator.placement.place_standing`` (pose, standing height, sensors and solver
        state reset, joint commands zeroed), the ball still at ``ball_pos_m``, the agent's
        vision phase moved on so that this message has vision (the batched reset's is a
        vision cycle), and the robot's vision noise restarted as in a fresh
        ``World(seed=noise_seed)`` holding only this robot: calibration offset first, then
        the per-vision-cycle noise. (With several robots on the field the World draws their
        noise from one shared stream, as the real server's ``salt::RandomEngine`` singleton does.)"""
        with self._placements_lock:
            self._placements.append(placement)

    def arm_training_placements(self) -> None:
        """Take the training placements requested so far: they are applied after this cycle's
        physics step. The server calls this at the end of StartCycle, once it has read every
        reply it waits for (in sync mode: after the sync wait), and before SenseAgent; so a
        request made by a lock-step agent's side between reading message M_j and sending its
        reply is armed in the cycle that reply releases, never in the cycle still running
        when M_j was received (a race between the server and the requesting thread)."""
        with self._placements_lock:
            self._armed, self._placements = self._armed + self._placements, []

    def _apply_training_placements(self) -> None:
        todo, self._armed = self._armed, []
        for req in todo:
            k = next((i for i, b in enumerate(self.bodies) if b.state.unum == req.unum and b.state.side == req.side), None)
            if k is None:
                log.warning("training placement: no agent %s #%d", req.side, req.unum)
                continue
            self._training_place(k, req)

    def _training_place(self, k: int, req: TrainingPlacement) -> None:
        from simulator.placement import PLACE_CLEARANCE_M, place_ball_at_rest, place_standing, standing_torso_z_m
        from simulator.session import SYNC_WARMUP_CYCLES, VISION_INTERVAL_CYCLES
        from simulator.vision import draw_calibration_offset

        w, spec, s = self.world, self.world.specs[k], self.bodies[k].state
        own = np.asarray(req.pose_deg, float)
        pose = np.zeros(len(w.layout.joint_names))
        for c, name in enumerate(w.layout.joint_names):
            if name in spec.joint_names:
                pose[c] = own[spec.joint_names.index(name)]
        z = standing_torso_z_m(spec, own) + PLACE_CLEARANCE_M
        place_standing(w, k, req.x_m, req.y_m, req.facing_deg, pose, z)
        if req.ball_pos_m is not None:
            place_ball_at_rest(w, req.ball_pos_m)
        mujoco.mj_kinematics(w.model, w.data)
        s.cycles += (-s.cycles) % VISION_INTERVAL_CYCLES
        while s.cycles < SYNC_WARMUP_CYCLES:  # must not re-enter the sync warm-up
            s.cycles += VISION_INTERVAL_CYCLES
        rng = np.random.default_rng(self.seed if req.noise_seed is None else req.noise_seed)
        w.cal_offset_m[k] = draw_calibration_offset(rng, 1)[0]
        w.rng = rng
        if w.n > 1:
            log.info("training placement of %s #%d: %d robots share the World's vision noise stream", req.side,
                     req.unum, w.n)
        log.info("training placement: %s #%d at (%.2f, %.2f) facing %.1f deg", req.side, req.unum, req.x_m, req.y_m,
                 req.facing_deg)

    def take_kicked_agents(self) -> list[int]:
        """Agent ids the trainer killed since the last call."""
        out, self._kicked = self._kicked, []
        return out

    def remove_agent(self, state: AgentState) -> None:
        """The agent's connection is gone: remove its body, free its number and type slot."""
        i = self._body_of(state)
        if self._selected == state.agent_id:
            self._selected = None
        if i is None:
            return
        bodies = [b for k, b in enumerate(self.bodies) if k != i]
        carry: list[int | None] = [k for k in range(len(self.bodies)) if k != i]
        self._rebuild(bodies, carry)
        for side in (0, 1):
            if not any(b.state.side == _SIDES[side] for b in self.bodies):
                self.team_names[side] = None
                self._init_count[side] = 0

    # ------------------------------------------------------------------ perception
    def end_cycle(self, states: list[AgentState]) -> list[tuple[AgentState, bytes]]:
        """Every agent's next message (framed), then every agent's cycle counter +1."""
        from agent.protocol import encode_perception
        from simulator.vision import Players, cheats

        out: list[tuple[AgentState, bytes]] = []
        w = self.world
        if w is not None:
            for k, b in enumerate(self.bodies):
                w.vision_phase[k] = b.state.cycles
            teamed = [k for k, b in enumerate(self.bodies) if b.state.side is not None]
            players = None
            own = np.full(len(self.bodies), -1, np.int64)
            if teamed:
                parts = np.stack([w.body_pos_m(p) for p in SEEN_PARTS], axis=1)[teamed]
                players = Players(pos_m=parts, team=tuple(self.bodies[k].state.team_name for k in teamed),
                                  unum=tuple(int(self.bodies[k].state.unum) for k in teamed))
                for row, k in enumerate(teamed):
                    own[k] = row
            w.last_vision = None
            batch = w.perceive()  # landmarks, lines, ball: the World's noise stream, as in training
            seen_rows: dict[int, list] = {}
            if w.last_vision is not None and players is not None:
                seen_rows = self._seen_players(w, np.asarray(w.last_vision["robots"]), players, own)
            cheat = None
            if self.vision_cheats:
                sign = np.array([-1.0 if b.state.side == "right" else 1.0 for b in self.bodies])
                cheat = cheats(w.head_pos_m(), w.head_rotation(), w.ball_pos_m(), sign)
            gs = self.referee.state
            for k, b in enumerate(self.bodies):
                s = b.state
                game_state = MsgGameState(score_left=gs.score[0], score_right=gs.score[1],
                                          game_time_s=round(gs.game_time_s, 2), play_mode=gs.play_mode)
                if s.announce_team:
                    game_state.unum, game_state.team, s.announce_team = s.unum, s.side, False
                vision = None
                if batch.vision[k]:
                    c = None
                    if cheat is not None:
                        c = Cheats(mypos_m=tuple(float(v) for v in cheat["mypos"][k]),
                                   myorien_deg=float(cheat["myorien"][k]),
                                   ballpos_m=tuple(float(v) for v in cheat["ballpos"][k]))
                    vision = vision_from_batch(batch, k, seen_rows.get(k, ()), c)
                spec = w.specs[k]
                p = perception_from_batch(batch, k, spec, time_s=self.time_s, game_state=game_state,
                                          hear=s.take_hear(), vision=vision, layout=w.layout)
                out.append((s, _frame(encode_perception(p, spec))))
        for s in states:
            s.cycles += 1
        return out

    def _seen_players(self, w, idx: np.ndarray, players, own: np.ndarray) -> dict[int, list]:
        """Seen robots' parts for the observers ``idx``, with the game's own noise stream."""
        from simulator.vision import observe

        obs = observe(w.head_pos_m()[idx], w.head_rotation()[idx], w.ball_pos_m(), self._player_rng,
                      w.cal_offset_m[idx], w.vision_noise, players=players, own_index=own[idx])
        return {int(k): obs["players"][row] for row, k in enumerate(idx)}

    # ------------------------------------------------------------------ monitor / trainer
    def monitor_scene(self) -> MonitorScene:
        """What a monitor message describes now (:mod:`simulator.monitor`): game state, ball, every body."""
        gs = self.referee.state
        mgs = MonitorGameState(game_time_s=gs.game_time_s, play_mode=gs.play_mode, score_left=gs.score[0],
                               score_right=gs.score[1], half=gs.half, team_left=self.team_names[0],
                               team_right=self.team_names[1])
        robots: list[MonitorRobot] = []
        sizes: dict[tuple[int, str], tuple[float, float, float]] = {}
        w = self.world
        if w is not None:
            for k, b in enumerate(self.bodies):
                names, pos, rot = w.body_poses(k)
                robots.append(MonitorRobot(agent_id=b.state.agent_id, side=b.state.side, unum=b.state.unum,
                                           robot_type=b.robot_type, body_names=names, body_pos_m=pos, body_rot=rot))
                sizes.update({(b.robot_type, bs.name): bs.size_m for bs in w.specs[k].bodies})
        ball_rot = w.ball_rotation() if w is not None else np.eye(3)
        return MonitorScene(game=mgs, ball_pos_m=self.ball_pos_m(), ball_rot=ball_rot, robots=tuple(robots),
                            body_sizes_m=sizes)

    def take_monitor_full_state_request(self) -> bool:
        """Whether a trainer sent ``(reqfullstate)`` since the last call (the next update is a header)."""
        req, self._full_state_requested = self._full_state_requested, False
        return req

    def handle_trainer_frame(self, frame: bytes, label: str) -> None:
        """Trainer commands from the monitor port (§3.10), realised now."""
        from simulator.commands import trainer_commands

        text = frame.decode("ascii", errors="replace")
        for cmd in trainer_commands(text, label):
            try:
                self._trainer_command(cmd, label)
            except Exception:
                log.exception("%s: trainer command %r failed", label, cmd)

    def _find(self, unum: int | None, team: str | None) -> int | None:
        """Body index of (unum, Left|Right), or of the selected agent when both are None."""
        if unum is None and team is None:
            for k, b in enumerate(self.bodies):
                if b.state.agent_id == self._selected:
                    return k
            return None
        side = _TRAINER_TEAMS.get(team or "")
        for k, b in enumerate(self.bodies):
            if b.state.unum == unum and b.side_index == side:
                return k
        return None

    def _trainer_command(self, cmd: dict, label: str) -> None:
        kind = cmd["kind"]
        ref = self.referee
        if kind == "agent":
            unum, team = cmd.get("unum"), cmd.get("team")
            if unum is None or team is None:
                k = self._find(None, None)
                if k is not None:  # ClearSelectedPlayers: away towards the own goal
                    b = self.bodies[k]
                    p = self.world.torso_pos_m()[k]
                    d = float(self.rng.uniform(2.2, 4.2))
                    self._translate(k, (p[0] - d if b.state.side != "right" else p[0] + d, p[1], p[2]))
                return
            k = self._find(unum, team)
            if k is None:
                log.warning("%s: no agent %s #%s", label, team, unum)
                return
            if "pos" in cmd:
                self._translate(k, cmd["pos"])
            if "move" in cmd:
                x, y, z, a = cmd["move"]
                self._place(k, x, y, z, a)
        elif kind == "ball":
            self._set_ball(cmd.get("pos"), cmd.get("vel"))
        elif kind == "playMode":
            ref.set_play_mode(cmd["mode"])
        elif kind == "kickOff":
            ref.kick_off(cmd["team"])
        elif kind == "dropBall":
            ref.drop_ball(self.ball_pos_m())
        elif kind == "time":
            ref.set_time(cmd["time"])
        elif kind == "score":
            ref.set_score(cmd["left"], cmd["right"])
        elif kind == "select":
            unum, team = cmd.get("unum"), cmd.get("team")
            if unum == -1:
                self._selected = None
            elif unum is None:
                ids = [b.state.agent_id for b in self.bodies if b.state.side is not None]
                if ids:
                    nxt = [a for a in ids if self._selected is None or a > self._selected]
                    self._selected = (nxt or ids)[0]
            else:
                k = self._find(unum, team)
                self._selected = None if k is None else self.bodies[k].state.agent_id
        elif kind == "kill":
            k = self._find(cmd.get("unum"), cmd.get("team"))
            if k is not None:
                self._kicked.append(self.bodies[k].state.agent_id)
        elif kind == "repos":
            k = self._find(cmd.get("unum"), cmd.get("team"))
            if k is not None and self.bodies[k].side_index is not None:
                b = self.bodies[k]
                self._translate(k, rules.reposition_outside_m(b.side_index, b.state.unum,
                                                              float(self.ball_pos_m()[1]), z_m=1.0))
        elif kind == "killsim":
            self.quit_requested = True
        elif kind == "reqfullstate":
            self._full_state_requested = True
        elif kind == "getAck":
            pass
        else:
            log.warning("%s: unknown trainer command %r", label, kind)


# ---------------------------------------------------------------------- world helpers
class _WorldIndex:
    """Per-World lookups the rules need every cycle (robot of each body, ball geom)."""

    def __init__(self, w) -> None:
        m = w.model
        torso = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"r{i}/torso") for i in range(w.n)]
        self.body_robot = np.full(m.nbody, -1, np.int64)
        for i, t in enumerate(torso):
            self.body_robot[m.body_rootid == t] = i
        self.robot_bodies = [np.nonzero(self.body_robot == i)[0] for i in range(w.n)]
        self.ball_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ball")
        self.geom_robot = self.body_robot[m.geom_bodyid]

    def ball_touch(self, w) -> np.ndarray:
        """(N,) robots with a contact against the ball in the last substep."""
        out = np.zeros(w.n, bool)
        d = w.data
        if not d.ncon:
            return out
        g = d.contact.geom[: d.ncon]
        hit = (g[:, 0] == self.ball_geom) | (g[:, 1] == self.ball_geom)
        if hit.any():
            other = np.where(g[hit, 0] == self.ball_geom, g[hit, 1], g[hit, 0])
            r = self.geom_robot[other]
            out[r[r >= 0]] = True
        return out

    def body_rects(self, w, idx: list[int]) -> np.ndarray:
        """(R, 4) x_min, x_max, y_min, y_max of the body centres of robots ``idx`` (bounding rect)."""
        rects = np.zeros((len(idx), 4))
        xpos = w.data.xpos
        for r, i in enumerate(idx):
            p = xpos[self.robot_bodies[i]]
            rects[r] = (p[:, 0].min(), p[:, 0].max(), p[:, 1].min(), p[:, 1].max())
        return rects
