"""What a process loads is what its layer needs: importing the twin's package registers nothing
and loads no pybullet, gymnasium or torch; the emulated-firmware process, the drivers' runner and
`ease`'s robot commands load none of them either. Each check runs in a fresh interpreter, since
this one has long imported everything."""

from __future__ import annotations

import json
import subprocess
import sys
from importlib import metadata

import pytest

#: What a robot's computer (the [robot] install) does not have.
HEAVY = {"pybullet", "gymnasium", "torch", "torchvision", "onnxruntime", "rerun", "matplotlib", "scipy"}
#: The layers above the device layer, which the emulators and drivers must not load at all.
ABOVE = {"sim_twin", "ease_agent"}


def modules_after(code: str) -> set[str]:
    """The top-level modules a fresh interpreter has loaded after running `code`."""
    probe = code + "\nimport json, sys\nprint(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return set(json.loads(result.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize(("code", "forbidden"), [
    ("import sim_twin", HEAVY | {"ease_agent"}),
    ("import sim_twin.task.primitives, sim_twin.task.tracking", HEAVY | {"ease_agent"}),
    ("import emulators.run", HEAVY | ABOVE),
    ("import drivers.locobot.run, drivers.locobot.base_kobuki, drivers.locobot.base_canopen, "
     "drivers.locobot.arm, drivers.locobot.camera", HEAVY | ABOVE),
    # Every subcommand's options, the agent's defaults among them, without the agent's libraries.
    ("import ease_cli.main; ease_cli.main.build_parser()", HEAVY),
])
def test_the_lower_layers_load_nothing_heavy(code: str, forbidden: set[str]) -> None:
    loaded = modules_after(code)
    assert not loaded & forbidden, f"{code!r} loaded {sorted(loaded & forbidden)}"


def test_importing_the_twin_registers_no_environment() -> None:
    code = ("import gymnasium, sim_twin\n"
            "print(json.dumps(any(i.startswith('EaseTrack') for i in gymnasium.registry)))")
    result = subprocess.run([sys.executable, "-c", "import json\n" + code], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) is False


def test_the_environments_are_found_by_module_and_by_entry_point() -> None:
    import gymnasium as gym

    points = [p for p in metadata.entry_points(group="gymnasium.envs") if p.value.startswith("sim_twin.")]
    assert [p.value for p in points] == ["sim_twin.registration:register_environments"]
    points[0].load()()
    from sim_twin.registration import environment_ids

    assert {"EaseTrack-Room-v0", "EaseTrack-Hard-v0"} <= set(environment_ids()) <= set(gym.registry)
    spec = gym.spec("EaseTrack-Urban-v0")
    assert spec.kwargs == {"scenario": "urban"} and spec.entry_point == "sim_twin.env:EaseTrackEnv"
