"""What the focus steering measures u_t from (`ControllerConfig.focus_measure`,
`focus_smoothing`): a change spanning a whole row (every horizontal edge of a wall or a desk
moving as the base pitches on starting or stopping) no longer outweighs a person a few cells
wide, and the options are checked when configured."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from ease_agent.control.controller import ControllerConfig
from ease_agent.control.target_filter import TargetFilterConfig
from ease_agent.evaluation.policies import checkpoint_of, model_identity, policy_model
from ease_agent.evaluation.store import EpisodeStore
from ease_agent.perception.error_map import attention, without_bands


def a_band_and_a_person() -> torch.Tensor:
    """A 14 x 14 error map: a full-width band (row 5) of error 3 a cell, and a person's blob of
    error 8 a cell, two columns wide and three rows tall, at rows 8-10, columns 10-11."""
    error = torch.full((14, 14), 0.2)
    error[5, :] = 3.0
    error[8:11, 10:12] = 8.0
    error[5, 3] = 9.0  # one cell of the band peaks above the person: the raw argmax is on the band
    return error


def test_a_full_width_band_is_taken_out_and_the_person_stays() -> None:
    error = a_band_and_a_person()
    raw = attention(error, 224, 224)
    cleaned = without_bands(error)
    focused = attention(cleaned, 224, 224)
    assert raw.cell == (5, 3)
    assert focused.cell[0] in (8, 9, 10) and focused.cell[1] in (10, 11)
    assert float(cleaned[5, :].sum()) == pytest.approx(6.0)  # only the peak above the band's median is left
    assert float(cleaned.min()) >= 0.0
    # A person alone (no band) is where it was.
    alone = torch.full((14, 14), 0.2)
    alone[2:4, 6] = 5.0
    assert attention(without_bands(alone), 224, 224).cell[1] == 6


@pytest.mark.parametrize(("options", "message"), [
    ({"focus_measure": "median"}, "focus_measure must be"),
    ({"focus_smoothing": 1.0}, "focus_smoothing is a weight"),
    ({"focus_smoothing": -0.1}, "focus_smoothing is a weight"),
])
def test_bad_focus_options_are_refused(options: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ControllerConfig(steer="focus", **options)  # type: ignore[arg-type]


def test_an_evaluation_runs_again_the_focus_episodes_of_another_measurement(tmp_path: Path) -> None:
    """The store keys a focus-steered episode by checkpoint and focus measurement: a record from
    before the default changed (the checkpoint's digest alone, or another measurement) is not
    held, so `ease eval --resume` runs it again; the learned policy's record is unchanged."""
    digest = model_identity(checkpoint_of("ease_focus_pid"))
    assert policy_model("ease") == digest and policy_model("stop") is None
    default = ControllerConfig.focus_steering().focus_measurement
    assert policy_model("ease_focus_pid") == f"{digest}+focus:{default}"
    raw = ControllerConfig(steer="focus", focus_measure="raw", focus_smoothing=0.0,
                           target_filter=TargetFilterConfig(restart_when_lost=False), appearance=None)
    assert raw.focus_measurement == "raw/0" != default == "bands/0.7/restart/appearance/anchor0.5/depth/steer"
    # The record from before the depth (the table's row until 2026-12-25) is another measurement.
    assert ControllerConfig(steer="focus").focus_measurement == "bands/0.7/restart/appearance/anchor0.5"
    store = EpisodeStore(tmp_path)
    key = ("ease_focus_pid", "room", 0, 1800)
    store.add({"policy": key[0], "scenario": key[1], "seed": key[2], "frames": key[3], "checkpoint": digest})
    assert key in store and not store.holds(key, policy_model("ease_focus_pid"))
    store.add({"policy": key[0], "scenario": key[1], "seed": key[2], "frames": key[3],
               "checkpoint": policy_model("ease_focus_pid")})
    assert EpisodeStore(tmp_path).holds(key, policy_model("ease_focus_pid"))
