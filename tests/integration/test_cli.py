"""The `ease` command as a user runs it: its own process, real traffic on a private port."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from samples import sample_messages

from firmware_bridge.bus.describe import registry_as_dicts
from firmware_bridge.bus.topics import Topic

pytestmark = pytest.mark.integration
EASE = str(Path(sys.executable).parent / "ease")


def ease(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([EASE, *args], capture_output=True, text=True, timeout=timeout,
                          env=os.environ.copy())


def test_help_lists_every_subcommand() -> None:
    result = ease("--help")
    assert result.returncode == 0
    for name in ["sim", "drive", "agent", "twin", "train", "eval", "record", "replay", "review",
                 "topics", "echo", "bench", "pretrain"]:
        assert re.search(rf"^\s+{name}\s", result.stdout, re.MULTILINE), name


PYBULLET_BANNER = "pybullet build time"


def test_no_command_prints_pybullets_banner() -> None:
    """pybullet writes its build time to stderr on import: no `ease` command may show it."""
    from ease_cli.main import SUBCOMMANDS

    for result in [ease("--help"), *(ease(sub.name, "--help") for sub in SUBCOMMANDS)]:
        assert result.returncode == 0, result.stderr
        assert PYBULLET_BANNER not in result.stdout + result.stderr, result.args
    # The twin's own process: the world loads pybullet, connects and renders, and says nothing.
    code = ("from sim_twin.world import TwinWorld, WorldConfig\n"
            "world = TwinWorld(WorldConfig(width=32, height=32)); world.render(); world.close()\n"
            "print('rendered')")
    made = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert made.returncode == 0, made.stderr
    assert made.stdout == "rendered\n" and made.stderr == ""


def test_topics_json_is_the_registry() -> None:
    result = ease("topics", "--json", "--robot", "r2")
    assert result.returncode == 0
    assert json.loads(result.stdout) == registry_as_dicts("r2")


def test_topics_table_has_a_row_per_topic() -> None:
    result = ease("topics")
    assert result.returncode == 0
    lines = result.stdout.splitlines()
    assert lines[0].split() == ["KEY", "TYPE", "ENCODING", "RATE", "PUBLISHER"]
    assert len(lines) == 1 + len(Topic)
    assert any(line.startswith("locobot/base/cmd_vel ") and "ease.VelocityCommand" in line
               for line in lines)


def test_echo_prints_each_decoded_message_of_a_publishing_process(spawn, bus_port) -> None:
    spawn("publish", "--topics", "base/odometry,camera/color", "--duration", "60").wait_ready()
    result = ease("echo", "locobot/base/odometry", "--count", "3", "--timeout", "30")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert len(lines) == 3
    expected = sample_messages()[Topic.BASE_ODOMETRY]
    messages = [json.loads(line) for line in lines]
    assert all(m["x"] == expected.x and m["theta"] == expected.theta for m in messages)
    seqs = [m["header"]["seq"] for m in messages]
    assert seqs == sorted(seqs) and len(set(seqs)) == 3
    image = ease("echo", "camera/color", "--count", "1", "--timeout", "30")
    summary = json.loads(image.stdout)
    assert (summary["width"], summary["height"], summary["data"]) == (64, 48, "<9216 bytes>")


def test_echo_rate_measures_rate_bandwidth_and_age(spawn) -> None:
    spawn("publish", "--topics", "camera/color", "--rate", "20", "--duration", "60").wait_ready()
    result = ease("echo", "camera/color", "--rate", "--count", "50", "--timeout", "30")
    assert result.returncode == 0, result.stderr
    reports = [re.search(r"rate ([\d.]+) Hz\s+bandwidth ([\d.]+) MB/s.*age mean ([\d.]+) ms", line)
               for line in result.stdout.splitlines()]
    assert reports and all(reports), result.stdout
    full_windows = [r for r, line in zip(reports, result.stdout.splitlines(), strict=True)
                    if "in 1." in line]
    assert full_windows, result.stdout
    rate = float(full_windows[0].group(1))
    assert 5 < rate < 40  # the publisher runs at 20 Hz
    assert float(full_windows[0].group(2)) == pytest.approx(rate * 9.5e-3, rel=0.2)


def test_echo_names_the_known_topics_for_an_unknown_one() -> None:
    result = ease("echo", "locobot/base/speed")
    assert result.returncode == 2
    assert "unknown topic" in result.stderr and "base/cmd_vel" in result.stderr
    assert "Traceback" not in result.stderr


def test_echo_gives_up_after_its_timeout_when_nothing_publishes(bus_port) -> None:
    result = ease("echo", "base/odometry", "--timeout", "1")
    assert result.returncode == 1
    assert "no message on locobot/base/odometry for 1 s" in result.stderr


def test_config_file_sets_the_robot_name(spawn, tmp_path: Path) -> None:
    spawn("publish", "--robot", "lab_bot", "--topics", "base/cmd_vel", "--duration", "60").wait_ready()
    config = tmp_path / "lab.toml"
    config.write_text('[bus]\nrobot = "lab_bot"\n')
    result = ease("echo", "base/cmd_vel", "--config", str(config), "--count", "1", "--timeout", "30")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["source"] == "agent"


@pytest.mark.parametrize(("text", "error"), [
    ("[bus]\nrobot = 'a/b'\n", "robot name"),
    ("[bus]\nspeed = 3\n", "unknown key(s) in [bus]: speed"),
    ("not toml = = =", "not valid TOML"),
])
def test_bad_config_is_explained(tmp_path: Path, text: str, error: str) -> None:
    config = tmp_path / "bad.toml"
    config.write_text(text)
    result = ease("topics", "--config", str(config))
    assert result.returncode == 2 and error in result.stderr
    assert "Traceback" not in result.stderr


def test_the_robot_profile_without_its_router_and_identity_is_refused_with_a_reason(tmp_path: Path) -> None:
    result = ease("echo", "base/odometry", "--profile", "robot", "--timeout", "1")
    assert result.returncode == 2 and "needs the robot's router and this node's identity" in result.stderr
    config = tmp_path / "robot.toml"
    config.write_text('[bus]\nprofile = "robot"\nrouter = "tcp/127.0.0.1:1"\nidentity = "pilot"\n')
    result = ease("echo", "base/odometry", "--config", str(config))
    assert result.returncode == 2 and "unknown identity 'pilot'" in result.stderr
    result = ease("sim", "--profile", "robot", "--duration", "1")
    assert result.returncode == 2 and "use the local profile" in result.stderr
    result = ease("bench", "--profile", "robot", "--quick")
    assert result.returncode == 2 and "private local bus of its own" in result.stderr


def test_the_sim_summary_reads_as_text() -> None:
    from ease_cli.commands.sim import _format

    summary = {"frames": 91, "fps": 11.3, "skipped_frames": 137, "latency_ms": {"p50": 106.0, "p99": 198.0},
               "events": {"predicted": 2, "ground_truth": 3, "f1_relaxed": 0.8}, "keyframes": 2,
               "tracking": {"AR": -3.6, "AL": 265.0, "in_view": 0.8},
               "files": {"rrd": "runs/x/agent.rrd", "mcap": "runs/x/session.mcap"}}
    text = _format(summary)
    assert "91 processed at 11.3 fps" in text and "p99 198 ms" in text
    assert "F1 (relaxed, 15-45 frames) 0.80" in text
    assert "AR -3.6, AL 265" in text and "80 % of frames" in text
    assert "ease review runs/x/agent.rrd runs/x/session.mcap" in text
    assert "partial" not in text
    ended = "the agent died (killed by SIGKILL) 12.0 s into the session"
    partial = _format({**summary, "ended_early": ended})
    assert partial.startswith(f"partial    {ended}") and "91 processed" in partial


def test_twin_and_sim_take_a_scenario_file_and_name_its_bad_key(tmp_path: Path) -> None:
    good = tmp_path / "corridor.toml"
    good.write_text('name = "corridor"\ndescription = "a long corridor"\nroom = [14.0, 4.0]\n'
                    '[clutter]\nbox = 2\n')
    ran = ease("twin", "--scenario-file", str(good), "--duration", "0.5", "--size", "64x64", timeout=120)
    assert ran.returncode == 0, ran.stderr
    assert f"ease twin: corridor ({good})" in ran.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\ndescription = "x"\n[clutter]\nbox = -3\n')
    for command in ("twin", "sim"):
        refused = ease(command, "--scenario-file", str(bad), "--duration", "1")
        assert refused.returncode == 2 and "Traceback" not in refused.stderr
        assert f"{bad} [clutter] box = -3: must be an integer within 0..50" in refused.stderr, refused.stderr
