"""Checkpoints with orbax: the whole Agent pytree (parameters, Adam state, target network,
JAX key) beside a JSON record of what is needed to rebuild and resume it: the config, the
observation spec, and the data sampler's numpy bit-generator state.

    <workdir>/checkpoints/<step>/{agent, meta}
"""

from __future__ import annotations

from pathlib import Path

import jax
import orbax.checkpoint as ocp

from vbt_core.learn.agent import Agent, create_agent
from vbt_core.learn.config import TrainConfig


class Checkpoints:
    def __init__(self, workdir: str | Path, keep: int = 2, create: bool = True):
        self.directory = Path(workdir).absolute() / "checkpoints"
        if not create and not self.directory.is_dir():
            raise FileNotFoundError(f"workdir: no checkpoints in {self.directory}")
        options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=create, enable_async_checkpointing=False)
        self.manager = ocp.CheckpointManager(self.directory, options=options, item_names=("agent", "meta"))

    def latest_step(self) -> int | None:
        return self.manager.latest_step()

    def all_steps(self) -> list[int]:
        return list(self.manager.all_steps())

    def save(self, step: int, agent: Agent, meta: dict) -> None:
        self.manager.save(step, args=ocp.args.Composite(agent=ocp.args.StandardSave(agent),
                                                        meta=ocp.args.JsonSave(meta)))
        self.manager.wait_until_finished()

    def read_meta(self, step: int) -> dict:
        return self.manager.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))["meta"]

    def restore(self, step: int | None = None) -> tuple[Agent, dict]:
        """(agent, meta) at `step` (default: the latest), rebuilt from its own config."""
        step = self.latest_step() if step is None else step
        if step is None or step not in self.all_steps():
            raise FileNotFoundError(f"step: no checkpoint {step} in {self.directory} (have {self.all_steps()})")
        meta = self.read_meta(step)
        template = create_agent(TrainConfig.from_dict(meta["config"]), meta["spec"])
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, template)
        restored = self.manager.restore(step, args=ocp.args.Composite(agent=ocp.args.StandardRestore(abstract)))
        return restored["agent"], meta

    def close(self) -> None:
        self.manager.close()
