"""The tracked spot's colour model (`control/appearance.py`): it learns only from the cells the
track accepted, weighs a cell of those colours above the view's own and a cell of another colour
below, leaves the error map alone while it warms up, and in the twin picks the target out of
the view from a few seconds of the target's cells."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ease_agent.control.appearance import AppearanceConfig, AppearanceModel
from ease_agent.control.controller import ControllerConfig
from ease_agent.perception.error_map import attention
from sim_twin.world import TwinWorld, WorldConfig

CELL = 32  # px: a 224-px image on the 7 x 7 grid


def a_view(target_at: tuple[int, int], other_at: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A 224 x 224 RGB view of grey-blue noise, a red shirt filling one cell and a green one
    another."""
    image = np.clip(rng.normal((110, 120, 140), 25, size=(224, 224, 3)), 0, 255).astype(np.uint8)
    for (row, col), colour in ((target_at, (200, 30, 30)), (other_at, (30, 180, 40))):
        image[row * CELL + 4:(row + 1) * CELL - 4, col * CELL + 8:(col + 1) * CELL - 8] = colour
    return image


def test_the_tracked_colours_weigh_more_than_the_view_and_another_shirt_less() -> None:
    rng = np.random.default_rng(0)
    model = AppearanceModel(7, 7, AppearanceConfig(warmup=10))
    for frame in range(10):
        # The target walks along row 3; the other person along row 5.
        model.see(a_view((3, frame % 7), (5, (frame + 3) % 7), rng))
        assert model.weights() is None  # still warming up: the error map is taken as it is
        model.learn((3, frame % 7))
    model.see(a_view((2, 1), (4, 5), rng))
    weights = model.weights()
    assert weights is not None and weights.shape == (7, 7)
    background = float(weights[0, 6])
    assert float(weights[2, 1]) > 2.0 > 1.0 > background
    assert float(weights[4, 5]) < 1.0
    # Where the error map has the other person erring more, the weighed focus is on the target.
    error = torch.full((7, 7), 0.2)
    error[2, 1], error[4, 5] = 3.0, 5.0
    assert attention(error, 224, 224).cell == (4, 5)
    assert attention(error * weights, 224, 224).cell == (2, 1)


def test_with_a_floor_a_focus_on_another_shirt_is_refused_as_a_measurement() -> None:
    """`measurement_floor` 1: the other person's cell (and the background's) is not taken, the
    target's is; nothing is refused while warming up, nor while the track is lost when the floor
    holds only for a kept track."""
    rng = np.random.default_rng(2)
    floor = AppearanceModel(7, 7, AppearanceConfig(warmup=10, measurement_floor=1.0))
    kept_only = AppearanceModel(7, 7, AppearanceConfig(warmup=10, measurement_floor=1.0,
                                                       floor_while_lost=False))
    plain = AppearanceModel(7, 7, AppearanceConfig(warmup=10))
    for frame in range(10):
        view = a_view((3, frame % 7), (5, (frame + 3) % 7), rng)
        for model in (floor, kept_only, plain):
            model.see(view)
            assert not model.refuses((5, (frame + 3) % 7))  # warming up: every focus is taken
            model.learn((3, frame % 7))
    view = a_view((2, 1), (4, 5), rng)
    for model in (floor, kept_only, plain):
        model.see(view)
    assert floor.refuses((4, 5)) and floor.refuses((0, 6)) and not floor.refuses((2, 1))
    assert floor.refuses((4, 5), track_lost=True)
    assert kept_only.refuses((4, 5)) and not kept_only.refuses((4, 5), track_lost=True)
    assert not plain.refuses((4, 5))  # no floor: every focus is a measurement, as before


def test_an_anchored_model_keeps_the_warm_up_colours_when_the_track_drifts_to_another_person() -> None:
    """Warmed up on the red shirt, then the track takes the green one for 60 frames (it drifted):
    the running average alone now weighs green above red; with half the warm-up's colours kept
    (`anchor` 0.5) red still weighs above the view's own colours."""
    rng = np.random.default_rng(3)
    drifting = AppearanceModel(7, 7, AppearanceConfig(warmup=10, anchor=0.0))
    anchored = AppearanceModel(7, 7, AppearanceConfig(warmup=10, anchor=0.5))
    for frame in range(70):
        target, other = (3, frame % 7), (5, (frame + 3) % 7)
        view = a_view(target, other, rng)
        for model in (drifting, anchored):
            model.see(view)
            model.learn(target if frame < 10 else other)
    view = a_view((2, 1), (4, 5), rng)
    for model in (drifting, anchored):
        model.see(view)
    drifted, kept = drifting.weights(), anchored.weights()
    assert drifted is not None and kept is not None
    assert float(drifted[4, 5]) > float(drifted[2, 1])
    assert float(kept[2, 1]) > 1.0
    assert float(kept[2, 1]) > 1.5 * float(drifted[2, 1])
    anchored.reset()
    assert anchored.anchored is None


