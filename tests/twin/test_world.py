"""The twin's world in-process: real pybullet, deterministic, physical, with honest ground truth."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from robot_core.differential_drive import KOBUKI_WHEELS, DifferentialDrive
from sim_twin import scenarios
from sim_twin.env import EaseTrackEnv
from sim_twin.people import Action, Script
from sim_twin.task.primitives import INDEX
from sim_twin.world import TwinWorld, WorldConfig


@pytest.fixture
def world():
    twin = TwinWorld(WorldConfig(scenario="room", seed=7))
    yield twin
    twin.close()


def test_same_seed_gives_the_same_frames_and_truth() -> None:
    runs = []
    for _ in range(2):
        twin = TwinWorld(WorldConfig(scenario="urban", seed=11))
        frames, truths = [], []
        for _ in range(10):
            twin.step(1 / 30)
            frames.append(twin.render())
            truths.append(twin.truth())
        twin.close()
        runs.append((frames, truths))
    assert all(np.array_equal(a, b) for a, b in zip(runs[0][0], runs[1][0], strict=True))
    assert [t.target for t in runs[0][1]] == [t.target for t in runs[1][1]]
    other = TwinWorld(WorldConfig(scenario="urban", seed=12))
    other.step(1 / 30)
    assert not np.array_equal(other.render(), runs[0][0][0])
    other.close()


def test_the_robot_drives_as_commanded_and_wheel_odometry_follows(world: TwinWorld) -> None:
    odometry = DifferentialDrive(KOBUKI_WHEELS)
    odometry.update(*world.robot.wheel_angles())
    world.robot.set_wheel_speeds(0.2, 0.2)
    for _ in range(100):  # 2 s
        world.step(0.02)
        odometry.update(*world.robot.wheel_angles())
    x, y, yaw = world.robot.pose()
    assert x == pytest.approx(0.4, abs=0.05) and abs(y) < 0.02 and abs(yaw) < 0.03
    assert odometry.x == pytest.approx(x, abs=0.02)
    # Spin in place: the wheels turn opposite ways.
    world.robot.set_wheel_speeds(-0.1, 0.1)
    for _ in range(50):
        world.step(0.02)
    assert world.robot.pose()[2] == pytest.approx(2 * 0.1 / KOBUKI_WHEELS.track, abs=0.15)


def test_driving_into_a_wall_presses_the_bumper(world: TwinWorld) -> None:
    world.robot.set_wheel_speeds(-0.3, 0.3)  # turn to face the free side first
    for _ in range(int(math.pi / (0.6 / KOBUKI_WHEELS.track) / 0.02)):
        world.step(0.02)
    world.robot.set_wheel_speeds(0.3, 0.3)
    pressed = 0
    for _ in range(1000):  # up to 20 s towards the wall 5 m away
        world.step(0.02)
        pressed = world.bumper()
        if pressed:
            break
    assert pressed & 0x02 or pressed & 0x01 or pressed & 0x04
    assert world.cliff() == 0  # the floor is everywhere in this room


def test_ground_truth_boundaries_are_the_actors_script() -> None:
    script = Script([Action("stop", 0.5), Action("wave", 0.7), Action("walk", 0.6, 0.5), Action("sit", 1.0)])
    assert script.boundaries() == pytest.approx([0.5, 1.2, 1.8])
    twin = TwinWorld(WorldConfig(seed=3))
    twin.target.script = script
    changes, last = [], None
    for _ in range(80):
        twin.step(1 / 30)
        name = twin.truth().action.action.name
        if name != last:
            changes.append((round(twin.time, 3), name))
            last = name
    twin.close()
    assert [name for _, name in changes] == ["stop", "wave", "walk", "sit"]
    for (time_seen, _), boundary in zip(changes[1:], script.boundaries(), strict=True):
        assert boundary <= time_seen < boundary + 1 / 30 + 1e-6


def test_the_person_is_in_the_image_where_the_truth_says() -> None:
    twin = TwinWorld(WorldConfig(scenario="room", seed=5, random_textures=False))
    twin.step(1 / 30)
    truth = twin.truth()
    with_person = twin.render().astype(int)
    twin.client.resetBasePositionAndOrientation(twin.target.id, (0, 0, -10), (0, 0, 0, 1))
    without = twin.render().astype(int)
    twin.close()
    assert truth.in_view and truth.box is not None
    changed = np.abs(with_person - without).sum(axis=2) > 30
    x0, y0, x1, y1 = (int(v) for v in truth.box)
    inside = changed[y0:y1 + 1, x0:x1 + 1].sum()
    assert changed.sum() > 200 and inside / changed.sum() > 0.95
    motion = scenarios.get("room").target  # the start the scenario draws from
    assert abs(truth.bearing) <= math.radians(motion.start_bearing_deg + 2)
    assert motion.start_distance[0] - 0.15 <= truth.distance <= motion.start_distance[1] + 0.15


def test_tracking_reward_is_advat(world: TwinWorld) -> None:
    truth = world.truth()
    expected = max(1 - abs(truth.bearing) / math.radians(45) - abs(truth.distance - 2.5) / 2.5, -1)
    assert truth.tracking_reward == pytest.approx(expected) and truth.in_view


@pytest.mark.parametrize("name", scenarios.BUILT_IN)
def test_every_scenario_builds_with_its_clutter_and_people(name: str) -> None:
    twin = TwinWorld(WorldConfig(scenario=name, seed=1))
    assert len(twin.distractors) == scenarios.get(name).distractors
    bodies = twin.client.getNumBodies()
    twin.close()
    assert bodies >= 7 + (0 if name == "room" else 5)


def test_a_new_scenario_is_data_not_engine_code() -> None:
    name = "test_corridor"
    if name not in scenarios.SCENARIOS:
        scenarios.register(scenarios.Scenario(name, "a long corridor", room=(14.0, 4.0),
                                              clutter=(scenarios.Furniture("box", 2),), distractors=1))
    twin = TwinWorld(WorldConfig(scenario=name, seed=2))
    assert len(twin.distractors) == 1 and twin.bounds[1] == pytest.approx(6.5)
    twin.close()
    with pytest.raises(KeyError, match="known: city"):
        scenarios.get("nowhere")


@pytest.mark.parametrize("env_id", ["EaseTrack-Room-v0", "EaseTrack-City-v0", "EaseTrack-Urban-v0",
                                    "EaseTrack-Office-v0"])
def test_gymnasium_environments_pass_the_checker(env_id: str) -> None:
    env = gym.make(f"sim_twin.registration:{env_id}", width=64, height=64)
    check_env(env.unwrapped, skip_render_check=False)
    observation, info = env.reset(seed=1)
    assert observation.shape == (64, 64, 3) and {"bearing", "box", "action"} <= set(info)
    env.close()


def test_an_episode_ends_when_the_target_is_lost() -> None:
    env = gym.make("sim_twin.registration:EaseTrack-Room-v0", width=32, height=32)
    env.reset(seed=4)
    steps, terminated = 0, False
    while not terminated and steps < 500:
        _, reward, terminated, truncated, _ = env.step(3)  # turn left forever: the target leaves
        steps += 1
    env.close()
    assert terminated and steps < 400


def test_an_episode_can_be_the_world_ease_twin_builds_for_a_seed() -> None:
    """`reset(options={"world_seed": S})` is `ease twin --seed S`'s world (WorldConfig(seed=S));
    without it the episode's seed draws another."""
    from sim_twin.env import EaseTrackEnv

    env = EaseTrackEnv("room", width=32, height=32, observe=False)
    twin = TwinWorld(WorldConfig(scenario="room", seed=7, width=32, height=32))
    try:
        _, named = env.reset(seed=123, options={"world_seed": 7})
        _, drawn = env.reset(seed=7)
        assert named["target"] == twin.truth().target
        assert drawn["target"] != twin.truth().target
    finally:
        env.close()
        twin.close()


