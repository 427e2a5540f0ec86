"""A policy's rollout in an A/B evaluation: no operator and nothing to follow, but the same
step stream, so its key events are found exactly as collection finds them."""

from __future__ import annotations

from vbt_core.protocols.base import Protocol


class EvaluationProtocol(Protocol):
    name = "evaluation"
    instruction = "Grasp the shirt and lift it off the table."
    phases = ("policy",)
    prompts = {"policy": "A trained policy acts; nobody steers."}

    def conforms(self) -> bool:
        return self.ended
