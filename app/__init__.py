"""VBT Studio, the product around vbt_core: store, server, cockpit, worker, command line."""

import vbt_core  # noqa: F401  (sets MUJOCO_GL before anything here imports MuJoCo)
