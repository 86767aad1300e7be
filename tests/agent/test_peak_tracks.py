"""Every peak of the focus's error map tracked (`control/peak_tracks.py`): the peaks are the
map's local maxima that stand out, strongest first; a passer-by crossing in front of a standing
target, erring more, drags a plain track (fed the view's strongest cell) onto them but not the
target's track among the peaks' tracks; a lost target restarts on an unclaimed peak before a
claimed one, and takes a claimed one only after `claim_after` frames; a camera pan moves every
track; the option is named in an evaluation record's identity; and in the twin the controller
with the option measures through the peaks' tracks and resets them with its own."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from ease_agent import checkpoint
from ease_agent.control.controller import ControllerConfig, EaseController
from ease_agent.control.peak_tracks import PeakTracks, PeakTracksConfig, peaks_of
from ease_agent.control.target_filter import TargetFilter
from ease_agent.evaluation.policies import checkpoint_of
from ease_agent.perception.error_map import DEFAULT_TAU, Attention, attention
from sim_twin.env import EaseTrackEnv

SIZE, CELLS = 224, 14
CELL = SIZE / CELLS
TARGET_COLUMN, ROW = 5, 7


def error_of(cells: dict[tuple[int, int], float], background: float = 0.2) -> torch.Tensor:
    error = torch.full((CELLS, CELLS), background)
    for cell, value in cells.items():
        error[cell] = value
    return error


def crossing(frame: int) -> dict[tuple[int, int], float]:
    """A target standing in column 5 and a passer-by erring more, walking left along the same
    row a cell every 3 frames from column 13; the target is hidden while the passer-by is
    within a cell of them (one peak)."""
    passer = 13 - frame // 3
    cells = {(ROW, passer): 2.0} if 0 <= passer < CELLS else {}
    if abs(passer - TARGET_COLUMN) > 1:
        cells[(ROW, TARGET_COLUMN)] = 1.2
    return cells


def test_the_peaks_are_the_local_maxima_that_stand_out_strongest_first() -> None:
    error = error_of({(2, 2): 1.0, (2, 3): 0.9, (9, 10): 1.5, (12, 1): 0.25})
    peaks = peaks_of(error, SIZE, SIZE, DEFAULT_TAU, PeakTracksConfig())
    assert [p.cell for p in peaks] == [(9, 10), (2, 2)]  # (2, 3) is (2, 2)'s neighbour; (12, 1) weak
    assert peaks[0].point == ((10 + 0.5) * CELL, (9 + 0.5) * CELL)
    target = TargetFilter(SIZE, SIZE)
    assert all(target.is_focused(p.alpha) for p in peaks)  # each a measurement its track takes
    assert float(peaks[1].alpha[2, 2]) > float(peaks[1].alpha[9, 10]) / 2  # judged as if strongest
    assert len(peaks_of(error, SIZE, SIZE, DEFAULT_TAU, PeakTracksConfig(most_peaks=1))) == 1
    assert peaks_of(error_of({}), SIZE, SIZE, DEFAULT_TAU, PeakTracksConfig()) == []  # none stands out
    crowd = error_of({(row, col): 1.0 for row in (0, 1, 2, 12, 13) for col in range(CELLS)})
    assert peaks_of(crowd, SIZE, SIZE, DEFAULT_TAU, PeakTracksConfig()) == []  # many err as much


def measured(target: TargetFilter, tracks: PeakTracks | None, error: torch.Tensor) -> Attention | None:
    """One frame's measurement, given to the target track: its assigned peak among the peaks'
    tracks, or without them the view's strongest cell (the plain track's)."""
    if tracks is not None:
        focus = tracks.target_focus(error, DEFAULT_TAU, target)
    else:
        focus = attention(error, SIZE, SIZE, DEFAULT_TAU)
    target.update(focus.point if focus else None, focus.alpha if focus else None)
    return focus


def settle(target: TargetFilter, tracks: PeakTracks | None, frames: int = 15) -> None:
    """The target alone in view for a while: both ways of measuring start the track on them."""
    for _ in range(frames):
        measured(target, tracks, error_of({(ROW, TARGET_COLUMN): 1.2}))


def test_a_passer_by_erring_more_drags_a_plain_track_but_not_the_target_among_the_peaks() -> None:
    target_x = (TARGET_COLUMN + 0.5) * CELL
    ends = {}
    for name in ("plain", "peaks"):
        target = TargetFilter(SIZE, SIZE)
        tracks = PeakTracks(SIZE, SIZE, target.config) if name == "peaks" else None
        settle(target, tracks)
        passed = []
        for frame in range(45):  # the passer-by walks in from the right, past the target and on
            measured(target, tracks, error_of(crossing(frame)))
            passed.append(abs(target.point[0] - target_x))
        ends[name] = max(passed[-10:])
    assert ends["plain"] > 3 * CELL  # followed the passer-by off to the left
    assert ends["peaks"] < CELL  # still on the target, who was hidden for a while
    assert target.measured  # and measuring them again


def test_a_lost_target_takes_an_unclaimed_peak_first_and_a_claimed_one_only_later() -> None:
    config = PeakTracksConfig(claim_after=20)
    target = TargetFilter(SIZE, SIZE)
    tracks = PeakTracks(SIZE, SIZE, target.config, config)
    settle(target, tracks)
    other = {(2, 11): 1.5}  # a spot somewhere else, tracked as another
    for _ in range(10):
        focus = measured(target, tracks, error_of({(ROW, TARGET_COLUMN): 1.2, **other}))
        assert focus is not None and focus.cell == (ROW, TARGET_COLUMN)
    assert len(tracks.others) == 1
    frames_to_claim = 0
    while True:  # the target is gone: the other spot is the only peak
        focus = measured(target, tracks, error_of(other))
        frames_to_claim += 1
        if focus is not None:
            break
        assert frames_to_claim < 100
    assert target.lost or target.measured
    assert frames_to_claim == config.claim_after + 1  # waited the claim, then took it over
    assert focus.cell == (2, 11) and tracks.claimed == 1 and tracks.others == []
    # A peak nobody claims is taken at once by a lost track.
    for _ in range(target.config.lost_after):
        target.update(None, None)
    assert target.lost
    focus = measured(target, tracks, error_of({(10, 3): 1.5}))
    assert focus is not None and focus.cell == (10, 3)


def test_the_option_is_named_in_the_records_identity() -> None:
    assert ControllerConfig(peak_tracks=None).focus_measurement.endswith("anchor0.5")
    assert ControllerConfig(peak_tracks=PeakTracksConfig()).focus_measurement.endswith("/peaks")
    assert ControllerConfig(peak_tracks=PeakTracksConfig(claim_after=0)).focus_measurement.endswith("c0")
    with pytest.raises(ValueError, match="claim_after"):
        PeakTracksConfig(claim_after=-1)


def test_a_camera_pan_moves_the_other_tracks_so_their_spots_stay_theirs() -> None:
    """The camera turns by three cells while a second spot stands: moved with it, the other
    track still claims the spot where it is seen now, and the target keeps its own."""
    target = TargetFilter(SIZE, SIZE)
    tracks = PeakTracks(SIZE, SIZE, target.config)
    settle(target, tracks)
    for _ in range(10):
        measured(target, tracks, error_of({(ROW, TARGET_COLUMN): 1.2, (2, 11): 1.5}))
    (other,) = tracks.others
    before = other.point[0]
    shift = 3 * CELL
    target.camera_panned(lambda x: x - shift)
    tracks.camera_panned(lambda x: x - shift)
    assert other.point[0] == pytest.approx(before - shift)
    focus = measured(target, tracks, error_of({(ROW, TARGET_COLUMN - 3): 1.2, (2, 8): 1.5}))
    assert focus is not None and focus.cell == (ROW, TARGET_COLUMN - 3)
    assert len(tracks.others) == 1 and tracks.others[0].measured


def test_in_the_twin_the_controller_measures_through_the_peaks_tracks_and_resets_them() -> None:
    model = checkpoint.load(checkpoint_of("ease_focus_pid"), threads=1, backend="onnxruntime")
    controller = EaseController(model, ControllerConfig(steer="focus", peak_tracks=PeakTracksConfig()))
    env = EaseTrackEnv("room", target_bearing=0.35, target_actions=("stop",))
    others = []
    try:
        frame, _ = env.reset(seed=3)
        for _ in range(30):
            frame, *_ = env.step(controller.decide(frame).action)
            others.append(len(controller.peaks.others) if controller.peaks is not None else 0)
    finally:
        env.close()
    assert controller.peaks is not None  # made with the target's track, on its first error map
    assert controller.target is not None and controller.target.started
    assert max(others) >= 1  # the room's own error is tracked beside the person
    controller.reset()
    assert controller.peaks.others == [] and not controller.target.started


def test_a_peak_goes_to_the_track_likelier_to_have_made_it_not_to_the_widest() -> None:
    """Two tracks predict the same place, one sure of it, one that has coasted (four times the
    position variance): a peak near that place has the smaller squared distance from the wide
    one, yet is the sure one's (the likelihood counts the spread)."""
    sure, coasted = TargetFilter(SIZE, SIZE), TargetFilter(SIZE, SIZE)
    for track in (sure, coasted):
        for _ in range(10):
            track.update((100.0, 100.0), attention(error_of({(6, 6): 1.5}), SIZE, SIZE).alpha)
    coasted.kf.P[:2, :2] *= 4.0
    peak = peaks_of(error_of({(6, 7): 1.5}), SIZE, SIZE, DEFAULT_TAU, PeakTracksConfig())[0]
    distances = [float(t.predicted_distances(np.array([peak.point]))[0]) for t in (sure, coasted)]
    assert distances[1] < distances[0] < sure.config.gate  # the distance alone would pick the wide one
    assert PeakTracks._assigned([sure, coasted], [peak]) == {0: 0}
    assert PeakTracks._assigned([coasted, sure], [peak]) == {0: 1}


def test_the_other_tracks_start_on_their_first_peak_even_if_the_targets_must_be_confirmed() -> None:
    config = replace(TargetFilter(SIZE, SIZE).config, confirm_after=3, takeover_after=2)
    target = TargetFilter(SIZE, SIZE, config)
    tracks = PeakTracks(SIZE, SIZE, config)
    tracks.target_focus(error_of({(2, 11): 1.5, (ROW, TARGET_COLUMN): 1.2}), DEFAULT_TAU, target)
    assert len(tracks.others) == 1 and tracks.others[0].started  # not waiting, so it can be lost
    assert target.config.confirm_after == 3  # the target's own track still waits
