"""The training environments: the frozen encoder beside the twin, in spawned processes; each
decision held for `action_repeat` frames with perception on every one; several environments
feeding one learner."""

from __future__ import annotations

import signal
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from ease_agent import checkpoint
from ease_agent.control.controller import EaseController
from ease_agent.control.dqn import DqnConfig
from ease_agent.control.replay_buffer import NO_ACTION
from ease_agent.perception.encoder import LITE0, STRIDE_16, EncoderConfig, FeatureEncoder
from ease_agent.perception.pipeline import Perception, PerceptionConfig
from ease_agent.training import curve
from ease_agent.training.feature_env import FeatureEnvSpec, feature_envs, make_feature_env
from ease_agent.training.trainer import TrainConfig, Trainer
from sim_twin.env import EaseTrackEnv

ENCODER = EncoderConfig(backend="onnxruntime")  # a seeded random B0, as ONNX Runtime runs it


@pytest.fixture(scope="module")
def calibrated() -> Perception:
    """A random encoder whose batch-norm statistics were re-estimated on twin frames: they must
    reach the environments, or their features are another network's."""
    perception = Perception(PerceptionConfig(encoder=ENCODER))
    env = EaseTrackEnv("room")
    frames = [env.reset(seed=3)[0]] + [env.step(3)[0] for _ in range(15)]
    env.close()
    perception.calibrate(frames)
    return perception


def spec_of(perception: Perception, **changes: object) -> FeatureEnvSpec:
    spec = FeatureEnvSpec(encoder=ENCODER, encoder_state=perception.encoder.net.state_dict(), repeat=3,
                          env_options={"max_steps": 5})
    return replace(spec, **changes)  # type: ignore[arg-type]


def test_each_frame_is_encoded_by_the_learners_encoder_and_a_step_holds_the_action(calibrated) -> None:  # type: ignore[no-untyped-def]
    wrapped = make_feature_env(spec_of(calibrated))
    plain = EaseTrackEnv("room", max_steps=5)
    try:
        observation, info = wrapped.reset(seed=11)
        features = observation["features"]
        assert set(observation) == {"features"}  # B0 attends its last stage: nothing else to hand over
        frame, _ = plain.reset(seed=11)
        expected = calibrated.encoder.encode(frame)[0].numpy()
        np.testing.assert_allclose(features[0], expected, rtol=1e-4, atol=1e-4)
        assert info["frames"] == 1 and not features[1:].any()
        fresh = FeatureEncoder(ENCODER).encode(frame)[0].numpy()  # the statistics before calibration
        assert not np.allclose(features[0], fresh, atol=1e-2)

        observation, total, terminated, truncated, info = wrapped.step(3)
        features = observation["features"]
        rewards = []
        for index in range(3):  # the same primitive for each of the three frames
            frame, reward, *_ = plain.step(3)
            rewards.append(reward)
            expected = calibrated.encoder.encode(frame)[0].numpy()
            np.testing.assert_allclose(features[index], expected, rtol=1e-4, atol=1e-4)
        assert info["frames"] == 3 and not (terminated or truncated)
        np.testing.assert_allclose(info["rewards"], rewards, rtol=1e-6)
        assert total == pytest.approx(sum(rewards))
        # Two frames are left of the five: the step ends with the episode, the rest is empty.
        observation, _, _, truncated, info = wrapped.step(3)
        features = observation["features"]
        assert truncated and info["frames"] == 2 and features[:2].any() and not features[2].any()
    finally:
        wrapped.close()
        plain.close()


