"""VBT Studio's library: simulator, collection protocols, datasets, learning. No web, no DB.

Rendering is headless. MuJoCo picks its GL backend when it is first imported, from MUJOCO_GL,
so the default is set here, before any submodule can import MuJoCo: EGL (Mesa's software
llvmpipe when there is no GPU). Set MUJOCO_GL=osmesa beforehand to use OSMesa instead.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
