"""Driver configs for tests: the emulated robot with its devices in a test's own folder."""

from __future__ import annotations

from pathlib import Path


def emulated_config(folder: Path, name: str = "emulated.toml", extra: str = "") -> Path:
    """configs/emulated.toml with every device path under `folder` (so runs never share a
    pseudo-terminal), a small camera, and `extra` TOML appended (a [bus] table, say)."""
    config = folder / name
    config.write_text(f"""
[emulator]
enabled = true
[base]
port = "{folder / 'dev' / 'kobuki'}"
[arm]
port = "{folder / 'dev' / 'ttyDXL'}"
model = "locobot_wx250s"
[camera]
source = "{folder / 'camera.avi'}"
width = 96
height = 96
fps = 15
{extra}""")
    return config
