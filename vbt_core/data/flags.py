"""Quality flags: what in a recorded episode is worth a person's look, each with its steps and
a one-line reason, so that a lab watches the 8 flagged episodes rather than all 200.

Read from what the store keeps of every step (the executed action, the tool position, the
lift and grasp the simulator reported, whether the workspace clipped the move) and of the
episode (how it ended, the simulator's verdict, the operator's, the labelers' majority).
numpy and the protocols only: no MuJoCo, no store.

    flags = quality_flags(trace)   # [Flag("idle", 12, 23, "no motion for 12 steps ..."), ...]

Every threshold is in THRESHOLDS with the reason for its value. They were set from what a
person and the scripted operators do (vbt_core/protocols/scripted.py) and checked by
`vbt bench flags`: 50 clean scripted plays per protocol raise none of the motion flags.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from vbt_core.contract import ACTION_FIELDS
from vbt_core.protocols import make_protocol

MOTION_FLAGS = ("idle", "jitter", "chatter", "slip", "edge_stall")
EPISODE_FLAGS = ("timeout", "conformance", "operator_vs_sim", "label_vs_sim", "model_vs_label")
FLAG_NAMES = (*MOTION_FLAGS, *EPISODE_FLAGS)


@dataclass(frozen=True)
class Thresholds:
    # A step "moves" the tool when it travels 2 mm or more: the scripted operator's smallest
    # deliberate step is 3 mm (its noise is 2 mm a step on top), a person's key press 5 mm.
    still_m: float = 0.002
    # Idle: 10 steps (1 s at 10 Hz) with no motion commanded and the gripper unchanged. The
    # scripted operator pauses one step at a time (4% of steps) and waits up to 2 steps on
    # its gripper, so 10 quiet steps in a row is an operator who stopped, not one who paused.
    idle_steps: int = 10
    # Jitter: an axis commanded back and forth: 4 sign flips of moves of 1 cm or more within
    # 8 steps. A move toward a goal keeps its sign until it arrives; the noise on a minor
    # axis is 2 mm, well under 1 cm.
    jitter_m: float = 0.01
    jitter_flips: int = 4
    jitter_window: int = 8
    # Chatter: 5 gripper toggles within 6 steps. The fastest the scripted operators toggle
    # is play's drop-then-push (close, open, close in 3 steps), then a sweep of 3 or more.
    chatter_toggles: int = 5
    chatter_window: int = 6
    # Slip: while the gripper is held closed, the lift falls 0.3 below the 0.5 it had
    # reached and the pads no longer hold cloth, with the tool no more than 2 cm lower than at
    # that peak (lowering the shirt on purpose is not a slip; nor is cloth that drapes back
    # onto the table while still pinched, as a clean play's drag did).
    slip_peak: float = 0.5
    slip_drop: float = 0.3
    slip_descent_m: float = 0.02
    # Edge stall: 5 steps in a row pushing against the workspace's bounds without moving
    # (the scripted operators clip their goals to the workspace, a person holding a key
    # at the edge does not).
    edge_steps: int = 5
    # Model against label: the success model (out of fold: it never trained on this label)
    # gives the other outcome a probability of 0.9 or more. Its calibration line on the
    # labels-quality page says how often such a prediction is right.
    model_confident: float = 0.9


THRESHOLDS = Thresholds()


def model_contradicts(p_success, majority):
    """Whether the success model gives the outcome other than `majority` a probability of
    THRESHOLDS.model_confident or more (scalars or arrays): the model_vs_label rule, which the
    success model's second fit also leaves out of training."""
    return np.where(majority, 1 - np.asarray(p_success), p_success) >= THRESHOLDS.model_confident
# Protocols with a goal to end on: a play episode has none, so running to the step limit is
# how it may end.
GOAL_PROTOCOLS = ("success", "vbt", "coverage", "evaluation")


@dataclass(frozen=True)
class Flag:
    name: str
    start: int  # first step flagged (a step's index, 0-based)
    end: int  # last step flagged, inclusive
    reason: str

    def to_dict(self) -> dict:
        return {"name": self.name, "start": self.start, "end": self.end, "reason": self.reason}


