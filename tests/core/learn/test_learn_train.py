"""Image runs on real ShirtGraspEnv episodes: end to end, exact resume, inference, rollouts."""

import dataclasses
from collections import deque

import jax
import numpy as np
import pytest

from vbt_core.learn import NetConfig, PolicyActor, TrainConfig, load_model, read_metrics, train
from vbt_core.learn.encoders import space_to_depth
from vbt_core.learn.model import Model
from vbt_core.learn.policy import FrameStack, act_batch, stack
from vbt_core.protocols.runner import EpisodeRunner
from vbt_core.contract import OBSERVATION_KEYS
from vbt_core.data import EpisodeArrays, TransitionDataset
from vbt_core.sim import EnvSpec, ShirtGraspEnv, SimConfig

from .sources import TINY_IMAGES, scripted_episodes

FRAME = 32  # stored frames; the networks see TINY_IMAGES.image_size


def image_config(algo="iql", steps=6, **kw):
    return TrainConfig(**{"algo": algo, "steps": steps, "batch_size": 8, "net": TINY_IMAGES, "log_every": 1,
                          "checkpoint_every": 3, **kw})


class Stop(Exception):
    pass


@pytest.fixture(scope="module")
def episodes():
    return scripted_episodes(num=2, steps=6, size=FRAME)


@pytest.fixture(scope="module")
def full_run(episodes, tmp_path_factory):
    workdir = tmp_path_factory.mktemp("full")
    return workdir, train(image_config(), episodes, workdir)


