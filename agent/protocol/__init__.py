"""Protocol codec for SimSpark / rcssserver3d (reference §3).

* ``parse_perception`` / ``encode_perception``: server -> agent messages <-> ``Perception``
* agent commands: ``scene_command`` ... ``joint_speed_command``, ``SYN``; ``parse_agent_commands``
* trainer (monitor port) commands: ``agent_move_command`` ...; ``parse_trainer_commands``
* framing: ``encode_frame``, ``FrameDecoder``
* ``ServerCodec`` / ``get_codec``: the per-server interface
* errors: ``ProtocolError`` (a ValueError) and ``FrameTooLarge``
"""

from agent.protocol.codec import ServerCodec, SimSparkCodec, get_codec
from agent.protocol.commands import (
    SYN, AgentCommand, BeamCommand, InitCommand, JointCommand, SayCommand, SceneCommand, SynCommand,
    beam_command, init_command, is_valid_say_message, joint_speed_command, parse_agent_commands,
    say_command, scene_command,
)
from agent.protocol.errors import FrameTooLarge, ProtocolError
from agent.protocol.framing import DEFAULT_MAX_FRAME_BYTES, MAX_CLIENT_FRAME_BYTES, FrameDecoder, encode_frame
from agent.protocol.perception_codec import encode_perception, parse_perception
from agent.protocol.trainer import (
    DROP_BALL, KILLSIM, REQ_FULL_STATE, AgentTrainerCommand, BallCommand, KickOffCommand,
    PlayModeCommand, ScoreCommand, SimpleTrainerCommand, TargetCommand, TimeCommand, TrainerCommand,
    agent_move_command, agent_pos_command, ball_command, ball_pos_command, ball_vel_command,
    kick_off_command, kill_command, parse_trainer_commands, play_mode_command, repos_command,
    score_command, select_command, time_command,
)

__all__ = [
    "SYN", "AgentCommand", "BeamCommand", "InitCommand", "JointCommand", "SayCommand", "SceneCommand",
    "SynCommand", "beam_command", "init_command", "is_valid_say_message", "joint_speed_command",
    "parse_agent_commands", "say_command", "scene_command",
    "FrameTooLarge", "ProtocolError", "DEFAULT_MAX_FRAME_BYTES", "MAX_CLIENT_FRAME_BYTES", "FrameDecoder", "encode_frame",
    "encode_perception", "parse_perception", "ServerCodec", "SimSparkCodec", "get_codec",
    "DROP_BALL", "KILLSIM", "REQ_FULL_STATE", "AgentTrainerCommand", "BallCommand", "KickOffCommand",
    "PlayModeCommand", "ScoreCommand", "SimpleTrainerCommand", "TargetCommand", "TimeCommand",
    "TrainerCommand", "agent_move_command", "agent_pos_command", "ball_command", "ball_pos_command",
    "ball_vel_command", "kick_off_command", "kill_command", "parse_trainer_commands",
    "play_mode_command", "repos_command", "score_command", "select_command", "time_command",
]
