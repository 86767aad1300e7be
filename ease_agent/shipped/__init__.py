"""The shipped agent checkpoints, one per variant, trained in the twin with `ease train`
(commands, steps, times and scores in docs/control.md). `ease sim` and `ease agent` use the
EASE one unless told otherwise."""

from pathlib import Path

HERE = Path(__file__).resolve().parent


def shipped(variant: str) -> Path:
    """The shipped checkpoint of a variant: ease, hybrid or supervised."""
    return HERE / f"{variant}_room.pt"


DEFAULT_CHECKPOINT = shipped("ease")
