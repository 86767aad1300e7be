"""The policies `ease eval` compares, by name: the three trained variants (from checkpoints) and
the baselines that need no learned model. Light to import (the names are read by the command
line of every `ease` subcommand); the models load only in `make_policy`."""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
from typing import TYPE_CHECKING

from ease_agent.shipped import shipped

if TYPE_CHECKING:
    from ease_agent.control.controller import ControllerConfig
    from ease_agent.evaluation.episodes import Policy

LEARNED = ("ease", "hybrid", "supervised")
#: EASE's perception (the `ease` checkpoint's encoder and predictor, not learning at test time,
#: as the learned rows run) with the base turned by a PID on its focus point instead of by the
#: learned policy: what `ease agent` and `ease sim` steer by by default (docs/control.md).
FOCUS_STEERED = ("ease_focus_pid",)
BASELINES = ("mil_pid", "hog_pid", "random", "stop", "oracle_pid")
POLICIES = LEARNED + FOCUS_STEERED + BASELINES


def checkpoint_of(name: str, checkpoints: dict[str, Path] | None = None) -> Path | None:
    """The checkpoint policy `name` runs (the shipped one unless `checkpoints` names another);
    None for a baseline, which needs no learned model."""
    if name not in LEARNED and name not in FOCUS_STEERED:
        return None
    variant = "ease" if name in FOCUS_STEERED else name  # the focus-steered agent runs the ease checkpoint
    return (checkpoints or {}).get(variant) or shipped(variant)


def model_identity(path: Path | None) -> str | None:
    """What an episode's record names its model by: the checkpoint file's sha256 (its first 16
    hex digits), so that episodes of a replaced checkpoint are not taken for the new one's."""
    if path is None:
        return None
    return _file_digest(Path(path).resolve())


@functools.lru_cache(maxsize=16)
def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def focus_controller() -> ControllerConfig:
    """The controller the focus-steered policy runs: `ease agent`'s default focus steering."""
    from ease_agent.control.controller import ControllerConfig

    return ControllerConfig.focus_steering()


def policy_model(name: str, checkpoints: dict[str, Path] | None = None) -> str | None:
    """What an episode's record names the model policy `name` ran by (None: a baseline): its
    checkpoint's `model_identity`, and for the focus-steered policy how it measures the focus
    too, so that episodes run under another measurement (a changed default) run again as well."""
    identity = model_identity(checkpoint_of(name, checkpoints))
    if identity is None or name not in FOCUS_STEERED:
        return identity
    return f"{identity}+focus:{focus_controller().focus_measurement}"


def make_policy(name: str, seed: int, checkpoints: dict[str, Path] | None = None,
                threads: int | None = 1) -> Policy:
    """The policy called `name`. Learned ones load their checkpoint (the shipped one unless
    `checkpoints` names another); `seed` seeds whatever the policy draws at random."""
    from ease_agent import checkpoint
    from ease_agent.control.controller import EaseController
    from ease_agent.evaluation.baselines import OraclePid, RandomPolicy, StopPolicy, TrackerPid
    from ease_agent.evaluation.detector_pid import HogPid
    from ease_agent.evaluation.episodes import ControllerPolicy

    path = checkpoint_of(name, checkpoints)
    if path is not None:
        focus = name in FOCUS_STEERED
        # The encoder through ONNX Runtime, as the live agent runs it (1.8x faster than torch here).
        model = checkpoint.load(path, threads=threads, backend="onnxruntime")
        config = focus_controller() if focus else None
        return ControllerPolicy(name, EaseController(model, config, seed=seed))
    if name == "mil_pid":
        return TrackerPid()
    if name == "hog_pid":
        return HogPid()
    if name == "stop":
        return StopPolicy()
    if name == "oracle_pid":
        return OraclePid()
    if name == "random":
        return RandomPolicy(seed)
    raise ValueError(f"unknown policy {name!r}; known: {', '.join(POLICIES)}")
