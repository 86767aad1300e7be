"""The target's distance from the camera's depth (`control/target_depth.py`): each cell of the
error map's grid reads its nearer surface along the floor; the memory of the target's distance
learns from the track's measurements, refuses a focus much nearer or farther, widens while it is
not refreshed and is forgotten after a while; a passer-by nearer than a standing target, erring
more, drags a track fed the view's strongest cell but not one whose foci are judged by depth;
and in the twin the controller with the option reads the person's distance from the rendered
depth and the evaluation episodes carry no depth in their traces."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ease_agent import checkpoint
from ease_agent.control.controller import ControllerConfig, EaseController, focus_within
from ease_agent.control.steering import focal_px
from ease_agent.control.target_depth import (
    DepthConfig,
    TargetDepth,
    cell_distances,
    depth_surfaces,
    floor_depth,
    object_depths,
)
from ease_agent.control.target_filter import TargetFilter
from ease_agent.evaluation.episodes import ControllerPolicy, run_episodes
from ease_agent.evaluation.policies import checkpoint_of
from ease_agent.perception.error_map import DEFAULT_TAU, attention
from robot_core.description import D435_HEIGHT_M

SIZE, CELLS = 224, 14
CELL = SIZE // CELLS


def depth_with(cells: dict[tuple[int, int], float], wall: float = 5.0, share: float = 1.0) -> np.ndarray:
    """A depth image of a wall at `wall` m with `share` of each of `cells` (its left columns)
    at the given distance."""
    depth = np.full((SIZE, SIZE), wall, np.float32)
    for (row, col), value in cells.items():
        width = max(1, round(CELL * share))
        depth[row * CELL:(row + 1) * CELL, col * CELL:col * CELL + width] = value
    return depth


def test_a_cell_reads_its_nearer_surface_along_the_floor() -> None:
    flat, _ = cell_distances(np.full((SIZE, SIZE), 3.0, np.float32), CELLS, CELLS)
    # A plane 3 m ahead is further along the floor towards the image's sides.
    edge = (0.5 * CELL - SIZE / 2) / focal_px(SIZE)
    assert flat[7, 0] == pytest.approx(3.0 * math.sqrt(1 + edge**2), rel=1e-4)
    assert flat[7, 6] == pytest.approx(3.0, rel=0.01) and flat[7, 0] > flat[7, 6]
    # An arm over a third of a cell in front of the wall: the cell reads the arm, not the wall.
    arm, _ = cell_distances(depth_with({(6, 7): 2.0}, share=1 / 3), CELLS, CELLS)
    assert arm[6, 7] == pytest.approx(2.0, rel=0.01) and arm[6, 8] > 4.9
    # No reading (the D435 gives 0) is no distance; a cell without any reads inf.
    holes = depth_with({(3, 3): 0.0})
    holes[3 * CELL:3 * CELL + 4, 4 * CELL:5 * CELL] = 0.0
    read, share = cell_distances(holes, CELLS, CELLS)
    wall, _ = cell_distances(depth_with({}), CELLS, CELLS)
    assert share[3, 3] == 0.0 and share[3, 4] == pytest.approx(0.75)
    assert math.isinf(read[3, 3]) and read[3, 4] == pytest.approx(wall[3, 4])  # holes in part: the rest
    # A camera of another size still gives the grid.
    assert cell_distances(np.full((240, 320), 2.0, np.float32), 7, 7)[0].shape == (7, 7)
    with pytest.raises(ValueError):
        cell_distances(np.zeros((SIZE, SIZE, 3), np.float32), CELLS, CELLS)


def test_the_floor_and_the_empty_view_are_no_person() -> None:
    """A room: nothing above the walls, a wall 5 m away, the floor below the horizon as the level
    camera at the D435's height sees it, and a person 2.5 m away standing on it."""
    rows = np.arange(SIZE)[:, None]
    depth = np.broadcast_to(np.minimum(floor_depth(SIZE, SIZE), 5.0)[:, None], (SIZE, SIZE)).copy()
    depth[:40] = 30.0  # above the wall: nothing, at the renderer's far plane
    feet = int(SIZE / 2 + D435_HEIGHT_M * focal_px(SIZE) / 2.5)  # the row where the floor is 2.5 m away
    person = (rows >= 48) & (rows < feet) & (np.arange(SIZE)[None, :] // CELL == 6)
    depth[person] = 2.5
    distances, share = cell_distances(depth, CELLS, CELLS)
    assert share[1, 3] == 0.0 and share[12, 3] == 0.0  # nothing, and the floor
    assert share[5, 3] == 1.0 and distances[5, 3] > 4.9  # the wall
    on_floor = feet // CELL - 1  # the person's lowest cell, on the floor between the legs' rows
    assert distances[on_floor, 6] == pytest.approx(2.5, rel=0.02) and share[on_floor, 6] == 1.0
    assert math.isinf(distances[on_floor + 2, 6])  # below the feet: the floor alone
    assert np.isinf(object_depths(depth)[feet + 2:]).all()


def test_the_memory_refuses_another_distance_widens_and_is_forgotten() -> None:
    memory = TargetDepth(DepthConfig(mode="refuse", tolerance_m=0.6, speed_mps=1.5, forget_after_s=1.0,
                                     confirm_after=1), dt=0.1)
    memory.see(depth_with({(7, 5): 2.5, (7, 9): 1.2}), CELLS, CELLS)
    assert not memory.refuses((7, 9))  # nothing remembered yet: nothing refused
    memory.frame_ended((7, 5))
    assert memory.distance == pytest.approx(2.5, rel=0.02)  # along the floor: a little more off the axis
    assert memory.refuses((7, 9)) and memory.refuses((0, 0))  # the passer-by, and the wall
    assert not memory.refuses((7, 5)) and memory.refused == 2
    memory.frame_ended(None)  # 0.1 s unmeasured: 0.15 m wider
    assert memory.tolerance == pytest.approx(0.75)
    for _ in range(8):
        memory.frame_ended(None)
    assert memory.distance is not None and not memory.refuses((7, 9))  # 1.95 m of slack now
    memory.frame_ended(None)  # a second without a measurement: forgotten
    assert memory.distance is None and memory.at_target() is None
    memory.see(None, CELLS, CELLS)  # a frame without depth judges nothing
    memory.frame_ended((7, 5))
    assert memory.distance is None and not memory.refuses((7, 9))
    with pytest.raises(ValueError):
        DepthConfig(mode="closest")  # type: ignore[arg-type]


def test_the_memory_judges_only_once_it_has_taken_enough_measurements() -> None:
    """A track's first focus is often on a wall: until `confirm_after` measurements the
    remembered distance refuses nothing."""
    memory = TargetDepth(DepthConfig(mode="refuse", confirm_after=3))
    memory.see(depth_with({(7, 5): 2.5}), CELLS, CELLS)
    for taken in range(3):
        assert not memory.refuses((7, 9)), taken  # the wall, 5 m
        memory.frame_ended((7, 5))
    assert memory.refuses((7, 9))


def test_the_default_mode_learns_the_distance_and_refuses_nothing() -> None:
    """Mode "steer" (the shipped focus steering's): the remembered distance steers the PID, but
    no focus is judged by it, however far from it."""
    memory = TargetDepth(DepthConfig(confirm_after=1))
    memory.see(depth_with({(7, 5): 2.5, (7, 9): 1.2}), CELLS, CELLS)
    for _ in range(3):
        memory.frame_ended((7, 5))
    assert memory.distance == pytest.approx(2.5, rel=0.02)
    assert memory.at_target() is not None and not memory.at_target()[7, 9]  # it could tell, ...
    assert not memory.refuses((7, 9)) and not memory.refuses((0, 0)) and memory.refused == 0  # ... not


def test_a_memory_that_learns_only_near_keeps_the_distance_through_a_focus_on_the_wall() -> None:
    """`learn_only_near`: once confirmed, a measurement on the wall behind (5 m) neither moves
    the remembered 2.5 m nor is refused as a focus; the memory ages instead, and learns again from
    one at the target's distance. Without the option the wall's reading pulls the memory to it."""
    remembered = {}
    for near in (False, True):
        memory = TargetDepth(DepthConfig(confirm_after=2, learn_only_near=near), dt=0.1)
        memory.see(depth_with({(7, 5): 2.5}), CELLS, CELLS)
        for _ in range(3):
            memory.frame_ended((7, 5))
        for _ in range(3):
            assert not memory.refuses((3, 9))  # mode "steer": the focus is taken
            memory.frame_ended((3, 9))  # the wall, 5 m
        remembered[near] = memory.distance
        if near:
            assert memory.unmeasured == 3 and memory.tolerance == pytest.approx(0.6 + 1.5 * 0.3)
            memory.frame_ended((7, 5))
            assert memory.unmeasured == 0
    assert remembered[True] == pytest.approx(2.5, rel=0.02)
    assert remembered[False] > 3.5


def scene_with_a_box_beside_the_person() -> np.ndarray:
    """A wall 5 m away; a person 2.5 m away in columns 4-5, rows 3-8; a box at the same 2.5 m in
    columns 9-10, rows 6-8, apart from the person by the wall's cells between; a passer-by at
    1.2 m in column 6, rows 4-8, against the person's right side. (Rows above the one where the
    floor is 2.5 m away: there `object_depths` takes what is at the floor's depth for floor.)"""
    depth = np.full((SIZE, SIZE), 5.0, np.float32)
    depth[3 * CELL:9 * CELL, 4 * CELL:6 * CELL] = 2.5
    depth[6 * CELL:9 * CELL, 9 * CELL:11 * CELL] = 2.5
    depth[4 * CELL:9 * CELL, 6 * CELL:7 * CELL] = 1.2
    return depth


def test_depth_surfaces_part_what_a_step_in_depth_parts() -> None:
    depth = scene_with_a_box_beside_the_person()
    count, labels = depth_surfaces(object_depths(depth), step_m=0.15)
    person, box, passer, wall = (labels[7 * CELL, 4 * CELL + 8], labels[8 * CELL, 9 * CELL + 8],
                                 labels[7 * CELL, 6 * CELL + 8], labels[CELL, CELL])
    # Four surfaces (the wall itself in parts: the floor's row at 5 m, taken out, crosses it).
    assert len({person, box, passer, wall, 0}) == 5 and count > max(person, box, passer, wall)
    # The outlines are the steps: the person's right edge against the passer-by, and the box's.
    assert labels[7 * CELL, 6 * CELL - 1] == 0 and labels[7 * CELL, 6 * CELL] == 0
    assert labels[8 * CELL, 9 * CELL] == 0
    # Four-connected: the person's pixels are one surface from head to feet.
    assert (labels[3 * CELL + 1:9 * CELL - 1, 4 * CELL + 1:6 * CELL - 1] == person).all()
    # A gentle slope (1 cm a pixel, a wall seen at an angle) stays one surface.
    # (Above the horizon, where no floor is taken out; below it nothing, the far plane.)
    slope = np.broadcast_to(np.linspace(2.0, 4.24, SIZE, dtype=np.float32)[None, :], (SIZE, SIZE)).copy()
    slope[SIZE // 2:] = 30.0
    assert depth_surfaces(object_depths(slope), step_m=0.15)[0] == 2


def test_a_connected_memory_takes_only_the_surface_the_track_is_on() -> None:
    """`connected`: once confirmed, the cells at the target's distance are the person's surface
    (and one cell about it), not the box standing as far off beside them; the memory learns the
    surface's distance; a box erring more does not take the focus; without a track, or with the
    track's surface hidden, every cell at the distance is the target's, as without the option."""
    depth = scene_with_a_box_beside_the_person()
    person_point = (4 * CELL + 4.0, 7 * CELL + 8.0)  # the track on the person's left column
    by_distance = TargetDepth(DepthConfig(mode="prefer", confirm_after=1))
    memory = TargetDepth(DepthConfig(mode="prefer", connected=True, confirm_after=1))
    for taken in (by_distance, memory):
        taken.see(depth, CELLS, CELLS, track=person_point)
        assert taken.surface is None  # not yet judging: nothing looked for
        taken.frame_ended((7, 4))
        taken.see(depth, CELLS, CELLS, track=person_point)
    assert by_distance.at_target()[8, 10] and by_distance.surface is None  # the box counts, ...
    at = memory.at_target()
    assert at is not None and not at[8, 10] and not at[0, 12]  # ... not on the person's surface
    assert at[3:9, 4:6].all() and at[7, 3] and not at[7, 1]  # the person and a cell about them
    assert memory.surface_distance == pytest.approx(2.5 * math.sqrt(1 + ((person_point[0] - SIZE / 2)
                                                                        / focal_px(SIZE)) ** 2), rel=1e-3)
    error = torch.full((CELLS, CELLS), 0.2)
    error[8, 10], error[7, 4] = 3.0, 1.0  # the box errs more than the person
    assert focus_within(error, by_distance.at_target(), SIZE, SIZE, DEFAULT_TAU).cell == (8, 10)
    assert focus_within(error, at, SIZE, SIZE, DEFAULT_TAU).cell == (7, 4)
    before = memory.distance
    memory.frame_ended((7, 4))  # learnt from the surface's reading, not the cells' nearest
    assert memory.distance == pytest.approx(0.7 * before + 0.3 * memory.surface_distance, rel=1e-6)
    # The passer-by covers the track's point: no surface at the target's distance is near it.
    memory.see(depth, CELLS, CELLS, track=(6 * CELL + 8.0, 7 * CELL + 8.0))
    hidden = depth.copy()
    hidden[3 * CELL:9 * CELL, 3 * CELL:8 * CELL] = 1.2
    memory.see(hidden, CELLS, CELLS, track=person_point)
    assert memory.surface is None and memory.at_target()[8, 10]  # every cell at the distance
    memory.see(depth, CELLS, CELLS, track=None)
    assert memory.surface is None and memory.at_target()[8, 10]
    with pytest.raises(ValueError):
        DepthConfig(surface_step_m=0.0)


def test_the_tracks_surface_is_judged_within_its_own_tolerance() -> None:
    """`surface_tolerance_m`: a surface 0.45 m beyond the remembered distance (a wall behind the
    person) is the track's within the cells' 0.6 m, not within 0.3 m; then every cell at the
    distance is, as when no surface is near."""
    depth = scene_with_a_box_beside_the_person()
    farther = depth.copy()
    farther[3 * CELL:9 * CELL, 4 * CELL:6 * CELL] = 2.95
    found = {}
    for tolerance in (None, 0.3):
        memory = TargetDepth(DepthConfig(mode="prefer", connected=True, confirm_after=1,
                                         surface_tolerance_m=tolerance))
        memory.see(depth, CELLS, CELLS, track=(72.0, 120.0))
        memory.frame_ended((7, 4))
        memory.see(farther, CELLS, CELLS, track=(72.0, 120.0))
        found[tolerance] = memory.surface is not None
        if tolerance is not None:
            assert memory.surface_tolerance == pytest.approx(0.3)
            assert memory.at_target()[8, 10]  # no surface: the cells at the distance, the box's too
    assert found == {None: True, 0.3: False}
    assert DepthConfig(mode="prefer", connected=True, surface_tolerance_m=0.3).identity == \
        "depth/prefer/0.6/connected=1/surface_tolerance_m=0.3"
    with pytest.raises(ValueError):
        DepthConfig(surface_tolerance_m=0.0)


def test_a_nearer_passer_by_drags_a_plain_track_but_not_one_judged_by_depth() -> None:
    """A target standing 2.5 m away in column 5, tracked for 10 frames; then a passer-by at
    1.2 m, erring more, walks in from the right along the same row, a cell every 3 frames, to
    the image's left edge. The plain track, fed the view's strongest cell, ends with the
    passer-by; the depth-judged one, fed the strongest cell at the target's distance
    (`DepthConfig.mode` "prefer", as the controller takes it), on the target, who was hidden
    for a while."""
    ends = {}
    for judged in (False, True):
        track, memory = TargetFilter(SIZE, SIZE), TargetDepth(DepthConfig(mode="prefer"))
        for frame in range(-10, 42):
            passer = 13 - frame // 3 if frame >= 0 else None
            error = torch.full((CELLS, CELLS), 0.2)
            cells = {(7, 5): 2.5}
            if passer is not None:
                error[7, passer] = 2.0
                cells[(7, passer)] = 1.2
            if passer is None or abs(passer - 5) > 1:  # hidden while the passer-by is within a cell
                error[7, 5] = 1.2
            memory.see(depth_with(cells), CELLS, CELLS)
            at = memory.at_target() if judged else None
            focus = (focus_within(error, at, SIZE, SIZE, DEFAULT_TAU) if at is not None else None) \
                or attention(error, SIZE, SIZE)
            if judged and memory.refuses(focus.cell):
                focus = None
            track.update(focus.point if focus else None, focus.alpha if focus else None)
            memory.frame_ended(focus.cell if focus is not None and track.measured else None)
        ends[judged] = track.point[0] / CELL
    assert abs(ends[True] - 5.5) < 1.0  # on the target
    assert ends[False] < 2.0  # dragged off to the left with the passer-by


def test_the_option_is_named_in_the_records_identity() -> None:
    assert "depth" not in ControllerConfig().focus_measurement
    assert ControllerConfig(depth=DepthConfig()).focus_measurement.endswith("/depth/steer")
    assert ControllerConfig(depth=DepthConfig(mode="refuse")).focus_measurement.endswith("/depth/refuse/0.6")
    assert ControllerConfig(depth=DepthConfig(mode="prefer", steer=False)).focus_measurement.endswith(
        "/depth/prefer/0.6/nosteer")
    # Any other field off its default is named too: records differing in it are not the same.
    assert DepthConfig(percentile=10.0, reach_cells=0).identity == "depth/steer/percentile=10/reach_cells=0"
    assert DepthConfig(learn_only_near=True).identity == "depth/steer/0.6/learn_only_near=1"
    assert DepthConfig(mode="prefer", connected=True).identity == "depth/prefer/0.6/connected=1"
    # The focus steering as shipped has the depth (in its default mode); the learned policy not.
    shipped = ControllerConfig.focus_steering()
    assert shipped.steer == "focus" and shipped.depth == DepthConfig()
    assert ControllerConfig.focus_steering(depth=None).depth is None


def test_in_the_twin_the_controller_reads_the_persons_distance_from_the_depth() -> None:
    model = checkpoint.load(checkpoint_of("ease_focus_pid"), threads=1, backend="onnxruntime")
    # Mode "refuse": in this scene the shipped mode "steer" reads the person's 2.4 m until the last
    # frames, when its track takes a focus on the wall behind at 3.6 m and learns that (a weakness
    # of mode "steer", docs/control.md); the refusing memory keeps the person's distance.
    controller = EaseController(model, ControllerConfig(steer="focus", depth=DepthConfig(mode="refuse")))
    policy = ControllerPolicy("depth", controller)
    assert policy.needs_depth
    trace = run_episodes(policy, "room", [3], max_steps=90, target_bearing=0.35, target_actions=("stop",))[0]
    memory = policy.controller.depth
    assert memory is not None and memory.distance is not None
    (rx, ry, _), (tx, ty, _) = trace.robot[-1], trace.target[-1]
    truth = math.hypot(tx - rx, ty - ry)
    assert truth - 0.5 < memory.distance < truth + 0.2  # the person's front, nearer than their centre
    assert trace.frames == 91 and sum(trace.in_view) > 80
    # Without depth in its frames the same controller judges nothing by it and keeps the row's distance.
    policy.controller.reset()
    frame = np.zeros((SIZE, SIZE, 3), np.uint8)
    for _ in range(5):
        policy.controller.decide(frame)
    assert memory.distance is None and memory.refused == 0
