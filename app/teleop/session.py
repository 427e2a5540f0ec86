"""One operator's simulator, protocol guide and recording: the cockpit's logic, no GUI.

Each connected browser gets its own TeleopSession, so two operators never share a simulator.
Every step is stored as it happens; a session that ends mid-episode (tab closed, connection
lost) leaves the episode `incomplete`, and `resume` picks it up where it stopped.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy.orm import Session, sessionmaker

from app.db.recorder import EpisodeRecorder
from app.services.analysis import newest_episode_values
from vbt_core.protocols import Guide, Protocol, make_protocol
from vbt_core.sim import Action, EnvState, ShirtGraspEnv, SimConfig


@dataclass
class View:
    """Everything the cockpit shows after a change."""

    images: dict[str, np.ndarray]
    ee_pos: np.ndarray
    gripper_closed: int
    step: int
    max_steps: int
    lift_fraction: float
    recording: bool
    guide: Guide | None
    episode_id: int | None
    seed: int
    message: str = ""
    ended: bool = False
    conforms: bool | None = None
    extra: dict[str, Any] = field(default_factory=dict)


class TeleopSession:
    def __init__(self, sessions: sessionmaker[Session], operator: str, config: SimConfig | None = None):
        self.operator = operator
        self.env = ShirtGraspEnv(config or SimConfig())
        self._sessions = sessions
        self.recorder = EpisodeRecorder(sessions)
        self.protocol: Protocol | None = None
        self.seed = 0
        self.gripper = 0
        self._obs: dict = {}
        self._info: dict = {"lift_fraction": 0.0, "success": False}
        self._message = ""

    @property
    def recording(self) -> bool:
        return self.recorder.episode_id is not None

    # -- episode controls ----------------------------------------------------------------
    def new_scene(self, seed: int | None = None) -> View:
        """A fresh scene to look at; nothing is recorded until `start`."""
        if self.recording:
            raise RuntimeError("new scene: finish or discard the episode being recorded first")
        self.seed = int(seed) if seed is not None else random.randrange(2**31)
        self._obs = self.env.reset(seed=self.seed)
        self._info = {"lift_fraction": self.env.privileged()["lift_fraction"], "success": False}
        self.protocol, self.gripper = None, 0
        self._message = f"New scene {self.seed}. Pick a protocol and press Start."
        return self.view()

    def start(self, protocol: str) -> View:
        """Start recording `protocol` in the current scene, from where it was drawn."""
        if self.recording:
            raise RuntimeError("start: an episode is already being recorded")
        self.protocol = make_protocol(protocol)
        if self.env.step_count:  # the operator moved while previewing: start from the drawn scene
            self._obs = self.env.reset(seed=self.seed)
        self.gripper = 0
        self.recorder.start(protocol, self.operator, self.seed, self.env.config.to_dict(), self._obs)
        self._message = f"Recording episode {self.recorder.episode_id}."
        return self.view()

    def act(self, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0, gripper: int | None = None,
            terminate: int = 0) -> View:
        """One step. Without a recording, the arm moves but nothing is stored."""
        if self.env.done:
            return self.view()
        gripper = self.gripper if gripper is None else int(gripper)
        action = Action(dx, dy, dz, gripper, terminate)
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._obs, self._info, self.gripper = obs, info, gripper
        if self.recording:
            new = self.protocol.observe(action.to_dict(), obs, info)
            if terminated or truncated:
                new += self.protocol.finish(info["success"])
            self.recorder.record_step(action.to_dict(), reward, terminated, truncated, obs, info,
                                      self.protocol.phase_per_step[-1], self.env.get_state().physics,
                                      [(e.step, e.kind) for e in new])
            if terminated or truncated:
                return self._finish(claimed=terminated and info["success"])
        elif terminated or truncated:
            self._message = "Episode over (not recorded). Press New scene."
        return self.view()

    def toggle_gripper(self) -> View:
        return self.act(gripper=1 - self.gripper)

    def terminate(self) -> View:
        return self.act(terminate=1)

    def discard(self) -> View:
        """Stop recording; the episode is kept as `discarded`, never deleted."""
        if not self.recording:
            raise RuntimeError("discard: nothing is being recorded")
        episode_id = self.recorder.episode_id
        self.recorder.finish("discarded")
        self._message = f"Episode {episode_id} discarded (kept, marked discarded)."
        return self.view(ended=True)

    def interrupt(self) -> None:
        """The browser went away: keep what was recorded as `incomplete`."""
        if self.recording:
            self.recorder.interrupt()

    def resume(self, episode_id: int) -> View:
        """Continue an `incomplete` episode of this operator from its last stored step."""
        if self.recording:
            raise RuntimeError("resume: finish or discard the episode being recorded first")
        resumed = self.recorder.resume(episode_id, self.operator)
        self.seed = resumed.seed
        self.env.reset(seed=resumed.seed)
        self.protocol = make_protocol(resumed.protocol)
        for step in resumed.steps:  # replay the guide over the stored steps
            self.protocol.observe(step.action, {"ee_pos": step.ee_pos}, step.info)
        if resumed.steps:
            # The tool target is not stored; the tool's position after the last step is within
            # a few millimetres of it.
            last = resumed.steps[-1]
            self.env.set_state(EnvState(resumed.seed, len(resumed.steps), tuple(last.ee_pos),
                                        int(last.action["gripper"]), resumed.physics))
            self.gripper = int(last.action["gripper"])
        self._obs = self.env.observe()
        self._info = resumed.steps[-1].info if resumed.steps else self._info
        self._message = f"Resumed episode {episode_id} at step {len(resumed.steps)}."
        return self.view()

    def close(self) -> None:
        self.interrupt()
        self.env.close()

    # -- what the cockpit shows ----------------------------------------------------------
    def _finish(self, claimed: bool) -> View:
        episode_id = self.recorder.episode_id
        conforms = self.protocol.conforms()
        self.recorder.finish("complete", success=bool(self._info["success"]),
                             lift_fraction=float(self._info["lift_fraction"]), operator_success=bool(claimed))
        verdict = "conforms" if conforms else "does NOT conform"
        self._message = f"Episode {episode_id} saved: it {verdict}. Press New scene for the next one."
        view = self.view(ended=True, conforms=conforms)
        view.extra["values"] = self.value_feedback(episode_id)
        return view

    def value_feedback(self, episode_id: int) -> dict | None:
        """Q and V of the newest checkpoint with a Q over the episode just saved (None before
        any training): the operator sees at once whether the value function noticed the miss."""
        with self._sessions() as session:
            return newest_episode_values(session, episode_id)

    def view(self, ended: bool = False, conforms: bool | None = None) -> View:
        return View(
            images={"wrist": self._obs["wrist"], "overhead": self._obs["overhead"]},
            ee_pos=np.asarray(self._obs["ee_pos"]),
            gripper_closed=self.gripper,
            step=self.env.step_count,
            max_steps=self.env.config.max_steps,
            lift_fraction=float(self._info["lift_fraction"]),
            recording=self.recording,
            guide=self.protocol.guide() if self.protocol else None,
            episode_id=self.recorder.episode_id,
            seed=self.seed,
            message=self._message,
            ended=ended,
            conforms=conforms,
        )
