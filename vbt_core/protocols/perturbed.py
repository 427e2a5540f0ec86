"""A scripted operator that plays its protocol cleanly but for one injected defect, and says at
which steps it put it: what the quality flags (vbt_core/data/flags.py) are tested against.

    operator = PerturbingOperator(seed, "jitter")
    runner.run("success", seed, operator.source("success", env))
    operator.injected   # (first step, last step) of the defect

Defects, each injected once after `after` clean steps (slip: at the first lift past 80%):
- idle: 15 steps with no motion, the gripper as it was;
- jitter: 8 steps of 3 cm moves along x, reversing every step;
- chatter: the gripper toggled on 8 steps in a row;
- edge_stall: a move to the workspace's +x bound, then 10 steps pushing past it;
- slip: while the shirt is held past 80% lifted, the pads stop touching it for 12 steps of
  rising 1 cm a step: the shirt falls from a closed gripper (a grip that fails, not the
  operator).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from vbt_core.data.flags import Trace
from vbt_core.protocols.runner import EpisodeRunner, PastStep
from vbt_core.protocols.scripted import ScriptedOperator
from vbt_core.sim import Action, ShirtGraspEnv, SimConfig

DEFECTS = ("idle", "jitter", "chatter", "edge_stall", "slip")
SLACK = 3  # steps a flag may reach past its injection: the clean pause before it, a toggle after


class PerturbingOperator(ScriptedOperator):
    def __init__(self, seed: int, defect: str, after: int = 6, **kwargs):
        if defect not in DEFECTS:
            raise ValueError(f"defect: expected one of {', '.join(DEFECTS)}, got {defect!r}")
        super().__init__(seed, **kwargs)
        self.defect, self.after = defect, after
        self.injected: tuple[int, int] | None = None

    def actions(self, protocol: str, env: ShirtGraspEnv) -> Iterator[Action]:
        clean = super().actions(protocol, env)
        step = 0
        for action in clean:
            if self.injected is None and self._due(env, step):
                for injected in self._defect(env):
                    first = step if self.injected is None else self.injected[0]
                    self.injected = (first, step)
                    yield injected
                    step += 1
            yield action
            step += 1

    def _due(self, env: ShirtGraspEnv, step: int) -> bool:
        if self.defect == "slip":
            return self.gripper == 1 and env.privileged()["lift_fraction"] > 0.8
        return step >= self.after

    def _defect(self, env: ShirtGraspEnv) -> Iterator[Action]:
        g = self.gripper
        if self.defect == "idle":
            yield from (Action(gripper=g) for _ in range(15))
        elif self.defect == "jitter":
            yield from (Action(dx=0.03 * (-1) ** i, gripper=g) for i in range(8))
        elif self.defect == "chatter":
            yield from (Action(gripper=(1 - g) if i % 2 == 0 else g) for i in range(8))
        elif self.defect == "edge_stall":
            edge = np.asarray(env.target, dtype=float).copy()
            edge[0] = env.config.workspace_high[0]
            for action in self.move(env, edge, max_steps=15):
                yield action
            yield from (Action(dx=0.03, gripper=g) for _ in range(10))
        else:
            yield from self._slip(env)

    def _slip(self, env: ShirtGraspEnv) -> Iterator[Action]:
        """The pads stop colliding, so nothing holds the cloth. Frictionless pads, or fingers
        opened under a closed command, were tried first: the cloth pinched between the pads
        stayed lifted either way (its vertices are caught by the pads' geometry)."""
        model, pads = env.physics.model, env.physics.pad_geoms
        saved = model.geom_contype[pads].copy(), model.geom_conaffinity[pads].copy()
        model.geom_contype[pads] = model.geom_conaffinity[pads] = 0
        try:
            yield from (Action(dz=0.01, gripper=1) for _ in range(12))
        finally:
            model.geom_contype[pads], model.geom_conaffinity[pads] = saved

class _Kept:
    """A sink that keeps the first observation and every step record."""

    def start(self, protocol, seed, sim_config, observation):
        self.first, self.steps = observation, []

    def record(self, step):
        self.steps.append(step)


def play(env: ShirtGraspEnv, protocol: str, seed: int, defect: str | None = None) -> tuple[Trace, tuple[int, int] | None]:
    """One episode of `protocol` in scene `seed`, clean (defect None) or with `defect`, as the
    flags read it from the store; and the steps the defect was injected at."""
    operator = ScriptedOperator(seed) if defect is None else PerturbingOperator(seed, defect)
    kept = _Kept()
    result = EpisodeRunner(env, kept).run(protocol, seed, operator.source(protocol, env))
    steps = [PastStep(r.action, r.observation["ee_pos"], r.info) for r in kept.steps]
    return (Trace.from_steps(protocol, kept.first["ee_pos"], steps, result.success, operator_success=result.success),
            getattr(operator, "injected", None))


def play_many(config: SimConfig, plays: Iterable[tuple[str, int, str | None]],
              workers: int) -> list[tuple[Trace, tuple[int, int] | None]]:
    """`play` for each (protocol, seed, defect), in order, spread over `workers` processes (each
    its own simulator of `config`; spawned, as MuJoCo's rendering does not survive fork). A
    play depends on its seed alone, so the results are those of one simulator playing them all."""
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                             initializer=_open_simulator, initargs=(config.to_dict(),)) as pool:
        return list(pool.map(_play, plays))


_simulator: ShirtGraspEnv | None = None  # a play_many worker's own


def _open_simulator(config: dict) -> None:
    global _simulator
    _simulator = ShirtGraspEnv(SimConfig.from_dict(config))


def _play(args: tuple[str, int, str | None]) -> tuple[Trace, tuple[int, int] | None]:
    return play(_simulator, *args)
