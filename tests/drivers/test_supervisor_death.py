"""`ease drive` killed itself: its drivers must not run on as orphans with the devices."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from processes import describe, pids_running
from waiting import wait_for

from emulators.virtual_kobuki import VirtualKobuki, VirtualKobukiConfig
from firmware_bridge.bus.messages import VelocityCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

pytestmark = pytest.mark.integration


@pytest.mark.timeout(120)
def test_a_killed_ease_drive_takes_its_drivers_with_it_and_the_base_stops(tmp_path: Path, profile) -> None:
    """Before, SIGKILL to `ease drive` left the base driver running (and the base obeying
    whoever still commanded it) with no supervisor to stop or restart it."""
    with VirtualKobuki(VirtualKobukiConfig(link=tmp_path / "kobuki")) as kobuki:
        config = tmp_path / "base.toml"
        config.write_text(f'[base]\ntype = "kobuki"\nport = "{kobuki.path}"\n')
        drive = subprocess.Popen([sys.executable, "-m", "ease_cli.main", "drive", "--config", str(config),
                                  "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        done = threading.Event()
        try:
            with Node("test_agent", profile=profile) as node:
                commands = node.publisher(Topic.BASE_CMD_VEL)

                def keep_commanding() -> None:  # an agent that goes on regardless
                    while not done.wait(0.05):
                        commands.publish(VelocityCommand(linear_x=0.3, angular_z=0.0, source="test"))

                commanding = threading.Thread(target=keep_commanding, daemon=True)
                commanding.start()
                try:
                    assert wait_for(lambda: kobuki.state.base_control.speed > 0, 60), drive.stderr
                    driver = pids_running("drivers.locobot.run", "base", str(config))
                    assert len(driver) == 1
                    drive.kill()
                    drive.wait(10)
                    # The kernel tells the orphan (PR_SET_PDEATHSIG), and it stops as on Ctrl-C: base first.
                    # However that stop goes, it ends within the driver's STOP_DEADLINE_S (10 s).
                    gone = wait_for(lambda: not pids_running("drivers.locobot.run", str(config)), 20)
                    assert gone, "\n".join(describe(pid) for pid in driver)
                    assert wait_for(lambda: kobuki.state.base_control.speed == 0, 2.0)
                finally:  # stop publishing before the node (and its publisher) closes
                    done.set()
                    commanding.join(5)
        finally:
            done.set()
            for pid in pids_running("drivers.locobot.run", str(config)):
                os.kill(pid, signal.SIGKILL)