@dataclass(frozen=True)
class Trace:
    """One recorded episode as the flags read it: step i's action and what followed it."""

    protocol: str
    actions: np.ndarray  # (T, 5) dx, dy, dz, gripper, terminate as executed
    ee: np.ndarray  # (T + 1, 3) the tool's position at each frame (frame i + 1 follows step i)
    infos: Sequence[Mapping]  # (T,) the simulator's info after each step, as stored
    success: bool | None  # the simulator's verdict on the episode
    operator_success: bool | None = None  # what the operator said (None: not asked)
    majority: bool | None = None  # the labelers' decided majority (None: undecided)
    predicted_success: float | None = None  # the success model's P(success) (None: no model)

    def _info(self, key: str, default=0.0) -> np.ndarray:
        return np.array([info.get(key, default) for info in self.infos])

    @property
    def num_steps(self) -> int:
        return len(self.actions)

    @property
    def lift(self) -> np.ndarray:
        return self._info("lift_fraction").astype(float)

    @property
    def grasped(self) -> np.ndarray:
        """The pads held cloth after each step."""
        return self._info("grasped", False).astype(bool)

    @property
    def ee_clipped(self) -> np.ndarray:
        return self._info("ee_clipped", False).astype(bool)

    @property
    def terminated(self) -> bool:
        return bool(self.num_steps and self.actions[-1, 4] > 0.5)

    @classmethod
    def from_steps(cls, protocol: str, first_ee, steps: Sequence, success: bool | None,
                   operator_success: bool | None = None, majority: bool | None = None,
                   predicted_success: float | None = None) -> Trace:
        """From the tool's first position and each step's `action` (a mapping or an Action),
        `ee_pos` after it and `info`: a stored PastStep or a live StepRecord's fields."""
        actions = [s.action.to_dict() if hasattr(s.action, "to_dict") else s.action for s in steps]
        return cls(protocol, np.array([[a[k] for k in ACTION_FIELDS] for a in actions], dtype=float).reshape(-1, 5),
                   np.array([first_ee, *(s.ee_pos for s in steps)], dtype=float), [s.info for s in steps],
                   success, operator_success, majority, predicted_success)


def _runs(mask: np.ndarray, min_length: int) -> list[tuple[int, int]]:
    """(start, end) inclusive of every run of True at least `min_length` long."""
    padded = np.r_[False, np.asarray(mask, dtype=bool), False].astype(int)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2]) if b - a >= min_length]


def _merged(spans: list[tuple[int, int]]) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for start, end in sorted(spans):
        if out and start <= out[-1][1] + 1:
            out[-1] = (out[-1][0], max(out[-1][1], end))
        else:
            out.append((start, end))
    return out


def _dense(events: np.ndarray, count: int, window: int) -> list[tuple[int, int]]:
    """Spans where `count` of the event steps fall within `window` steps, merged."""
    steps = np.flatnonzero(events)
    return _merged([(int(steps[i]), int(steps[i + count - 1])) for i in range(len(steps) - count + 1)
                    if steps[i + count - 1] - steps[i] < window])


def idle(trace: Trace, t: Thresholds = THRESHOLDS) -> list[Flag]:
    commanded = np.linalg.norm(trace.actions[:, :3], axis=1) < t.still_m
    gripper = trace.actions[:, 3]
    unchanged = np.r_[True, gripper[1:] == gripper[:-1]]
    quiet = commanded & unchanged & (trace.actions[:, 4] < 0.5)
    return [Flag("idle", a, b, f"no motion commanded and the gripper unchanged for {b - a + 1} steps "
                               f"(flagged from {t.idle_steps})") for a, b in _runs(quiet, t.idle_steps)]


def jitter(trace: Trace, t: Thresholds = THRESHOLDS) -> list[Flag]:
    found = []
    for axis, name in enumerate("xyz"):
        d = trace.actions[:, axis]
        big = np.abs(d) >= t.jitter_m
        flips = np.r_[False, big[1:] & big[:-1] & (np.sign(d[1:]) != np.sign(d[:-1]))]
        for a, b in _dense(flips, t.jitter_flips, t.jitter_window):
            found.append(Flag("jitter", max(0, a - 1), b, f"{name} reversed {int(flips[a:b + 1].sum())} times in "
                                                            f"{b - a + 2} steps, moves of {t.jitter_m * 100:.0f} cm or more"))
    return sorted(found, key=lambda f: f.start)


