"""Scripted operators: one per protocol, playing it from privileged simulator state.

They stand in for a human so datasets can be made and tests run without one, so they move
like one: approach points are a little off, step sizes vary, they pause now and then. Everything
random comes from the operator's own seed.

The VBT operator's deliberate miss comes in one of three modes, drawn per episode from a mix:

- `premature`: hover over the grasp point and close there, 6 cm too high;
- `near`: descend over the grasp point but close 2-3.5 cm short of the table, the fingers
  shutting just above the cloth;
- `far`: close beside the shirt, the open footprint 1-4 cm clear of the cloth.

The first two are made from states that the success approach also passes through with a better
action (descend), so the data holds both actions there and a critic can learn which was the
mistake; the far miss is a state only ever followed by close (docs/critic.md).

An operator is a generator of actions: it reads `env.privileged()` each time it resumes, which
is after the env has applied its previous action.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from vbt_core.contract import MAX_DELTA
from vbt_core.data.mixing import check_mix
from vbt_core.sim import Action, ShirtGraspEnv

# Half-extents (m) of the open gripper's footprint on the table: the fingers open along
# world x, the pads are 2.4 cm wide along y. A miss must keep this footprint off the cloth.
FOOTPRINT = np.array([0.055, 0.015])
HOVER = 0.06
MISS_MODES = ("premature", "near", "far")
DEFAULT_MISS_MIX = {"premature": 0.5, "near": 0.5}
NEAR_MISS_HEIGHT = (0.02, 0.035)  # metres over the grasp point: 1.5 cm or lower holds the cloth
_MISS_STREAM = 0x6D69  # the mode's own random stream: the rest of an episode's draws stay as they were


def check_miss_mix(mix: dict[str, float]) -> dict[str, float]:
    """The mix if its modes are known and its shares in (0, 1] sum to 1; else a ValueError."""
    unknown = sorted(set(mix) - set(MISS_MODES))
    if unknown:
        raise ValueError(f"miss_mix: unknown modes {unknown}; allowed: {', '.join(MISS_MODES)}")
    try:
        return check_mix(mix)
    except ValueError as error:
        raise ValueError(f"miss_{error}") from None


def draw_miss_mode(seed: int, mix: dict[str, float] | None = None) -> str:
    """The VBT miss mode of the episode with operator seed `seed`, drawn from `mix`."""
    mix = check_miss_mix(DEFAULT_MISS_MIX if mix is None else mix)
    modes = [mode for mode in MISS_MODES if mode in mix]
    shares = np.array([mix[mode] for mode in modes])
    return modes[int(np.random.default_rng([seed, _MISS_STREAM]).choice(len(modes), p=shares / shares.sum()))]


class ScriptedOperator:
    def __init__(self, seed: int, approach_noise: float = 0.012, pause_probability: float = 0.04,
                 miss_mix: dict[str, float] | None = None):
        self.rng = np.random.default_rng(seed)
        self.miss_mode = draw_miss_mode(seed, miss_mix)
        self.approach_noise = approach_noise
        self.pause_probability = pause_probability
        self.gripper = 0

    # -- primitives ------------------------------------------------------------------------
    def move(self, env: ShirtGraspEnv, goal, max_steps: int = 25) -> Iterator[Action]:
        """Steps toward `goal` at a human, varying speed, holding the gripper as it is."""
        low, high = np.asarray(env.config.workspace_low), np.asarray(env.config.workspace_high)
        goal = np.clip(np.asarray(goal, dtype=float), low, high)
        for _ in range(max_steps):
            if self.rng.random() < self.pause_probability:
                yield Action(gripper=self.gripper)
                continue
            offset = goal - env.target
            distance = np.linalg.norm(offset)
            if distance < 0.004:
                return
            speed = min(distance, self.rng.uniform(0.03, MAX_DELTA))
            step = offset / distance * speed + self.rng.normal(0, 0.002, 3)
            yield Action(*np.clip(step, -MAX_DELTA, MAX_DELTA), gripper=self.gripper)

    def set_gripper(self, closed: int, wait: int = 1) -> Iterator[Action]:
        self.gripper = closed
        for _ in range(1 + int(self.rng.integers(0, wait + 1))):
            yield Action(gripper=closed)

    def pinch(self, env: ShirtGraspEnv, point, lift: float) -> Iterator[Action]:
        """Hover over `point`, descend to the table, close, rise `lift` metres."""
        point = np.array([point[0], point[1], 0.0])
        yield from self.move(env, point + [0, 0, HOVER])
        yield from self.move(env, point)
        yield from self.set_gripper(1)
        yield from self.move(env, point + [0, 0, lift])

    def noisy(self, point) -> np.ndarray:
        return np.asarray(point) + np.r_[self.rng.normal(0, self.approach_noise, 2), 0.0]

    def aim(self, env: ShirtGraspEnv, on_shirt: bool) -> np.ndarray:
        """Where a pinch goes: the shirt's middle with approach noise, or a near miss."""
        return self.noisy(env.privileged()["grasp_point"]) if on_shirt else self.miss_point(env)

    def miss_point(self, env: ShirtGraspEnv) -> np.ndarray:
        """A point just beside the shirt: its open footprint 1-4 cm clear of the cloth."""
        vertices = env.privileged()["shirt_vertices"][:, :2]
        distractors = env.privileged()["distractors"][:, :2]
        centre = vertices.mean(axis=0)
        candidates = []
        for angle in self.rng.uniform(0, 2 * np.pi, size=6):
            direction = np.array([np.cos(angle), np.sin(angle)])
            reach = ((vertices - centre) @ direction).max() + np.abs(direction) @ FOOTPRINT
            point = centre + direction * (reach + self.rng.uniform(0.01, 0.04))
            clearance = np.linalg.norm(distractors - point, axis=1).min() if len(distractors) else 1.0
            candidates.append((clearance, point))
        point = max(candidates, key=lambda c: c[0])[1]
        low, high = env.config.workspace_low, env.config.workspace_high
        return np.clip(point, low[:2], high[:2])

    def grasp_and_lift(self, env: ShirtGraspEnv, retries: int = 2) -> Iterator[Action]:
        """Grasp the shirt near its middle and lift it clear; open and retry if it slipped."""
        for _ in range(retries + 1):
            yield from self.pinch(env, self.noisy(env.privileged()["grasp_point"]),
                                  lift=self.rng.uniform(0.3, 0.4))
            if env.privileged()["lift_fraction"] > 0.8:
                return
            yield from self.set_gripper(0)

    def terminate(self) -> Iterator[Action]:
        yield Action(gripper=self.gripper, terminate=1)

    # -- protocols -------------------------------------------------------------------------
    def missed_grasp(self, env: ShirtGraspEnv) -> Iterator[Action]:
        """Close the way `self.miss_mode` says and start lifting, empty."""
        if self.miss_mode == "far":
            yield from self.pinch(env, self.miss_point(env), lift=self.rng.uniform(0.05, 0.1))
            return
        point = self.noisy(env.privileged()["grasp_point"])
        point = np.array([point[0], point[1], 0.0])
        yield from self.move(env, point + [0, 0, HOVER])
        if self.miss_mode == "near":
            yield from self.move(env, point + [0, 0, self.rng.uniform(*NEAR_MISS_HEIGHT)])
        yield from self.set_gripper(1)
        yield from self.move(env, env.target + [0, 0, self.rng.uniform(0.05, 0.1)])

    def vbt(self, env: ShirtGraspEnv) -> Iterator[Action]:
        """Miss on purpose and start lifting, open, go back, grasp and lift."""
        yield from self.missed_grasp(env)
        yield from self.set_gripper(0)
        yield from self.grasp_and_lift(env)
        yield from self.terminate()

    def success(self, env: ShirtGraspEnv) -> Iterator[Action]:
        yield from self.grasp_and_lift(env)
        yield from self.terminate()

    def coverage(self, env: ShirtGraspEnv) -> Iterator[Action]:
        """Attempts in quick succession, on and beside the shirt, some lifted and released."""
        for _ in range(int(self.rng.integers(3, 6))):
            point = self.aim(env, on_shirt=self.rng.random() < 0.5)
            yield from self.pinch(env, point, lift=self.rng.uniform(0.03, 0.15))
            yield from self.set_gripper(0)
        if self.rng.random() < 0.5:
            yield from self.grasp_and_lift(env, retries=0)
        yield from self.terminate()

    def play(self, env: ShirtGraspEnv) -> Iterator[Action]:
        """Push, drag, lift and drop things, not aimed at the task."""
        while True:
            choice = self.rng.integers(3)
            distractors = env.privileged()["distractors"]
            if choice == 0 and len(distractors):
                yield from self.push(env, distractors[self.rng.integers(len(distractors))])
            elif choice <= 1:
                vertices = env.privileged()["shirt_vertices"]
                yield from self.push(env, vertices[self.rng.integers(len(vertices))])
            else:
                vertices = env.privileged()["shirt_vertices"]
                edge = vertices[self.rng.integers(len(vertices))]
                yield from self.pinch(env, edge, lift=self.rng.uniform(0.0, 0.2))
                yield from self.move(env, env.target + np.r_[self.rng.uniform(-0.12, 0.12, 2), 0])
                yield from self.set_gripper(0)
            if self.rng.random() < 0.15:
                yield from self.terminate()

    def push(self, env: ShirtGraspEnv, thing) -> Iterator[Action]:
        """Come down beside `thing`, closed, and sweep through it along the table."""
        direction = self.rng.normal(size=2)
        direction /= np.linalg.norm(direction)
        start = np.r_[np.asarray(thing)[:2] - direction * 0.1, 0.015]
        yield from self.set_gripper(1, wait=0)
        yield from self.move(env, start + [0, 0, HOVER])
        yield from self.move(env, start)
        yield from self.move(env, start + np.r_[direction * self.rng.uniform(0.15, 0.25), 0])
        yield from self.move(env, env.target + [0, 0, HOVER])
        yield from self.set_gripper(0, wait=0)

    def actions(self, protocol: str, env: ShirtGraspEnv) -> Iterator[Action]:
        """The action stream that plays `protocol` in `env` (which must be reset)."""
        self.gripper = 0
        scripts = {"vbt": self.vbt, "success": self.success, "coverage": self.coverage, "play": self.play}
        if protocol not in scripts:
            raise ValueError(f"protocol: expected one of {sorted(scripts)}, got {protocol!r}")
        return scripts[protocol](env)

    def source(self, protocol: str, env: ShirtGraspEnv) -> Callable[[dict], Action]:
        """The stream as the episode runner pulls it (it reads the env, not the observation)."""
        stream = self.actions(protocol, env)
        return lambda observation: next(stream)