@pytest.mark.parametrize("name", ["city", "office"])
def test_crowded_scenarios_build_for_any_seed(name: str) -> None:
    left_out = []
    for seed in range(25):
        twin = TwinWorld(WorldConfig(scenario=name, seed=seed, width=32, height=32))
        left_out.append(twin.clutter_left_out)
        twin.close()
    assert max(left_out) <= 1  # at worst one piece does not fit, and the world still builds


def test_the_depth_render_is_the_same_picture_and_reads_the_persons_distance() -> None:
    twin = TwinWorld(WorldConfig(scenario="room", seed=5, random_textures=False))
    try:
        twin.step(1 / 30)
        image, depth = twin.render_with_depth()
        truth = twin.truth()
        _, mask = twin.render_labelled()
        assert np.array_equal(image, twin.render())  # the same picture the camera gives
        assert depth.dtype == np.float32 and depth.shape == image.shape[:2]
        # Along the optical axis, to the person's front: their centre's distance, less up to a
        # body's half depth, times the cosine of their bearing.
        person = float(np.median(depth[mask]))
        expected = truth.distance * math.cos(truth.bearing)
        assert expected - 0.35 < person < expected + 0.05
        assert float(np.median(depth[~mask])) > person  # the room behind them is further
        twin.client.resetBasePositionAndOrientation(twin.target.id, (0, 0, -10), (0, 0, 0, 1))
        assert float(np.median(twin.render_with_depth()[1][mask])) > person + 0.5  # gone: what was behind
    finally:
        twin.close()


