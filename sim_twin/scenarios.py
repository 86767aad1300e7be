"""Scenarios: rooms with people, as data. A new one is a `Scenario` passed to `register`, with
no change to the engine. After the paper's three (room, city, urban) plus one like its office."""

from __future__ import annotations

from dataclasses import dataclass, field, replace


@dataclass(frozen=True)
class Furniture:
    kind: str  # "box", "table", "shelf", "desk", "door", "window", "steps"
    count: int


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    room: tuple[float, float] = (10.0, 10.0)  # m, x by y
    wall_height: float = 2.6
    clutter: tuple[Furniture, ...] = ()
    distractors: int = 0
    #: Floor and wall textures and colours drawn per seed; otherwise plain grey.
    random_textures: bool = True
    #: Light direction and strength drawn per seed within these ranges.
    light_elevation_deg: tuple[float, float] = (35.0, 75.0)
    light_ambient: tuple[float, float] = (0.45, 0.7)
    episode_seconds: float = 60.0
    extra: dict[str, float] = field(default_factory=dict)

    def with_overrides(self, *, clutter_scale: float | None = None, distractors: int | None = None,
                       random_textures: bool | None = None) -> Scenario:
        """The same scenario with a different clutter level, distractor count or textures."""
        changed = self
        if clutter_scale is not None:
            changed = replace(changed, clutter=tuple(Furniture(f.kind, round(f.count * clutter_scale))
                                                     for f in changed.clutter))
        if distractors is not None:
            changed = replace(changed, distractors=distractors)
        if random_textures is not None:
            changed = replace(changed, random_textures=random_textures)
        return changed


SCENARIOS: dict[str, Scenario] = {}


def register(scenario: Scenario) -> Scenario:
    if scenario.name in SCENARIOS:
        raise ValueError(f"scenario {scenario.name!r} is already registered")
    SCENARIOS[scenario.name] = scenario
    return scenario


def get(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        raise KeyError(f"unknown scenario {name!r}; known: {', '.join(sorted(SCENARIOS))}") from None


register(Scenario("room", "an empty room with randomised textures, colours and lighting"))
register(Scenario("city", "clutter: boxes, tables and shelves",
                  clutter=(Furniture("box", 8), Furniture("table", 3), Furniture("shelf", 3))))
register(Scenario("urban", "clutter plus distractor people who cross the view",
                  clutter=(Furniture("box", 6), Furniture("table", 2), Furniture("shelf", 2)),
                  distractors=2))
register(Scenario("office", "furniture, a door, a window and stairs-like obstacles", room=(8.0, 7.0),
                  clutter=(Furniture("desk", 4), Furniture("shelf", 2), Furniture("door", 1),
                           Furniture("window", 2), Furniture("steps", 1))))