def chatter(trace: Trace, t: Thresholds = THRESHOLDS) -> list[Flag]:
    gripper = trace.actions[:, 3]
    toggles = np.r_[False, gripper[1:] != gripper[:-1]]
    return [Flag("chatter", a, b, f"the gripper toggled {int(toggles[a:b + 1].sum())} times in {b - a + 1} steps")
            for a, b in _dense(toggles, t.chatter_toggles, t.chatter_window)]


def slip(trace: Trace, t: Thresholds = THRESHOLDS) -> list[Flag]:
    found, lift, z = [], trace.lift, trace.ee[1:, 2]
    held = trace.grasped
    for a, b in _runs(trace.actions[:, 3] > 0.5, 2):
        peak = a
        for i in range(a, b + 1):
            peak = i if lift[i] > lift[peak] else peak
            if (lift[peak] >= t.slip_peak and lift[peak] - lift[i] >= t.slip_drop and not held[i]
                    and z[peak] - z[i] <= t.slip_descent_m):
                found.append(Flag("slip", peak, i, f"the lift fell from {lift[peak]:.0%} to {lift[i]:.0%} and the "
                                                   "pads lost the cloth, the gripper closed and the tool not lowered"))
                break
    return found


def edge_stall(trace: Trace, t: Thresholds = THRESHOLDS) -> list[Flag]:
    moved = np.linalg.norm(np.diff(trace.ee, axis=0), axis=1) >= t.still_m
    pushing = trace.ee_clipped & ~moved & (np.linalg.norm(trace.actions[:, :3], axis=1) >= t.still_m)
    return [Flag("edge_stall", a, b, f"pushed against the workspace's edge for {b - a + 1} steps without moving")
            for a, b in _runs(pushing, t.edge_steps)]


def broken_rules(trace: Trace) -> list[str]:
    """The protocol's checklist items the episode did not meet, replayed from its steps
    exactly as the protocol followed them live (vbt_core/protocols)."""
    protocol = make_protocol(trace.protocol)
    for i, info in enumerate(trace.infos):
        info = {"grasped": False, "lift_fraction": 0.0, "touching": (), "success": False, **info}
        protocol.observe({"gripper": trace.actions[i, 3]}, {"ee_pos": trace.ee[i + 1]}, info)
    protocol.finish(bool(trace.success))
    if protocol.conforms():
        return []
    return [item for item, met in protocol.checklist() if not met] or list(protocol.warnings()) or ["does not conform"]


def episode_flags(trace: Trace) -> list[Flag]:
    last = max(0, trace.num_steps - 1)
    found = []
    if trace.protocol in GOAL_PROTOCOLS and not trace.terminated:
        found.append(Flag("timeout", last, last, f"ran to the step limit ({trace.num_steps} steps) without terminate"))
    if trace.protocol != "evaluation" and trace.num_steps:
        rules = broken_rules(trace)
        if rules:
            found.append(Flag("conformance", 0, last, f"does not conform to {trace.protocol}: not met: {', '.join(rules)}"))
    # Not asked, a terminate in a protocol that ends on success says "done, lifted".
    said = trace.operator_success
    if said is None and trace.terminated and trace.protocol in ("success", "vbt"):
        said = True
    if trace.success is not None and said is not None and said != trace.success:
        found.append(Flag("operator_vs_sim", last, last,
                          f"the operator {'said success' if said else 'said failure'}, the simulator judged "
                          f"{'success' if trace.success else 'failure'} (lift {trace.lift[last]:.0%})"))
    if trace.success is not None and trace.majority is not None and trace.majority != trace.success:
        found.append(Flag("label_vs_sim", last, last, f"the labelers' majority says {'success' if trace.majority else 'failure'}, "
                                                      f"the simulator {'success' if trace.success else 'failure'}"))
    p = trace.predicted_success
    if trace.majority is not None and p is not None and model_contradicts(p, trace.majority):
        found.append(Flag("model_vs_label", last, last, f"the labelers' majority says {'success' if trace.majority else 'failure'}, "
                                                        f"the success model P(success) = {p:.2f}"))
    return found


DETECTORS = {"idle": idle, "jitter": jitter, "chatter": chatter, "slip": slip, "edge_stall": edge_stall}


def quality_flags(trace: Trace) -> list[Flag]:
    """Every flag the episode raises, motion flags first, each in step order."""
    return [flag for detect in DETECTORS.values() for flag in detect(trace)] + episode_flags(trace)
