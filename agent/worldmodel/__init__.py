"""World model: match-legal state estimation over batches of robots (numpy only).

``WorldModel(robot).update(state, batch) -> state`` consumes a ``PerceptionBatch`` per
cycle. See ``model.py`` for the filters, ``localization.py`` for the landmark fix,
``zpredictor.py`` for the torso-height interface.
"""

from agent.worldmodel.model import CYCLE_S, FilterGains, WorldModel, update
from agent.worldmodel.state import AIM_HOLD_WITHIN_M, WorldState, aim_at_point, heading_to_point_deg, reset_counter, reset_robots, with_target
from agent.worldmodel.zpredictor import LegKinematicsZ, LinearZPredictor, ZFeatures, ZPredictor, ZPredictorFileError

__all__ = [
    "CYCLE_S", "FilterGains", "LegKinematicsZ", "LinearZPredictor", "WorldModel", "WorldState", "ZFeatures", "ZPredictor",
    "ZPredictorFileError",
    "AIM_HOLD_WITHIN_M", "aim_at_point", "heading_to_point_deg", "reset_counter", "reset_robots", "update", "with_target",
]
