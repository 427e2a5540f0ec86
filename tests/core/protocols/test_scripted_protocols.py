"""Each scripted operator plays its protocol in the real simulator; the protocol follows."""

import numpy as np
import pytest

from vbt_core.protocols import make_protocol
from vbt_core.protocols.runner import EpisodeRunner
from vbt_core.protocols.scripted import ScriptedOperator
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


def play(env, protocol, seed, script=None):
    sink = Steps()
    result = EpisodeRunner(env, sink).run(protocol, seed, ScriptedOperator(seed).source(script or protocol, env))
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
