"""The simulated robot: a UR5-class arm grasping a cloth T-shirt on a table (MuJoCo)."""

from vbt_core.contract import Action, EnvSpec, parse_action
from vbt_core.sim.config import SimConfig
from vbt_core.sim.env import EnvState, ShirtGraspEnv

__all__ = ["Action", "EnvSpec", "EnvState", "ShirtGraspEnv", "SimConfig", "parse_action"]
