"""Key events: what each gripper toggle turned out to be.

A close toggle cannot be judged when it happens, only by what follows: it is a
`successful_grasp` once the shirt is held and lifted, a `missed_grasp` once the arm rises
with neither the shirt held nor any of it lifted (or opens again without ever holding it;
contact flickers off for a step while a held shirt rises, which alone is no miss), and a
`held_grasp` when it held the shirt but let go before lifting it. An open toggle is a `recovery_open` when it follows a
missed grasp, otherwise a `release`. Every event carries the step index of its toggle: the
paper's value analysis (its Fig. 5) reads Q and V at exactly these steps.
"""

from __future__ import annotations

from dataclasses import dataclass

MISSED_GRASP = "missed_grasp"
SUCCESSFUL_GRASP = "successful_grasp"
HELD_GRASP = "held_grasp"
RECOVERY_OPEN = "recovery_open"
RELEASE = "release"
KINDS = (MISSED_GRASP, SUCCESSFUL_GRASP, HELD_GRASP, RECOVERY_OPEN, RELEASE)

LIFTED = 0.3  # lift fraction that makes a held grasp a successful one
RISE_FOR_MISS = 0.03  # metres the gripper rises, empty, before a close counts as missed


@dataclass(frozen=True)
class KeyEvent:
    step: int
    kind: str

    def to_dict(self) -> dict:
        return {"step": self.step, "kind": self.kind}


class ToggleClassifier:
    """Feed it every step; it returns the key events that step settled."""

    def __init__(self) -> None:
        self.events: list[KeyEvent] = []
        self._gripper = 0
        self._pending: int | None = None  # step of an unjudged close toggle
        self._pending_z = 0.0
        self._pending_held = False
        self._last_close_kind: str | None = None

    def observe(self, step: int, gripper: int, ee_z: float, grasped: bool, lift_fraction: float) -> list[KeyEvent]:
        """`gripper` is the step's commanded state; the rest describe the state after the step."""
        new: list[KeyEvent] = []
        if gripper != self._gripper:
            if gripper:
                self._pending, self._pending_z, self._pending_held = step, ee_z, False
            else:
                if self._pending is not None:
                    new.append(self._settle(HELD_GRASP if self._pending_held else MISSED_GRASP))
                opened = RECOVERY_OPEN if self._last_close_kind == MISSED_GRASP else RELEASE
                new.append(self._add(KeyEvent(step, opened)))
            self._gripper = gripper
        if self._pending is not None:
            self._pending_held |= grasped
            if grasped and lift_fraction > LIFTED:
                new.append(self._settle(SUCCESSFUL_GRASP))
            elif not grasped and lift_fraction == 0.0 and ee_z - self._pending_z > RISE_FOR_MISS:
                new.append(self._settle(MISSED_GRASP))
        return new

    def finish(self) -> list[KeyEvent]:
        """Judge a close toggle still open when the episode ends."""
        if self._pending is None:
            return []
        return [self._settle(HELD_GRASP if self._pending_held else MISSED_GRASP)]

    def _settle(self, kind: str) -> KeyEvent:
        event = self._add(KeyEvent(self._pending, kind))
        self._last_close_kind = kind
        self._pending = None
        return event

    def _add(self, event: KeyEvent) -> KeyEvent:
        self.events.append(event)
        self.events.sort(key=lambda e: e.step)
        return event
