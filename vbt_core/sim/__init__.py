"""The simulated robot: a UR5-class arm grasping a cloth T-shirt on a table (MuJoCo).

Rendering is headless. MuJoCo picks its GL backend when first imported, from MUJOCO_GL:
we default it to EGL (Mesa's software llvmpipe when there is no GPU); set MUJOCO_GL=osmesa
before importing to use OSMesa instead.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from vbt_core.sim.action import Action, parse_action
from vbt_core.sim.config import SimConfig
from vbt_core.sim.env import EnvState, ShirtGraspEnv

__all__ = ["Action", "EnvState", "ShirtGraspEnv", "SimConfig", "parse_action"]
