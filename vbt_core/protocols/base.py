"""What every collection protocol does: follow the step stream, say the phase and prompt,
collect key events, and judge whether the episode conforms."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from vbt_core.protocols.events import KeyEvent, ToggleClassifier


@dataclass(frozen=True)
class Guide:
    """What the operator is shown: phase, prompt, checklist, warnings."""

    phase: str
    prompt: str
    checklist: tuple[tuple[str, bool], ...]
    warnings: tuple[str, ...]


class Protocol:
    name: str = ""
    # What an episode of this protocol sets out to do, in one sentence (an exported task string).
    instruction: str = ""
    phases: tuple[str, ...] = ()
    prompts: Mapping[str, str] = {}

    def __init__(self) -> None:
        self.classifier = ToggleClassifier()
        self.phase = self.phases[0]
        self.phase_per_step: list[str] = []
        self.steps_touching = 0
        self.ended = False
        self.succeeded = False

    # -- the step stream -----------------------------------------------------------------
    def observe(self, action: Mapping[str, Any], obs: Mapping[str, Any], info: Mapping[str, Any]) -> list[KeyEvent]:
        """One step: the action taken, and the observation and info that followed it."""
        step = len(self.phase_per_step)
        self.phase_per_step.append(self.phase)
        self.steps_touching += bool(set(info.get("touching", ())) - {"table"})
        new = self.classifier.observe(step, int(action["gripper"]), float(obs["ee_pos"][2]),
                                      bool(info["grasped"]), float(info["lift_fraction"]))
        self.advance(new, info)
        return new

    def finish(self, success: bool) -> list[KeyEvent]:
        """The episode ended (terminate or step limit) with the simulator's success."""
        self.ended, self.succeeded = True, bool(success)
        return self.classifier.finish()

    # -- what the operator sees ----------------------------------------------------------
    @property
    def key_events(self) -> list[KeyEvent]:
        return list(self.classifier.events)

    def kinds(self) -> list[str]:
        return [e.kind for e in self.classifier.events]

    def guide(self) -> Guide:
        return Guide(self.phase, self.prompts[self.phase], tuple(self.checklist()), tuple(self.warnings()))

    # -- per protocol --------------------------------------------------------------------
    def advance(self, new: list[KeyEvent], info: Mapping[str, Any]) -> None:
        """Move to the next phase on the events just settled."""

    def checklist(self) -> list[tuple[str, bool]]:
        return []

    def warnings(self) -> list[str]:
        return []

    def conforms(self) -> bool:
        raise NotImplementedError


def follows_in_order(kinds: list[str], wanted: list[str]) -> bool:
    """True when `wanted` appears in `kinds` as a subsequence (in order, gaps allowed)."""
    remaining = iter(kinds)
    return all(any(k == w for k in remaining) for w in wanted)
