"""One episode end to end: reset, let an operator act, let the protocol follow, report."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

from vbt_core.protocols import make_protocol
from vbt_core.protocols.events import KeyEvent
from vbt_core.sim import Action, ShirtGraspEnv

StepCallback = Callable[[Action, dict, float, bool, bool, dict, str, list[KeyEvent]], None]


@dataclass
class EpisodeResult:
    protocol: str
    seed: int
    num_steps: int
    success: bool
    lift_fraction: float
    conforms: bool
    key_events: list[KeyEvent] = field(default_factory=list)
    phases: list[str] = field(default_factory=list)


def run_episode(env: ShirtGraspEnv, protocol_name: str, seed: int, actions: Callable[[ShirtGraspEnv], Iterator[Action]],
                on_start: Callable[[dict], Any] | None = None, on_step: StepCallback | None = None) -> EpisodeResult:
    """Play one episode. `on_step(action, obs, reward, terminated, truncated, info, phase, new_events)`
    runs after every step (a recorder writes the step there); `phase` is the one the action was
    taken in."""
    protocol = make_protocol(protocol_name)
    obs = env.reset(seed=seed)
    if on_start is not None:
        on_start(obs)
    info: dict = {"success": False, "lift_fraction": 0.0}
    for action in actions(env):
        obs, reward, terminated, truncated, info = env.step(action)
        new = protocol.observe(action.to_dict(), obs, info)
        if terminated or truncated:
            new += protocol.finish(info["success"])
        if on_step is not None:
            on_step(action, obs, reward, terminated, truncated, info, protocol.phase_per_step[-1], new)
        if terminated or truncated:
            break
    else:
        raise RuntimeError("the operator stopped before the episode ended")
    return EpisodeResult(protocol_name, seed, env.step_count, bool(info["success"]), float(info["lift_fraction"]),
                         protocol.conforms(), protocol.key_events, protocol.phase_per_step)
