"""The algorithms by name: the heads each learns besides the shared encoder, and its update.
The one table that config validation, agent creation, the training loop and inference read.

Plain data, so that `config.py` reads the names without importing JAX; an update lives in
the module of its name (`bc.py`, `awac.py`, `iql.py`), imported when first asked for, since
those modules import the agent, which reads this table."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module


@dataclass(frozen=True)
class Algorithm:
    name: str
    heads: tuple[str, ...]  # parameter subtrees besides "encoder"
    # The network whose Q the policy's advantage reads, so the Q that analysis shows is the
    # Q that steered the policy: IQL weights by the target network (encoder and critic),
    # AWAC by the online one.
    advantage_critic: str | None = None  # "target" or "online"

    @property
    def learns_q(self) -> bool:
        return "critic" in self.heads

    @property
    def update(self):
        """The jitted update(agent, batch, config) -> (agent, metrics) (learner.Update)."""
        return import_module(f"vbt_core.learn.{self.name}").update


ALGORITHMS = {a.name: a for a in (
    Algorithm("bc", ("actor",)),
    Algorithm("awac", ("actor", "critic"), advantage_critic="online"),
    Algorithm("iql", ("actor", "critic", "value"), advantage_critic="target"),
)}
