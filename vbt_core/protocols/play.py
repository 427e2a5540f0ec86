"""Learning from play: rich interaction with the distractors and the shirt, not the task."""

from __future__ import annotations

from vbt_core.protocols.base import Protocol

MIN_TOUCHING_STEPS = 5


class PlayProtocol(Protocol):
    name = "play"
    instruction = "Push, drag, lift and roll the objects and the shirt on the table."
    phases = ("play",)
    prompts = {
        "play": "Play: push, drag, lift and roll the objects and the shirt. No need to do the task.",
    }

    def checklist(self) -> list[tuple[str, bool]]:
        return [(f"{MIN_TOUCHING_STEPS} steps touching objects", self.steps_touching >= MIN_TOUCHING_STEPS)]

    def warnings(self) -> list[str]:
        if self.ended and not self.conforms():
            return ["Too little interaction: push, drag or lift something."]
        return []

    def conforms(self) -> bool:
        return self.ended and self.steps_touching >= MIN_TOUCHING_STEPS
