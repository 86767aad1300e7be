"""Driver configs for tests, in a test's own folder: the emulated robot, or one device alone."""

from __future__ import annotations

import uuid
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


def kobuki_config(folder: Path, port: str) -> Path:
    """A Kobuki base alone, on `port` (a virtual Kobuki the test runs itself)."""
    config = folder / "base.toml"
    config.write_text(f'[base]\ntype = "kobuki"\nport = "{port}"\nreconnect_period_s = 0.5\n')
    return config


def arm_config(folder: Path, port: str) -> Path:
    """The wx250s arm alone, on `port` (a virtual Dynamixel bus the test runs itself)."""
    config = folder / "arm.toml"
    config.write_text(f'[arm]\nport = "{port}"\nmodel = "locobot_wx250s"\n')
    return config


def canopen_config(folder: Path) -> Path:
    """configs/emulated_canopen.toml on a virtual CAN channel of this test's own (the emulated
    drives run inside the base driver's process: python-can's virtual channel stays in one)."""
    config = folder / "canopen.toml"
    config.write_text(f'[emulator]\nenabled = true\n[base]\ntype = "canopen"\ninterface = "virtual"\n'
                      f'channel = "test-{uuid.uuid4().hex[:8]}"\n')
    return config
