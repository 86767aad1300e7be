"""Reading a distance from the focus point's row: the pinhole geometry, and the twin's camera
built to the height the geometry assumes, with a person's chest where the geometry puts it."""

from __future__ import annotations

import numpy as np
import pytest

from ease_agent.control.steering import ATTENDED_HEIGHT_M, FOCUS_RANGE_M, distance_of, focal_px
from robot_core.description import D435_HEIGHT_M
from sim_twin.world import TwinWorld, WorldConfig

SIZE = 224


def chest_row(distance: float) -> float:
    """The image row of a chest `distance` away, through the level camera."""
    return SIZE / 2 - focal_px(SIZE) * (ATTENDED_HEIGHT_M - D435_HEIGHT_M) / distance


@pytest.mark.parametrize("distance", [1.0, 2.5, 4.0])
def test_the_row_of_a_chest_gives_back_its_distance(distance: float) -> None:
    assert distance_of(chest_row(distance), SIZE, SIZE) == pytest.approx(distance, rel=1e-6)


def test_nearer_is_higher_and_the_range_is_clamped() -> None:
    distances = [distance_of(y, SIZE, SIZE) for y in np.linspace(0, SIZE, 15)]
    assert all(a <= b for a, b in zip(distances, distances[1:], strict=False))
    near, far = FOCUS_RANGE_M
    assert distance_of(chest_row(0.2), SIZE, SIZE) == near
    assert distance_of(SIZE / 2, SIZE, SIZE) == far  # the horizon: only "far"
    assert distance_of(SIZE, SIZE, SIZE) == far


def test_the_twins_camera_is_at_the_height_the_geometry_takes_and_a_chest_where_it_says() -> None:
    world = TwinWorld(WorldConfig(scenario="room", seed=1, target_bearing=0.0, target_actions=("stop",),
                                  patterned_clothes=False))
    try:
        assert world.robot.camera_pose().eye[2] == pytest.approx(D435_HEIGHT_M, abs=0.01)
        truth = world.truth()
        assert truth.box is not None
        top, bottom = truth.box[1], truth.box[3]
        # The person's box spans the chest's row, in its upper half (the chest is above the hips).
        assert top < chest_row(truth.distance) < (top + bottom) / 2, (truth.box, chest_row(truth.distance))
    finally:
        world.close()