def test_it_learns_nothing_before_it_has_seen_a_frame_and_forgets_on_reset() -> None:
    model = AppearanceModel(7, 7, AppearanceConfig(warmup=1))
    model.learn((0, 0))
    assert model.learnt == 0 and model.weights() is None
    model.see(a_view((1, 1), (5, 5), np.random.default_rng(1)))
    model.learn((1, 1))
    assert model.learnt == 1 and model.weights() is not None
    model.reset()
    assert model.learnt == 0 and model.target is None and model.weights() is None


@pytest.mark.parametrize(("options", "message"), [
    ({"hue_bins": 0}, "at least one bin"),
    ({"learning_rate": 0.0}, "learning_rate is a weight"),
    ({"clip": 0.5}, "clip bounds the weight"),
    ({"measurement_floor": 5.0}, "measurement_floor is a weight"),
    ({"anchor": 1.5}, "anchor is a weight"),
])
def test_bad_appearance_options_are_refused(options: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        AppearanceConfig(**options)  # type: ignore[arg-type]


def test_an_evaluation_record_names_the_appearance_model() -> None:
    """Episodes run with the colour model are not mistaken for the default's in the store."""
    weighed = ControllerConfig(steer="focus")
    plain = ControllerConfig(steer="focus", appearance=None)
    assert weighed.appearance == AppearanceConfig()  # the default
    assert weighed.focus_measurement == f"{plain.focus_measurement}/appearance/anchor0.5"
    running = ControllerConfig(steer="focus", appearance=AppearanceConfig(anchor=0.0))
    assert running.focus_measurement == f"{plain.focus_measurement}/appearance"  # as first recorded
    floored = ControllerConfig(steer="focus", appearance=AppearanceConfig(measurement_floor=1.0))
    assert floored.focus_measurement == f"{plain.focus_measurement}/appearance/anchor0.5/floor1"
    kept = AppearanceConfig(anchor=0.0, measurement_floor=1.0, floor_while_lost=False)
    assert ControllerConfig(appearance=kept).focus_measurement.endswith("/appearance/floor1kept")
    anchored = ControllerConfig(appearance=AppearanceConfig(anchor=0.25))
    assert anchored.focus_measurement.endswith("/appearance/anchor0.25")


def test_in_the_twin_the_model_learnt_on_the_target_picks_it_out_of_the_street() -> None:
    """Urban, distractors in their own clothes walking about: learnt from the cell at the target's
    centre (the truth chooses the cells only here, in the test, standing in for an
    accepted track), the target's cell then weighs more than the cells of other people and more
    than the view's median cell."""
    world = TwinWorld(WorldConfig(scenario="urban", seed=1000))
    model = AppearanceModel(7, 7, AppearanceConfig(warmup=1))
    target, others, median = [], [], []
    try:
        for frame in range(240):
            world.step(1 / 30)
            image, people = world.render_labelled()
            box = world.truth().box
            model.see(image)
            if box is None:
                continue
            x0, y0, x1, y1 = box
            cell = (min(6, int((y0 + y1) / 2 / CELL)), min(6, int((x0 + x1) / 2 / CELL)))
            weights = model.weights()
            if weights is not None and frame >= 60:
                target.append(float(weights[cell]))
                median.append(float(weights.median()))
                theirs = people.copy()
                theirs[int(y0):int(y1) + 1, int(x0):int(x1) + 1] = False  # the target's own pixels
                rows, cols = np.nonzero(theirs)
                others += [float(weights[c]) for c in set(zip(rows // CELL, cols // CELL, strict=True))
                           if c != cell]
            model.learn(cell)
    finally:
        world.close()
    assert len(target) > 30 and others, "the target and another person should both be in view"
    assert np.median(target) > 2 * np.median(others)
    assert np.median(target) > 2 * np.median(median)
