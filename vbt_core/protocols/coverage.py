"""Coverage: many grasp attempts and retries in quick succession; may end without success."""

from __future__ import annotations

from vbt_core.protocols.base import Protocol
from vbt_core.protocols.events import HELD_GRASP, MISSED_GRASP, RELEASE, SUCCESSFUL_GRASP

MIN_ATTEMPTS = 3
CLOSES = (MISSED_GRASP, SUCCESSFUL_GRASP, HELD_GRASP)


class CoverageProtocol(Protocol):
    name = "coverage"
    instruction = "Make many grasp attempts at the shirt in quick succession: grasp, release, re-grasp."
    phases = ("attempts",)
    prompts = {
        "attempts": "Make many grasp attempts in quick succession: grasp, release, re-grasp. "
                    "Misses and retries are the point; you need not finish.",
    }

    def attempts(self) -> int:
        return sum(k in CLOSES for k in self.kinds())

    def checklist(self) -> list[tuple[str, bool]]:
        kinds = self.kinds()
        return [
            (f"{MIN_ATTEMPTS} grasp attempts", self.attempts() >= MIN_ATTEMPTS),
            ("a miss", MISSED_GRASP in kinds),
            ("a release and re-grasp", RELEASE in kinds and self.attempts() >= 2),
        ]

    def warnings(self) -> list[str]:
        if self.ended and not self.conforms():
            return [f"Only {self.attempts()} grasp attempts: coverage episodes need {MIN_ATTEMPTS} or more."]
        return []

    def conforms(self) -> bool:
        return self.ended and self.attempts() >= MIN_ATTEMPTS
