"""The server codec interface: everything that depends on which server speaks.

``ServerCodec`` is what the runtime and the simulator program against; ``SimSparkCodec``
implements it for rcssserver3d 0.7.1. A close cousin (e.g. RCSSServerMJ) slots in as
another implementation registered in ``get_codec``. Framing is shared by both servers
and lives in ``framing``.
"""

from __future__ import annotations

from typing import Protocol, Sequence

from agent.perception import Perception
from agent.protocol import commands, perception_codec, trainer
from agent.protocol.commands import AgentCommand
from agent.protocol.trainer import TrainerCommand
from agent.robot import RobotSpec


class ServerCodec(Protocol):
    """Text formats of one server family."""

    name: str
    syn: str

    def parse_perception(self, text: str) -> Perception: ...
    def encode_perception(self, perception: Perception, robot: RobotSpec) -> str: ...
    def parse_agent_commands(self, text: str) -> list[AgentCommand]: ...
    def parse_trainer_commands(self, text: str) -> list[TrainerCommand]: ...
    def scene_command(self, robot: RobotSpec) -> str: ...
    def init_command(self, unum: int, team: str) -> str: ...
    def beam_command(self, x_m: float, y_m: float, heading_deg: float) -> str: ...
    def say_command(self, message: str) -> str: ...
    def joint_speed_command(self, effector_names: Sequence[str], speeds_rad_s: Sequence[float]) -> str: ...


class SimSparkCodec:
    """rcssserver3d 0.7.1 / spark 0.3.0 (reference §3)."""

    name = "rcssserver3d"
    syn = commands.SYN
    parse_perception = staticmethod(perception_codec.parse_perception)
    encode_perception = staticmethod(perception_codec.encode_perception)
    parse_agent_commands = staticmethod(commands.parse_agent_commands)
    parse_trainer_commands = staticmethod(trainer.parse_trainer_commands)
    scene_command = staticmethod(commands.scene_command)
    init_command = staticmethod(commands.init_command)
    beam_command = staticmethod(commands.beam_command)
    say_command = staticmethod(commands.say_command)
    joint_speed_command = staticmethod(commands.joint_speed_command)


def get_codec(server: str = "rcssserver3d") -> ServerCodec:
    """The codec for a server family (today only ``rcssserver3d``, alias ``simspark``)."""
    if server in ("rcssserver3d", "simspark"):
        return SimSparkCodec()
    raise ValueError(f"no codec for server {server!r} (known: rcssserver3d)")