@pytest.mark.timeout(300)
def test_environments_in_spawned_processes_give_what_this_process_gives(calibrated) -> None:  # type: ignore[no-untyped-def]
    spec = spec_of(calibrated)
    runs = []
    handler = signal.getsignal(signal.SIGINT)
    for processes in (True, False):
        envs = feature_envs(replace(spec, own_process=processes), 2, processes=processes)
        # The environment AsyncVectorEnv builds here to read the spaces leaves Ctrl-C alone.
        assert signal.getsignal(signal.SIGINT) is handler
        try:
            observations, _ = envs.reset(seed=[5, 6])
            steps = [(observations["features"], np.ones(2, int))]
            for actions in ([0, 3], [4, 2], [1, 1], [3, 4]):
                observations, rewards, terminated, truncated, info = envs.step(np.array(actions))
                steps.append((observations["features"], info["frames"]))
            runs.append(steps)
        finally:
            envs.close()
    spawned, here = runs
    for (features_a, frames_a), (features_b, frames_b) in zip(spawned, here, strict=True):
        np.testing.assert_allclose(features_a, features_b, rtol=1e-4, atol=1e-4)
        assert list(frames_a) == list(frames_b)
    # 3 frames, the last 2 of 5 (the episode ends), then the restart (1 frame), then 3 again.
    assert [list(frames) for _, frames in here[1:]] == [[3, 3], [2, 2], [1, 1], [3, 3]]
    assert not np.allclose(here[1][0][0], here[1][0][1])  # two seeds, two episodes


def small_config(**changes: object) -> TrainConfig:
    config = TrainConfig(variant="supervised", steps=40, stage_one_steps=10, update_every=2,
                         checkpoint_every=10**9, calibration_frames=0, environments=1,
                         environment_processes=False, action_repeat=2,
                         perception=PerceptionConfig(encoder=ENCODER),
                         dqn=DqnConfig(hidden=16, batch=4, replay_capacity=400, burn_in=1, unroll=2),
                         env_options={"max_steps": 12})
    return replace(config, **changes)  # type: ignore[arg-type]


def test_a_decision_is_stored_once_with_the_rewards_of_the_frames_it_was_held_for(tmp_path: Path) -> None:
    frame_rewards: list[float] = []
    trainer = Trainer(small_config(), tmp_path)
    try:
        trainer.run(lambda progress, metrics: frame_rewards.append(metrics["tracking"]))
        replay = trainer.learner.replay
        stored = len(replay)
        actions = replay.actions[:stored]
        rewards = replay.rewards[:stored].tolist()
    finally:
        trainer.close()
    assert trainer.progress.step == 40 == len(frame_rewards)
    assert trainer.progress.decisions == 20
    # The run's curve: each finished episode's AR, AL and the step it ended at (12 frames each).
    episodes = curve.read_csv(tmp_path / "curve.csv")
    assert [(round(ar, 3), al) for ar, al, _ in episodes] == [
        (round(s[0], 3), s[1]) for s in trainer.progress.episode_scores]
    assert [step for *_, step in episodes] == [12, 24, 36]
    assert cv2.imread(str(tmp_path / "curve.png")) is not None
    # Episodes of 12 frames: 6 decisions each, then the final observation (no action).
    assert [score[1] for score in trainer.progress.episode_scores] == [12, 12, 12]
    assert stored == 3 * 7 + 2 and (actions == NO_ACTION).sum() == 3
    decisions = [r for r, a in zip(rewards, actions.tolist(), strict=True) if a != NO_ACTION]
    pairs = [frame_rewards[i] + frame_rewards[i + 1] for i in range(0, 40, 2)]
    np.testing.assert_allclose(decisions, pairs[:len(decisions)], rtol=1e-5, atol=1e-6)
    assert trainer.learner.updates > 0
    # The checkpoint carries the repeat, and the agent built from it holds each action as long.
    model = checkpoint.load(tmp_path / "agent.pt", backend="onnxruntime")
    assert model.action_repeat == 2 and model.info["action_repeat"] == 2
    controller = EaseController(model)
    calls = []
    act = controller.policy.act
    controller.policy.act = lambda *a, **k: calls.append(1) or act(*a, **k)  # type: ignore[method-assign]
    env = EaseTrackEnv("room")
    frame, _ = env.reset(seed=1)
    for _ in range(6):
        frame = env.step(controller.decide(frame).action)[0]
    env.close()
    assert len(calls) == 3


