"""`make test` runs the learning tests again under other torch CPU kernels: the setting it uses
must take effect, and the tests it selects must be there."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def capability(setting: str) -> str:
    code = "import torch; print(torch.backends.cpu.get_cpu_capability())"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "ATEN_CPU_CAPABILITY": setting})
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_the_kernel_settings_take_effect() -> None:
    kernels = re.search(r"^KERNELS \?= (.+)$", (ROOT / "Makefile").read_text(), re.MULTILINE)
    assert kernels is not None
    for setting in kernels[1].split():
        assert capability(setting) == setting.upper()


def test_the_rerun_selects_the_learning_tests() -> None:
    done = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-m", "learning",
                           "-p", "no:cacheprovider", str(ROOT / "tests")], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stdout[-2000:]
    selected = {line.split("::")[0] for line in done.stdout.splitlines() if "::" in line}
    for module in ("test_learning_in_the_twin", "test_perception_in_the_twin", "test_pretraining",
                   "test_agent_follows_a_person", "test_online_adaptation"):
        assert f"tests/agent/{module}.py" in selected, module