def test_an_environment_with_depth_gives_each_steps_depth_in_its_info() -> None:
    env = EaseTrackEnv("room", depth=True, max_steps=3)
    plain = EaseTrackEnv("room", max_steps=3)
    try:
        frame, info = env.reset(seed=1)
        assert info["depth"].shape == frame.shape[:2]
        first = info["depth"]
        frame, _, _, _, info = env.step(INDEX["turn_left"])
        assert info["depth"].shape == frame.shape[:2] and not np.array_equal(info["depth"], first)
        same, plain_info = plain.reset(seed=1)
        assert "depth" not in plain_info and np.array_equal(same, env.reset(seed=1)[0])
    finally:
        env.close()
        plain.close()


def test_the_target_can_be_placed_turned_and_limited_to_some_actions() -> None:
    world = TwinWorld(WorldConfig(scenario="room", seed=2, target_bearing=math.radians(25),
                                  target_heading=math.pi / 2, target_actions=("walk",)))
    try:
        truth = world.truth()
        assert math.degrees(truth.bearing) == pytest.approx(25, abs=3)
        assert truth.distance == pytest.approx(2.5, abs=0.3)
        assert {span.action.name for span in world.target.script.spans} <= {"walk", "turn_left", "turn_right"}
        start_y = truth.target[1]
        world.step(2.0)
        assert world.truth().target[1] > start_y + 0.3  # it walked off to the robot's left
    finally:
        world.close()
    spread = (math.radians(-30), math.radians(30))
    ranged = [TwinWorld(WorldConfig(seed=s, target_bearing=spread)) for s in (0, 1)]
    try:
        bearings = [math.degrees(w.truth().bearing) for w in ranged]
        assert all(-33 < b < 33 for b in bearings) and abs(bearings[0] - bearings[1]) > 1
    finally:
        for w in ranged:
            w.close()


def test_a_tuple_of_headings_picks_one_per_episode() -> None:
    headings = (math.pi / 2, -math.pi / 2)
    picked = set()
    for seed in range(8):
        world = TwinWorld(WorldConfig(seed=seed, target_bearing=0.0, target_heading=headings,
                                      target_actions=("walk",)))
        try:
            picked.add(round(world.target.yaw, 2))
        finally:
            world.close()
    assert picked == {round(h, 2) for h in headings}


def test_the_labelled_render_masks_the_people_and_only_them() -> None:
    twin = TwinWorld(WorldConfig(scenario="room", seed=5, random_textures=False))
    twin.step(1 / 30)
    image, mask = twin.render_labelled()
    truth = twin.truth()
    assert np.array_equal(image, twin.render())  # the same picture the camera gives
    assert truth.box is not None and mask.dtype == bool and mask.shape == image.shape[:2]
    x0, y0, x1, y1 = (int(v) for v in truth.box)
    assert mask.sum() > 200 and mask[y0:y1 + 1, x0:x1 + 1].sum() == mask.sum()
    twin.client.resetBasePositionAndOrientation(twin.target.id, (0, 0, -10), (0, 0, 0, 1))
    assert not twin.render_labelled()[1].any()  # the room alone: nobody
    twin.close()


def _script(world: TwinWorld) -> list[tuple[str, float]]:
    script = [(span.action.name, round(span.action.duration, 9)) for span in world.target.script.spans]
    world.close()
    return script


def test_the_targets_script_is_its_own_whatever_the_clutter_and_each_scenario_has_its_own() -> None:
    """The person used to be drawn from the clutter's generator, so all four scenarios replayed
    the same three scripts, and a different clutter level changed the person."""
    plain = _script(TwinWorld(WorldConfig(scenario="urban", seed=3)))
    bare = TwinWorld(WorldConfig(scenario="urban", seed=3, clutter_scale=0.0, distractors=0))
    assert _script(bare) == plain
    assert _script(TwinWorld(WorldConfig(scenario="urban", seed=4))) != plain
    scripts = {name: _script(TwinWorld(WorldConfig(scenario=name, seed=3)))
               for name in ("room", "city", "office")}
    assert len({str(s) for s in [*scripts.values(), plain]}) == 4


def test_the_target_starts_anywhere_within_the_start_bearing_and_keeps_moving() -> None:
    motion = scenarios.get("room").target
    bearings, moving = [], []
    for seed in range(12):
        world = TwinWorld(WorldConfig(scenario="room", seed=seed, width=64, height=64))
        bearings.append(math.degrees(world.truth().bearing))
        spans = world.target.script.spans
        moves = sum(s.action.duration for s in spans if s.action.name in ("walk", "turn_left", "turn_right"))
        moving.append(moves / world.target.script.duration)
        world.close()
    assert all(abs(b) <= motion.start_bearing_deg + 2 for b in bearings)
    assert max(bearings) > 10 and min(bearings) < -10  # both sides, not straight ahead
    assert min(moving) > 0.75 and np.mean(moving) > 0.85  # it walks or turns most of the time