def test_two_environments_feed_one_learner_with_episodes_of_their_own(tmp_path: Path) -> None:
    trainer = Trainer(small_config(environments=2, action_repeat=1, steps=60), tmp_path)
    try:
        trainer.run()
        replay = trainer.learner.replay
        assert replay.totals[0] > 0 and replay.totals[1] > 0
        rings = [set(replay.episode[ring * replay.ring:ring * replay.ring + replay.totals[ring]].tolist())
                 for ring in (0, 1)]
        weights = trainer.streams[1].perception.predictor.model
    finally:
        trainer.close()
    assert not rings[0] & rings[1]  # an episode is one environment's
    assert trainer.progress.step == 60 and trainer.progress.episode == 4  # 12-frame episodes, 2 at a time
    assert weights is trainer.perception.predictor.model  # one predictor learns from both
    assert all(stream.perception.predictor.updates > 0 for stream in trainer.streams)
    assert torch.equal(torch.tensor(sorted(rings[0] | rings[1])), torch.arange(len(rings[0] | rings[1])))


def test_environment_groups_in_turn_gather_what_stepping_them_together_does(tmp_path: Path) -> None:
    """Two groups stepping in turn (one renders while the learner perceives the other's frames)
    against both stepping together: in stage one (no TD update between the groups) the same
    frames reach the predictor in the same order, so the replay and the episodes are the same,
    and both stop at exactly the run's frames."""
    runs = []
    for groups in (1, 2):
        trainer = Trainer(small_config(environments=2, action_repeat=1, steps=51, stage_one_steps=51,
                                       environment_groups=groups), tmp_path / str(groups))
        try:
            trainer.run()
            replay = trainer.learner.replay
            stored = np.concatenate([np.arange(ring * replay.ring, ring * replay.ring + total)
                                     for ring, total in enumerate(replay.totals)])
            runs.append((trainer.progress.step, trainer.progress.episode_scores, list(replay.totals),
                         replay.actions[stored].numpy(), replay.rewards[stored].numpy(),
                         replay.features[stored].float().numpy()))
        finally:
            trainer.close()
        assert len(trainer._groups()) == groups and not trainer._in_flight
    together, in_turn = runs
    assert together[0] == in_turn[0] == 51
    assert together[1] == in_turn[1] and len(in_turn[1]) == 4  # 12-frame episodes, 2 at a time
    for a, b in zip(together[2:], in_turn[2:], strict=True):
        np.testing.assert_array_equal(a, b)


def test_environment_groups_are_at_least_one_and_no_more_than_the_environments() -> None:
    with pytest.raises(ValueError, match="environment_groups"):
        small_config(environment_groups=0)
    assert small_config(environments=3, environment_groups=8).groups == 3


def test_an_encoder_attending_its_stride_16_stage_hands_both_stages_to_the_learner(tmp_path: Path) -> None:
    """Lite0 attending its stride-16 stage: each frame's observation carries that stage's map
    beside the policy's features (as the encoder gives them), the learner's predictor learns on
    it, and the checkpoint it writes attends the same stage."""
    encoder = EncoderConfig(weights="imagenet", architecture=LITE0, attended=STRIDE_16, backend="onnxruntime")
    reference = FeatureEncoder(encoder)
    wrapped = make_feature_env(FeatureEnvSpec(encoder=encoder, encoder_state=reference.net.state_dict(),
                                              repeat=2, env_options={"max_steps": 5}))
    plain = EaseTrackEnv("room", max_steps=5)
    try:
        observation, _ = wrapped.reset(seed=4)
        plain.reset(seed=4)
        observation, *_ = wrapped.step(2)
        frame = plain.step(2)[0]
        frame = plain.step(2)[0]  # the step's second frame
        assert observation["attended"].shape == (2, 112, 14, 14)
        features, attended = reference.encode_stages(frame)
        np.testing.assert_allclose(observation["attended"][1], attended[0].numpy(), rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(observation["features"][1], features[0].numpy(), rtol=1e-4, atol=1e-4)
    finally:
        wrapped.close()
        plain.close()
    trainer = Trainer(small_config(perception=PerceptionConfig.for_encoder(encoder), steps=24), tmp_path)
    try:
        trainer.run()
    finally:
        trainer.close()
    assert trainer.perception.predictor.updates > 0
    assert trainer.streams[0].result is not None and trainer.streams[0].result.cell_error.shape == (14, 14)
    assert checkpoint.load(tmp_path / "agent.pt").perception.encoder.config.attended == STRIDE_16
