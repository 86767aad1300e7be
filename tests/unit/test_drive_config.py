"""Driver configs: the shipped examples load, and mistakes are named."""

from __future__ import annotations

from pathlib import Path

import pytest

from drivers.locobot.config import (
    CanopenBaseConfig,
    ConfigError,
    KobukiBaseConfig,
    load_drive_config,
    parse_drive_config,
)
from robot_core.description import ARMS, LOCOBOT_WX200, LOCOBOT_WX250S

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["locobot_wx250s.toml", "emulated.toml", "emulated_canopen.toml"])
def test_shipped_configs_load(name: str) -> None:
    config = load_drive_config(ROOT / "configs" / name)
    assert config.base is not None
    if name == "emulated_canopen.toml":
        assert isinstance(config.base, CanopenBaseConfig) and config.emulator.enabled
    else:
        assert isinstance(config.base, KobukiBaseConfig) and config.arm.model in ARMS


def test_limits_come_from_their_table() -> None:
    config = parse_drive_config({"base": {"limits": {"max_linear": 0.3, "watchdog_s": 0.25}}})
    assert config.base.limits.max_linear == 0.3 and config.base.limits.watchdog_s == 0.25
    assert config.base.limits.decel_linear == 0.36  # the rest keep the vendor defaults


@pytest.mark.parametrize(("data", "message"), [
    ({"base": {"prot": "/dev/kobuki"}}, r"unknown key\(s\) in \[base\]: prot"),
    ({"base": {"type": "roomba"}}, "type must be 'kobuki' or 'canopen'"),
    ({"base": {"limits": {"speed": 1}}}, r"\[base.limits\]: speed"),
    ({"wheels": {}}, r"unknown section\(s\): wheels"),
])
def test_mistakes_are_named(data: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_drive_config(data)


def test_robot_models_are_consistent() -> None:
    for arm in (LOCOBOT_WX250S, LOCOBOT_WX200):
        ids = arm.all_servo_ids
        assert len(ids) == len(set(ids))
        assert arm.names[-2:] == ("pan", "tilt")
        for joint in arm.joints:
            assert joint.min_rad < 0 < joint.max_rad and joint.within_limits(joint.sleep_rad)
    assert LOCOBOT_WX250S.all_servo_ids == list(range(1, 12))
