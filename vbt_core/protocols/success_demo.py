"""Success demonstrations: grasp and lift the shirt efficiently, with minimal recovery."""

from __future__ import annotations

from vbt_core.protocols.base import Protocol
from vbt_core.protocols.events import MISSED_GRASP, SUCCESSFUL_GRASP


class SuccessProtocol(Protocol):
    name = "success"
    instruction = "Grasp the shirt and lift it off the table."
    phases = ("grasp", "done")
    prompts = {
        "grasp": "Grasp the shirt and lift it off the table, as directly as you can.",
        "done": "The shirt is lifted. Press terminate to save the episode.",
    }

    def advance(self, new, info) -> None:
        if self.phase == "grasp" and info["success"]:
            self.phase = "done"

    def checklist(self) -> list[tuple[str, bool]]:
        return [("grasp", SUCCESSFUL_GRASP in self.kinds()), ("lifted", self.phase == "done")]

    def warnings(self) -> list[str]:
        found = []
        if MISSED_GRASP in self.kinds():
            found.append("A missed grasp: success demonstrations should not show failures.")
        if self.ended and not self.succeeded:
            found.append("This episode ended without lifting the shirt.")
        return found

    def conforms(self) -> bool:
        return self.ended and self.succeeded and MISSED_GRASP not in self.kinds()
