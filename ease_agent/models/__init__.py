"""The shipped agent checkpoint (trained in the twin with `ease train`; docs/control.md)."""

from pathlib import Path

DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "ease_room.pt"
