"""Each scripted operator plays its protocol in the real simulator; the protocol follows."""

import numpy as np
import pytest

from vbt_core.protocols import make_protocol
from vbt_core.protocols.runner import EpisodeRunner
from vbt_core.protocols.scripted import (DEFAULT_MISS_MIX, FOOTPRINT, HOVER, NEAR_MISS_HEIGHT, ScriptedOperator,
                                         draw_miss_mode)
from vbt_core.sim import ShirtGraspEnv, SimConfig


@pytest.fixture(scope="module")
def env():
    env = ShirtGraspEnv(SimConfig(image_height=32, image_width=32))
    yield env
    env.close()


class Steps:
    """A sink that keeps the step records."""

    def start(self, protocol, seed, sim_config, observation):
        self.steps = []

    def record(self, step):
        self.steps.append(step)


def play(env, protocol, seed, script=None, miss_mix=None):
    sink = Steps()
    operator = ScriptedOperator(seed, miss_mix=miss_mix)
    result = EpisodeRunner(env, sink).run(protocol, seed, operator.source(script or protocol, env))
    return result, [step.action for step in sink.steps]


def toggles(actions):
    gripper, found = 0, []
    for step, action in enumerate(actions):
        if action.gripper != gripper:
            found.append((step, "close" if action.gripper else "open"))
            gripper = action.gripper
    return found


def test_vbt_episode_conforms_with_key_events_at_the_toggles(env):
    result, actions = play(env, "vbt", seed=1)
    assert result.conforms and result.success
    kinds = [e.kind for e in result.key_events]
    assert kinds[:2] == ["missed_grasp", "recovery_open"] and kinds[-1] == "successful_grasp"
    toggle_steps = [step for step, _ in toggles(actions)]
    assert [e.step for e in result.key_events] == toggle_steps
    # The guide went through its phases in order, each step tagged with the phase it was taken in.
    phases = [p for i, p in enumerate(result.phases) if i == 0 or result.phases[i - 1] != p]
    assert phases == ["failure", "recovery", "success", "done"]
    assert result.phases[result.key_events[0].step] == "failure"
    assert result.phases[result.key_events[1].step] == "recovery"


@pytest.mark.parametrize("mode", ["premature", "near", "far"])
def test_each_miss_mode_closes_where_it_says_then_recovers(env, mode):
    seed = 6
    env.reset(seed=seed)
    privileged = env.privileged()
    grasp_point, cloth = privileged["grasp_point"][:2], privileged["shirt_vertices"][:, :2]
    sink = Steps()
    operator = ScriptedOperator(seed, miss_mix={mode: 1.0})
    result = EpisodeRunner(env, sink).run("vbt", seed, operator.source("vbt", env))
    assert operator.miss_mode == mode and result.conforms and result.success
    miss = result.key_events[0]
    assert miss.kind == "missed_grasp"
    # Where the tool was when it closed: the observation before the closing action.
    closed_at = np.asarray(sink.steps[miss.step - 1].observation["ee_pos"])
    offset = np.linalg.norm(closed_at[:2] - grasp_point)
    if mode == "far":  # the open footprint clear of every cloth vertex
        clear = np.abs(cloth - closed_at[:2]) > FOOTPRINT
        assert clear.any(axis=1).all() and offset > 0.1
    else:  # over the grasp point (approach noise 1.2 cm), at the mode's height
        assert offset < 0.05
        low, high = (HOVER - 0.01, HOVER + 0.01) if mode == "premature" else NEAR_MISS_HEIGHT
        assert low - 0.006 < closed_at[2] < high + 0.006


def test_the_miss_mode_is_drawn_per_seed_from_the_mix_on_its_own_stream():
    modes = [draw_miss_mode(seed) for seed in range(200)]
    assert set(modes) == set(DEFAULT_MISS_MIX) and 60 < modes.count("premature") < 140
    assert modes == [draw_miss_mode(seed) for seed in range(200)]
    assert {draw_miss_mode(seed, {"far": 1.0}) for seed in range(20)} == {"far"}
    # The mode has a stream of its own: every other draw of an episode is the same whatever the mix.
    assert ScriptedOperator(3, miss_mix={"far": 1.0}).rng.random() == ScriptedOperator(3).rng.random()
    for bad, field in (({"early": 1.0}, "unknown modes"), ({"near": 0.5}, "sum to 1")):
        with pytest.raises(ValueError, match=f"miss_mix: .*{field}"):
            draw_miss_mode(0, bad)


def test_vbt_episode_that_never_misses_does_not_conform(env):
    result, _ = play(env, "vbt", seed=2, script="success")
    assert result.success and not result.conforms
    assert "missed_grasp" not in [e.kind for e in result.key_events]


def test_vbt_guide_warns_when_the_shirt_is_grasped_first():
    protocol = make_protocol("vbt")
    obs = {"ee_pos": np.array([0.5, 0.0, 0.01])}
    protocol.observe({"gripper": 1}, obs, {"grasped": True, "lift_fraction": 0.0, "success": False})
    obs = {"ee_pos": np.array([0.5, 0.0, 0.3])}
    protocol.observe({"gripper": 1}, obs, {"grasped": True, "lift_fraction": 1.0, "success": True})
    guide = protocol.guide()
    assert guide.phase == "failure" and guide.warnings
    assert guide.checklist == (("missed grasp", False), ("recovery", False), ("success", False))


def test_success_protocol(env):
    result, _ = play(env, "success", seed=3)
    assert result.conforms and result.success
    assert [e.kind for e in result.key_events] == ["successful_grasp"]


def test_coverage_protocol_has_many_attempts(env):
    result, _ = play(env, "coverage", seed=4)
    closes = [e for e in result.key_events if e.kind.endswith("grasp")]
    assert result.conforms and len(closes) >= 3


def test_play_protocol_touches_things(env):
    result, _ = play(env, "play", seed=5)
    assert result.conforms


def test_unknown_protocol_is_refused():
    with pytest.raises(ValueError, match="protocol"):
        make_protocol("dance")
