"""Building multibodies from primitive shapes, link by link (no URDF files to keep in sync)."""

from __future__ import annotations

from dataclasses import dataclass, field

from sim_twin.bullet import BulletClient, p

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Shape:
    kind: str  # "box", "cylinder", "sphere", "capsule"
    size: tuple[float, ...]  # box: half extents; cylinder/capsule: (radius, length); sphere: (radius,)
    rgba: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.0)
    offset: Vec3 = (0.0, 0.0, 0.0)  # of the shape in its link's frame
    collide: bool = True


@dataclass(frozen=True)
class Link:
    name: str
    parent: str | None  # None: the base
    shape: Shape | None
    mass: float
    position: Vec3  # joint origin in the parent's frame
    joint: str = "fixed"  # "fixed", "revolute", "prismatic"
    axis: Vec3 = (0.0, 0.0, 1.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass
class BuiltBody:
    id: int
    links: dict[str, int] = field(default_factory=dict)  # name -> link index (-1 for the base)


_JOINTS = {"fixed": p.JOINT_FIXED, "revolute": p.JOINT_REVOLUTE, "prismatic": p.JOINT_PRISMATIC}


def _shapes(client: BulletClient, shape: Shape | None) -> tuple[int, int]:
    if shape is None:
        return -1, -1
    kwargs: dict[str, object]
    if shape.kind == "box":
        kwargs = {"halfExtents": shape.size}
        collision_kwargs = kwargs
    elif shape.kind == "sphere":
        kwargs = {"radius": shape.size[0]}
        collision_kwargs = kwargs
    else:
        kwargs = {"radius": shape.size[0], "length": shape.size[1]}
        collision_kwargs = {"radius": shape.size[0], "height": shape.size[1]}
    geometry = {"box": p.GEOM_BOX, "sphere": p.GEOM_SPHERE, "cylinder": p.GEOM_CYLINDER,
                "capsule": p.GEOM_CAPSULE}[shape.kind]
    visual = client.createVisualShape(geometry, rgbaColor=shape.rgba, visualFramePosition=shape.offset,
                                      **kwargs)
    collision = (client.createCollisionShape(geometry, collisionFramePosition=shape.offset,
                                             **collision_kwargs) if shape.collide else -1)
    return collision, visual


def build(client: BulletClient, links: list[Link], base_position: Vec3,
          base_orientation: tuple[float, float, float, float] = (0, 0, 0, 1)) -> BuiltBody:
    """One multibody: `links[0]` is the base, the rest in parent-before-child order."""
    base, rest = links[0], links[1:]
    index = {base.name: 0}
    for i, link in enumerate(rest, start=1):
        index[link.name] = i
    base_collision, base_visual = _shapes(client, base.shape)
    shapes = [_shapes(client, link.shape) for link in rest]
    body = client.createMultiBody(
        baseMass=base.mass, baseCollisionShapeIndex=base_collision, baseVisualShapeIndex=base_visual,
        basePosition=base_position, baseOrientation=base_orientation,
        linkMasses=[link.mass for link in rest],
        linkCollisionShapeIndices=[s[0] for s in shapes],
        linkVisualShapeIndices=[s[1] for s in shapes],
        linkPositions=[link.position for link in rest],
        linkOrientations=[link.orientation for link in rest],
        linkInertialFramePositions=[(0, 0, 0)] * len(rest),
        linkInertialFrameOrientations=[(0, 0, 0, 1)] * len(rest),
        linkParentIndices=[index[link.parent] if link.parent else 0 for link in rest],  # type: ignore[index]
        linkJointTypes=[_JOINTS[link.joint] for link in rest],
        linkJointAxis=[link.axis for link in rest],
    )
    built = BuiltBody(body, {base.name: -1})
    for i, link in enumerate(rest):
        built.links[link.name] = i
        if link.mass > 0 and (link.shape is None or not link.shape.collide):
            # pybullet takes inertia from the collision shape; without one a link has none and
            # its joint cannot be driven. Give it that of a small solid.
            client.changeDynamics(body, i, localInertiaDiagonal=[link.mass * 1e-3] * 3)
    return built
