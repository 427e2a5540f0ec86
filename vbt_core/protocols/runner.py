"""The one episode loop: whoever acts (a scripted operator, a trained policy, a person in the
cockpit), the env steps, the protocol follows, and each step's record goes to a sink.

    runner = EpisodeRunner(env, sink=recorder)          # the recorder is a sink
    result = runner.run("vbt", seed, operator.source("vbt", env))   # a source that pulls
    runner.start("vbt"); runner.step(action)              # or one step at a time (the cockpit)

Because collection, the cockpit and evaluation all step through here, the key events, phases
and executed actions they store cannot differ.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol as Interface

import numpy as np

from vbt_core.contract import Action
from vbt_core.protocols import Protocol, make_protocol
from vbt_core.protocols.events import KeyEvent
from vbt_core.sim import ShirtGraspEnv

ActionSource = Callable[[dict], Action]
"""The next action, given the observation just seen; StopIteration when it has no more."""


@dataclass(frozen=True)
class StepRecord:
    """Step `index` of an episode: the action as the env executed it and what followed."""

    index: int
    action: Action
    observation: dict[str, Any]  # after the action
    reward: float
    terminated: bool
    truncated: bool
    info: dict[str, Any]
    phase: str  # the protocol phase the action was taken in
    key_events: tuple[KeyEvent, ...]  # the events this step settled (at this or earlier steps)
    physics: np.ndarray  # the physics state after the action

    @property
    def ended(self) -> bool:
        return self.terminated or self.truncated


@dataclass(frozen=True)
class PastStep:
    """A stored step, as much as the protocol needs to follow an episode again (resume)."""

    action: Mapping[str, float]
    ee_pos: np.ndarray  # after the action
    info: Mapping[str, Any]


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


class EpisodeSink(Interface):
    def start(self, protocol: str, seed: int, sim_config: dict, observation: dict) -> Any: ...

    def record(self, step: StepRecord) -> None: ...


class EpisodeRunner:
    def __init__(self, env: ShirtGraspEnv, sink: EpisodeSink | None = None):
        self.env, self.sink = env, sink
        self.protocol: Protocol | None = None
        self.observation: dict = {}
        self.info: dict = {"success": False, "lift_fraction": 0.0}

    def start(self, protocol: str, seed: int | None = None) -> dict:
        """Begin an episode of `protocol` in scene `seed`, or, with no seed, in the scene the
        env was just reset to. The sink gets frame 0."""
        self.protocol = make_protocol(protocol)
        if seed is not None:
            self.observation = self.env.reset(seed=seed)
        elif self.env.step_count == 0 and not self.env.done:
            self.observation = self.env.observe()
        else:
            raise RuntimeError("start: the env has moved since its reset; give a seed")
        self.info = {"success": False, "lift_fraction": self.env.physics.lift_fraction()}
        if self.sink is not None:
            self.sink.start(protocol, self.env.scene.seed, self.env.config.to_dict(), self.observation)
        return self.observation

    def resume(self, protocol: str, seed: int, steps: Sequence[PastStep], physics: np.ndarray | None) -> dict:
        """Pick up a stored episode after its last step: the protocol follows the stored steps
        again and the env is put back in the stored physics state."""
        self.protocol = make_protocol(protocol)
        self.env.reset(seed=seed)
        for step in steps:
            self.protocol.observe(step.action, {"ee_pos": step.ee_pos}, step.info)
        if steps:
            last = steps[-1]
            self.env.restore(seed, [step.action for step in steps], physics)
            self.info = dict(last.info)
            if last.action["terminate"] or len(steps) >= self.env.config.max_steps:
                # It had ended (the crash came between its last step and its completion): the
                # protocol's verdict was stored with that step; settle the protocol, no more steps.
                self.protocol.finish(self.info["success"])
        self.observation = self.env.observe()
        return self.observation

    @property
    def ended(self) -> bool:
        """Whether the episode is over (terminated, at the step limit, or resumed after its end)."""
        return self.protocol is not None and self.protocol.ended

    def step(self, action: Action | Mapping[str, Any]) -> StepRecord:
        """One step of the episode; the sink records it before this returns. If the sink
        cannot, the simulator and the protocol go back to before the step and the error is
        raised: the step can be tried again, and no step index is ever skipped or reused."""
        if self.protocol is None:
            raise RuntimeError("step: no episode; call start() first")
        before = (self.env.get_state(), copy.deepcopy(self.protocol)) if self.sink is not None else None
        obs, reward, terminated, truncated, info = self.env.step(action)
        executed = self.env.last_action
        new = self.protocol.observe(executed.to_dict(), obs, info)
        if terminated or truncated:
            new += self.protocol.finish(info["success"])
        record = StepRecord(self.env.step_count - 1, executed, obs, float(reward), bool(terminated),
                            bool(truncated), info, self.protocol.phase_per_step[-1], tuple(new),
                            self.env.get_state().physics)
        if self.sink is not None:
            try:
                self.sink.record(record)
            except BaseException:
                self.env.set_state(before[0])
                self.protocol = before[1]
                raise
        self.observation, self.info = obs, info
        return record

    def run(self, protocol: str, seed: int, source: ActionSource) -> EpisodeResult:
        """A whole episode, pulling each action from `source`."""
        observation = self.start(protocol, seed)
        while not self.env.done:
            try:
                action = source(observation)
            except StopIteration:
                raise RuntimeError("the operator stopped before the episode ended") from None
            observation = self.step(action).observation
        return self.result()

    def result(self) -> EpisodeResult:
        protocol = self.protocol
        return EpisodeResult(protocol.name, self.env.scene.seed, self.env.step_count, bool(self.info["success"]),
                             float(self.info["lift_fraction"]), protocol.conforms(), protocol.key_events,
                             list(protocol.phase_per_step))
