"""Quality flags: each motion flag finds its defect, injected by the perturbing operator into
otherwise clean plays in the real simulator, at the steps it was put; 50 clean scripted plays
of every protocol raise none; the episode flags read how an episode ended."""

import numpy as np
import pytest

from vbt_core.data.flags import MOTION_FLAGS, Trace, episode_flags, quality_flags
from vbt_core.protocols import COLLECTION_PROTOCOLS
from vbt_core.protocols.perturbed import DEFECTS, SLACK, PerturbingOperator, play, play_many
from vbt_core.sim import ShirtGraspEnv, SimConfig

CONFIG = SimConfig(image_height=32, image_width=32)


@pytest.fixture(scope="module")
def env():
    env = ShirtGraspEnv(CONFIG)
    yield env
    env.close()


def motion(trace):
    return [f for f in quality_flags(trace) if f.name in MOTION_FLAGS]


@pytest.mark.parametrize("defect", DEFECTS)
@pytest.mark.parametrize("protocol", ["success", "vbt"])
def test_each_flag_finds_its_defect_at_the_steps_it_was_injected(env, protocol, defect):
    for seed in (1000, 1001):
        trace, (first, last) = play(env, protocol, seed, defect)
        flags = motion(trace)
        assert [f.name for f in flags] == [defect], (seed, flags)
        assert first - SLACK <= flags[0].start <= flags[0].end <= last + SLACK, (seed, (first, last), flags)
        assert flags[0].end - flags[0].start >= 1


@pytest.mark.parametrize("protocol", COLLECTION_PROTOCOLS)
def test_fifty_clean_scripted_plays_raise_no_motion_flag(protocol):
    plays = play_many(CONFIG, [(protocol, seed, None) for seed in range(50)], workers=2)
    raised = {seed: motion(trace) for seed, (trace, _) in enumerate(plays)}
    assert {seed: flags for seed, flags in raised.items() if flags} == {}


def test_an_unknown_defect_is_refused():
    with pytest.raises(ValueError, match="defect: expected one of idle, jitter"):
        PerturbingOperator(0, "wobble")


def trace(protocol="success", steps=20, terminate=True, lift_end=0.9, **kwargs):
    actions = np.zeros((steps, 5))
    actions[:, 0] = 0.02  # moving all along: no idle
    actions[-1, 4] = float(terminate)
    ee = np.c_[np.linspace(0.3, 0.3 + 0.02 * steps, steps + 1), np.zeros(steps + 1), np.full(steps + 1, 0.1)]
    infos = [{"lift_fraction": lift_end if i == steps - 1 else 0.0, "grasped": False, "touching": [],
              "success": lift_end > 0.8 and i == steps - 1} for i in range(steps)]
    return Trace(protocol, actions, ee, infos, **{"success": lift_end > 0.8, **kwargs})


def test_episode_flags_read_how_it_ended():
    assert "timeout" not in [f.name for f in episode_flags(trace("play", terminate=False, lift_end=0.0))]  # play may run out
    timeout = episode_flags(trace("coverage", terminate=False, lift_end=0.0))
    assert [f.name for f in timeout][:1] == ["timeout"] and timeout[0].start == 19
    said = episode_flags(trace("vbt", lift_end=0.2, operator_success=True))
    assert "operator_vs_sim" in [f.name for f in said]
    assert [f.name for f in episode_flags(trace("evaluation", lift_end=0.9, majority=False))] == ["label_vs_sim"]
    assert episode_flags(trace("evaluation", lift_end=0.9, majority=True)) == []
    # the success model against the majority: only when it is 0.9 sure of the other outcome
    doubted = [f.name for f in episode_flags(trace("evaluation", lift_end=0.9, majority=True, predicted_success=0.1))]
    assert doubted == ["model_vs_label"]
    assert episode_flags(trace("evaluation", lift_end=0.9, majority=True, predicted_success=0.11)) == []
    assert episode_flags(trace("evaluation", lift_end=0.9, predicted_success=0.0)) == []  # undecided: no majority


def test_conformance_names_the_rules_not_met():
    # a success episode that never grasped: the protocol's own checklist says what is missing
    (flag,) = [f for f in episode_flags(trace("success", lift_end=0.0)) if f.name == "conformance"]
    assert (flag.start, flag.end) == (0, 19) and "not met: grasp, lifted" in flag.reason
