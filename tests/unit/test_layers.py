"""The layers run in one straight line (docs/architecture.md, "Layers"): no module imports one
above its own layer, and the two siblings of the device layer, the drivers and the emulated
firmware, do not import each other. Every import counts, the ones inside functions included:
a lazy import upwards is still a cycle between packages."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("firmware_bridge", "robot_core", "drivers", "emulators", "sim_twin", "ease_agent", "ease_cli")

#: Lowest first. A module belongs to the layer of its longest matching prefix.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("firmware_bridge.version", "firmware_bridge.stop_signals", "firmware_bridge.parent_watch",
     "firmware_bridge.config_file", "firmware_bridge.links", "firmware_bridge.protocols"),
    ("firmware_bridge.bus", "firmware_bridge.record", "firmware_bridge"),
    ("robot_core",),
    ("drivers", "emulators"),
    ("sim_twin",),
    ("ease_agent",),
    ("ease_agent.training", "ease_agent.evaluation", "ease_agent.perception.pretraining"),
    ("ease_cli",),
)
#: Same layer, but apart: neither may import the other.
SIBLINGS = (("drivers", "emulators"),)


def _prefix(module: str) -> str | None:
    candidates = [p for layer in LAYERS for p in layer if module == p or module.startswith(p + ".")]
    return max(candidates, key=len) if candidates else None


def layer_of(module: str) -> int | None:
    prefix = _prefix(module)
    return None if prefix is None else next(i for i, layer in enumerate(LAYERS) if prefix in layer)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, module) for every absolute import of one of our packages in a source file."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found += [(node.lineno, node.module)]
    return [(line, name) for line, name in found if name.split(".")[0] in PACKAGES]


def upward_imports() -> list[str]:
    problems = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            module = _module_name(path)
            own = layer_of(module)
            assert own is not None, f"{module} is in no layer: add it to LAYERS and docs/architecture.md"
            for line, imported in imports_of(path):
                target = layer_of(imported)
                assert target is not None, f"{path}:{line} imports {imported}, which is in no layer"
                where = f"{path.relative_to(ROOT)}:{line} ({module}, layer {own}) imports {imported}"
                if target > own:
                    problems.append(f"{where} (layer {target}, above)")
                for a, b in SIBLINGS:
                    tops = {module.split(".")[0], imported.split(".")[0]}
                    if tops == {a, b}:
                        problems.append(f"{where}: {a} and {b} are side by side, neither imports the other")
    return problems


def test_no_package_imports_one_above_it() -> None:
    problems = upward_imports()
    assert not problems, "imports that run upwards:\n" + "\n".join(problems)


@pytest.mark.parametrize(("module", "layer"), [
    ("firmware_bridge.protocols.kobuki.parser", 0), ("firmware_bridge.bus.topics", 1),
    ("robot_core.safety", 2), ("drivers.locobot.arm", 3), ("emulators.virtual_kobuki", 3),
    ("sim_twin.task.primitives", 4), ("ease_agent.runtime.agent", 5),
    ("ease_agent.perception.pretraining", 6), ("ease_agent.perception.encoder", 5),
    ("ease_cli.main", 7), ("numpy", None)])
def test_modules_fall_in_their_layers(module: str, layer: int | None) -> None:
    assert layer_of(module) == layer


def test_the_checker_sees_an_upward_import(tmp_path: Path) -> None:
    """The walk would report a driver that imported the twin, even inside a function."""
    source = tmp_path / "bad.py"
    source.write_text("def f():\n    from sim_twin.world import TwinWorld\n    return TwinWorld\n")
    (line, imported), = imports_of(source)
    assert (line, imported) == (2, "sim_twin.world")
    assert layer_of(imported) > layer_of("drivers.locobot.base_kobuki")
