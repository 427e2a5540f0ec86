"""Visual Backtracking Teleoperation: fail on purpose, recover, succeed, in one scene."""

from __future__ import annotations

from vbt_core.protocols.base import Protocol, follows_in_order
from vbt_core.protocols.events import MISSED_GRASP, RECOVERY_OPEN, SUCCESSFUL_GRASP


class VBTProtocol(Protocol):
    name = "vbt"
    instruction = "Miss a grasp of the shirt on purpose, recover, then grasp the shirt and lift it off the table."
    phases = ("failure", "recovery", "success", "done")
    prompts = {
        "failure": ("Phase 1 of 3: fail on purpose, the way a real attempt fails: go to where you would grasp "
                    "the shirt, then close too early (still above it) or just off its edge, and start to lift."),
        "recovery": "Phase 2 of 3: recover: open the gripper and move back to the shirt.",
        "success": "Phase 3 of 3: succeed: grasp the shirt and lift it off the table.",
        "done": "The shirt is lifted. Press terminate to save the episode.",
    }

    def advance(self, new, info) -> None:
        kinds = [e.kind for e in new]
        if self.phase == "failure" and MISSED_GRASP in kinds:
            self.phase = "recovery"
        if self.phase == "recovery" and RECOVERY_OPEN in kinds:
            self.phase = "success"
        if self.phase == "success" and info["success"] and SUCCESSFUL_GRASP in self.kinds():
            self.phase = "done"

    def checklist(self) -> list[tuple[str, bool]]:
        kinds = self.kinds()
        return [
            ("missed grasp", MISSED_GRASP in kinds),
            ("recovery", follows_in_order(kinds, [MISSED_GRASP, RECOVERY_OPEN])),
            ("success", self.phase == "done" or (self.ended and self.conforms())),
        ]

    def warnings(self) -> list[str]:
        found = []
        if self.phase == "failure" and SUCCESSFUL_GRASP in self.kinds():
            found.append("The shirt was grasped before any missed grasp: this episode does not conform. "
                         "Put it down, open, and miss on purpose first.")
        if self.ended and not self.conforms():
            found.append("This episode does not conform: it needs a missed grasp, a recovery, then a "
                         "successful grasp, and must end with the shirt lifted.")
        return found

    def conforms(self) -> bool:
        order = follows_in_order(self.kinds(), [MISSED_GRASP, RECOVERY_OPEN, SUCCESSFUL_GRASP])
        return order and self.ended and self.succeeded