def test_interrupted_run_resumes_to_identical_state(episodes, full_run, tmp_path):
    _, uninterrupted = full_run

    def interrupt(step, metrics):
        if step == 4:  # after the checkpoint at 3: step 4 is lost and redone
            raise Stop

    with pytest.raises(Stop):
        train(image_config(), episodes, tmp_path, on_metrics=interrupt)
    seen = []
    resumed = train(image_config(), episodes, tmp_path, on_metrics=lambda step, m: seen.append(step))
    assert seen == [4, 5, 6]
    for a, b in zip(jax.tree.leaves(uninterrupted), jax.tree.leaves(resumed)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert [m["step"] for m in read_metrics(tmp_path)] == [1, 2, 3, 4, 5, 6]
    assert all(np.isfinite(v) for m in read_metrics(tmp_path) for v in m.values())


def test_resume_refuses_a_different_learning_config(episodes, full_run):
    workdir, _ = full_run
    with pytest.raises(ValueError, match="gamma"):
        train(image_config(gamma=0.5), episodes, workdir)
    train(image_config(log_every=2), episodes, workdir)  # steps reached: nothing to do, no error
    with pytest.raises(ValueError, match="steps: .* trained to 6 steps, past the 3"):
        train(image_config(steps=3), episodes, workdir)  # its step-3 checkpoint is pruned: no longer run to hand back


def test_loaded_model_evaluates_q_v_pi_on_raw_batches(episodes, full_run):
    workdir, agent = full_run
    model = load_model(workdir)
    assert model.step == 6 and model.algo == "iql"
    assert model.env == EnvSpec(FRAME, FRAME), "the checkpoint keeps its data's contract"
    batch = episodes.batch(np.arange(5))
    obs = batch["observations"]
    assert model.q(obs, batch["actions"]).shape == (5,)
    assert model.v(obs).shape == (5,)
    pi = model.pi(obs)
    assert pi["mean"].shape == (5, 3) and (np.abs(pi["mean"]) <= 0.05).all()
    assert ((pi["gripper_prob"] >= 0) & (pi["gripper_prob"] <= 1)).all()
    actions = model.act(obs)
    assert actions.shape == (5, 5) and set(np.unique(actions[:, 3:])) <= {0.0, 1.0}
    assert np.isfinite(model.log_prob(obs, batch["actions"])).all()
    same = Model(image_config(), agent.params, target=agent.target)
    assert np.allclose(same.q(obs, batch["actions"]), model.q(obs, batch["actions"]), atol=1e-6)


@pytest.mark.parametrize("algo, stem", [("bc", "conv"), ("awac", "patch")])
def test_bc_and_awac_train_on_images(algo, stem, episodes, tmp_path):
    config = image_config(algo, steps=2, net=dataclasses.replace(TINY_IMAGES, stem=stem))
    train(config, episodes, tmp_path)
    model = load_model(tmp_path)
    obs = episodes.batch(np.arange(3))["observations"]
    assert model.act(obs).shape == (3, 5)
    if algo == "bc":
        with pytest.raises(ValueError, match="bc"):
            model.q(obs, np.zeros((3, 5), np.float32))
    else:
        assert np.isfinite(model.v(obs)).all()


def test_policy_actor_stacks_frames_like_training(full_run):
    """What the policy sees at each step is the dataset's stacked observation of that step."""
    workdir, _ = full_run
    env = ShirtGraspEnv(SimConfig(image_height=FRAME, image_width=FRAME, settle_steps=10))
    runner = EpisodeRunner(env)

    def play(actor, steps):
        obs, actions, seen, inputs = runner.start("evaluation", 0), [], [], []
        while len(actions) < steps and not env.done:
            seen.append(obs)
            actions.append(actor(obs))
            inputs.append(stack(actor.frames.history))
            obs = runner.step(actions[-1]).observation
        return actions, seen + [obs], inputs

    try:
        model = load_model(workdir)
        actions, seen, inputs = play(PolicyActor(model), 6)
        assert len(actions) == 6 and env.step_count == 6
        assert all(a.gripper in (0, 1) and a.terminate in (0, 1) for a in actions)
        episode = EpisodeArrays(1, *(np.stack([o[k] for o in seen]) for k in OBSERVATION_KEYS),
                                np.stack([a.to_array() for a in actions]), np.zeros(6, bool), np.zeros(6, bool))
        stored = TransitionDataset([episode], {1: False}).episode(1)["observations"]
        for key in OBSERVATION_KEYS:
            assert np.array_equal(np.concatenate([i[key] for i in inputs]), stored[key]), key
        first, _, _ = play(PolicyActor(model), 1)
        assert np.allclose(first[0].to_array(), actions[0].to_array())  # the mode: deterministic
        sampled, _, _ = play(PolicyActor(model, sample=True, seed=1), 2)
        assert 1 <= len(sampled) <= 2 and env.done == (sampled[-1].terminate == 1)
    finally:
        env.close()


def test_stacking_repeats_the_first_observation_then_slides():
    frames = [{"wrist": np.full((2, 2, 3), i, np.uint8), "gripper_closed": i % 2} for i in range(6)]
    history = deque([frames[0]] * 4, maxlen=4)
    assert stack(history)["wrist"][0, :, 0, 0, 0].tolist() == [0, 0, 0, 0]
    for f in frames[1:]:
        history.append(f)
    batch = stack(history)
    assert batch["wrist"].shape == (1, 4, 2, 2, 3) and batch["wrist"][0, :, 0, 0, 0].tolist() == [2, 3, 4, 5]
    assert batch["gripper_closed"].dtype == np.float32 and batch["gripper_closed"][0].tolist() == [0, 1, 0, 1]


def test_the_patch_stem_is_a_2x2_stride_2_convolution():
    x = jax.random.uniform(jax.random.key(0), (3, 8, 6, 12))
    kernel = jax.random.normal(jax.random.key(1), (2, 2, 12, 5))
    conv = jax.lax.conv_general_dilated(x, kernel, (2, 2), "VALID", dimension_numbers=("NHWC", "HWIO", "NHWC"))
    assert np.allclose(space_to_depth(x) @ kernel.reshape(-1, 5), conv, atol=1e-5)
    with pytest.raises(ValueError, match="net.stem"):
        NetConfig(stem="vit")
    with pytest.raises(ValueError, match="even"):
        NetConfig(image_size=33, stem="patch")


def test_bad_config_names_the_field():
    with pytest.raises(ValueError, match="algo"):
        TrainConfig(algo="ppo")
    with pytest.raises(ValueError, match="expectile"):
        TrainConfig(expectile=1.5)
    assert NetConfig(channels=(8, 8), blocks=2).blocks == (2, 2)
    with pytest.raises(ValueError, match="net.blocks"):
        TrainConfig.from_dict({**TrainConfig().to_dict(), "net": {**TINY_IMAGES.__dict__, "blocks": (1,)}})


def test_iqls_served_q_is_the_target_network_its_advantage_reads(episodes, full_run):
    """q(): the target encoder with the target critic; v(): the online V, as the advantage."""
    workdir, agent = full_run
    model = load_model(workdir)
    batch = episodes.batch(np.arange(5))
    obs, actions = batch["observations"], batch["actions"]
    target = jax.device_get(agent.target)
    served = Model(model.config, {**model.params, **target})
    online = Model(model.config, model.params)
    online_encoder = Model(model.config, {**model.params, "critic": target["critic"]})
    assert np.allclose(model.q(obs, actions), served.q(obs, actions), atol=1e-6)
    for other in (online, online_encoder):
        assert not np.allclose(model.q(obs, actions), other.q(obs, actions), atol=1e-6)
    assert np.array_equal(model.v(obs), online.v(obs))


def test_a_batched_policy_call_gives_each_stack_what_it_gets_alone(full_run):
    """act_batch (an A/B worker's one call for all its simulators) returns for each stack the
    action that stack gets alone, however many share the call and in whatever order."""
    workdir, _ = full_run
    model = load_model(workdir)
    env = ShirtGraspEnv(SimConfig(image_height=FRAME, image_width=FRAME, settle_steps=10))
    try:
        stacks = []
        for seed in range(8):
            frames = FrameStack()
            observation = env.reset(seed=seed)
            for _ in range(seed % 3):
                frames.push(observation)
                observation = env.step({"dx": 0.01 * seed, "dy": -0.01, "dz": -0.02, "gripper": 0,
                                        "terminate": 0})[0]
            stacks.append(frames.push(observation))
    finally:
        env.close()
    alone = [act_batch(model, [s], rows=1)[0] for s in stacks]
    for count in (2, 3, 5, 8):
        assert act_batch(model, stacks[:count], rows=count) == alone[:count]
        assert act_batch(model, stacks[:count]) == alone[:count]  # padded to POLICY_BATCH rows
    assert act_batch(model, stacks[::-1], rows=3) == alone[::-1]
