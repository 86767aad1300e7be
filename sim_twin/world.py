"""The twin's world: pybullet in DIRECT mode with the TinyRenderer, a room from a scenario, the
LoCoBot, the target person and any distractors. Everything random is drawn from one seed, so
an episode repeats exactly."""

from __future__ import annotations

import dataclasses
import math
import random
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from robot_core.description import D435_HFOV_DEG
from sim_twin import scenarios
from sim_twin.bodies import Link, Shape, build
from sim_twin.bullet import BulletClient, p, quiet_c_output
from sim_twin.crossers import Crosser
from sim_twin.people import ActionSpan, Clothes, Person, random_script, tracking_script
from sim_twin.robot_body import BODY_RADIUS, LoCoBotModel
from sim_twin.task.tracking import EXPECTED_DISTANCE_M, tracking_reward

PHYSICS_HZ = 240
#: The twin node's tick (`sim_twin.node`): the world is stepped, the base's safety ramp run and
#: the joint states published this often; everything else runs on multiples of simulated time.
#: Here, not in the node, so that what emulates the node's ramp (`evaluation/command_path.py`)
#: reads it without bringing the bus.
TICK_S = 0.01
#: How near (centre to centre, m) a walking person comes to the robot before stepping round it:
#: the Kobuki's radius, a person's half-width and a hand's breadth.
PERSON_CLEARANCE = 0.6


NEAR, FAR = 0.05, 30.0


@dataclass(frozen=True)
class WorldConfig:
    scenario: str | scenarios.Scenario = "room"  # a registered name, or one loaded from a file
    seed: int = 0
    width: int = 224
    height: int = 224
    clutter_scale: float | None = None
    distractors: int | None = None
    random_textures: bool | None = None
    #: Where the target starts, as a bearing from the robot's heading (rad, positive to the
    #: left) at the expected distance, or a (low, high) range to draw it from; None: straight
    #: ahead, jittered sideways.
    target_bearing: float | tuple[float, float] | None = None
    #: The target's repertoire of actions; None: all. ("stop", "wave") keeps it in one place.
    target_actions: tuple[str, ...] | None = None
    #: The way the target faces at the start (rad, world frame; the robot faces 0), or a tuple
    #: of headings to choose one from per episode (a curriculum: (pi/2, -pi/2) walks across the
    #: view either way); None: random.
    target_heading: float | tuple[float, ...] | None = None
    #: Patterned shirts (with the scenario's random textures); False: plain ones, for tests of
    #: perception tuned on plain clothes. Either way the rest of the world is the same.
    patterned_clothes: bool = True


@dataclass(frozen=True)
class Truth:
    """What only the twin knows about one moment (see `firmware_bridge` GroundTruth)."""

    time: float
    robot: tuple[float, float, float]
    target: tuple[float, float, float]
    distance: float
    bearing: float
    in_view: bool
    box: tuple[float, float, float, float] | None
    action: ActionSpan
    boundaries: list[float] = field(default_factory=list)

    @property
    def tracking_reward(self) -> float:
        return tracking_reward(self.distance, self.bearing)


class TwinWorld:
    def __init__(self, config: WorldConfig | None = None) -> None:
        self.config = config or WorldConfig()
        base = scenarios.resolve(self.config.scenario)
        self.scenario = base.with_overrides(clutter_scale=self.config.clutter_scale,
                                            distractors=self.config.distractors,
                                            random_textures=self.config.random_textures)
        self.rng = random.Random(self.config.seed)
        with quiet_c_output():  # pybullet prints "argv[0]=" on every connect
            self.client = BulletClient(connection_mode=p.DIRECT)
        self.client.setGravity(0, 0, -9.81)
        self.client.setTimeStep(1.0 / PHYSICS_HZ)
        self._textures = tempfile.TemporaryDirectory(prefix="ease-twin-")
        self.time = 0.0
        self._pending = 0.0  # simulated time asked for but not yet stepped (under one physics step)
        #: While True the people stand where they are and their scripts wait (`hold_people`).
        self.people_held = False
        self.held_s = 0.0  # simulated seconds the people were held: their scripts run this late
        self._occupied: list[tuple[float, float, float]] = []  # (x, y, radius) kept clear
        self.clutter_left_out = 0
        self._build_room()
        self.robot = LoCoBotModel(self.client, (0.0, 0.0), 0.0)
        self._occupied.append((0.0, 0.0, 0.6))
        # The target's own generator, seeded by the scenario's name and the seed alone: its script
        # does not change with the clutter or the distractors, and each scenario has its own.
        self.people_rng = random.Random(f"{self.scenario.name}/{self.config.seed}/target")
        self.target = self._add_target(self.people_rng)
        self._occupied.append((self.target.x, self.target.y, 1.2))
        # The first `similar_distractors` wear the target's clothes: a colour tracker's trap.
        similar = self.scenario.similar_distractors
        self.distractors = [
            self._add_distractor(start=(*self._free_spot(0.5), self.rng.uniform(-3.2, 3.2)),
                                 clothes=self.target.clothes if k < similar else None)
            for k in range(self.scenario.distractors)]
        # The first `crossing_distractors` walk through the robot's line of sight to the target,
        # on their own generator (their legs follow the robot, so they must not shift the rest).
        crossing = random.Random(f"{self.scenario.name}/{self.config.seed}/crossers")
        self.crossers = [Crosser(person, crossing, self.bounds)
                         for person in self.distractors[:self.scenario.crossing_distractors]]
        self.shirts: dict[int, int] = {}  # person body -> its shirt's texture
        self._dress(random.Random(f"{self.scenario.name}/{self.config.seed}/clothes"))
        self._build_clutter()
        self._light = self._draw_light()
        self._floor_ids = {self.floor}

    # -- building -------------------------------------------------------------------------

    def _texture(self, name: str, colours: int = 2) -> int:
        tile = self.rng.choice([8, 16, 32])
        palette = [tuple(self.rng.randint(40, 230) for _ in range(3)) for _ in range(colours)]
        image = np.zeros((128, 128, 3), np.uint8)
        for i in range(0, 128, tile):
            for j in range(0, 128, tile):
                image[i:i + tile, j:j + tile] = palette[((i + j) // tile) % colours]
        path = Path(self._textures.name) / f"{name}.png"
        cv2.imwrite(str(path), image)
        return self.client.loadTexture(str(path))

    def _dress(self, rng: random.Random) -> None:
        """Patterned shirts (stripes, bands or checks of two shades of the shirt's colour), drawn
        on their own generator so the room and the people stay as they were; a look-alike wears
        the target's pattern as it wears its colours."""
        if not (self.scenario.random_textures and self.config.patterned_clothes):
            return
        patterns: dict[Clothes, int] = {}
        for person in (self.target, *self.distractors):
            if person.clothes not in patterns:
                patterns[person.clothes] = self._shirt_texture(person.clothes[0], rng, len(patterns))
            # White: the texture alone colours the torso (the renderer multiplies the two).
            self.client.changeVisualShape(person.id, person.body.links["torso"], rgbaColor=(1, 1, 1, 1),
                                          textureUniqueId=patterns[person.clothes])
            self.shirts[person.id] = patterns[person.clothes]

    def _shirt_texture(self, shirt: tuple[float, float, float, float], rng: random.Random, index: int) -> int:
        base = np.array(shirt[:3]) * 255
        shade = rng.uniform(0.35, 0.7)
        other = base * shade if rng.random() < 0.5 else base + (255 - base) * shade  # darker or lighter
        band = rng.choice([4, 8, 16])
        rows, columns = np.mgrid[0:64, 0:64] // band
        kind = rng.choice(("stripes", "bands", "checks"))
        mask = {"stripes": rows % 2, "bands": columns % 2, "checks": (rows + columns) % 2}[kind].astype(bool)
        image = np.where(mask[..., None], other, base).astype(np.uint8)
        path = Path(self._textures.name) / f"shirt{index}.png"
        cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        return self.client.loadTexture(str(path))

    def _static_box(self, half: tuple[float, float, float], position: tuple[float, float, float],
                    rgba: tuple[float, float, float, float], yaw: float = 0.0, collide: bool = True) -> int:
        link = Link("box", None, Shape("box", half, rgba, collide=collide), 0.0, (0, 0, 0))
        body = build(self.client, [link], position, tuple(p.getQuaternionFromEuler((0, 0, yaw))))
        return body.id

    def _colour(self) -> tuple[float, float, float, float]:
        return (self.rng.uniform(0.2, 0.9), self.rng.uniform(0.2, 0.9), self.rng.uniform(0.2, 0.9), 1.0)

    def _build_room(self) -> None:
        sx, sy = self.scenario.room
        self.bounds = (-sx / 2 + 0.5, sx / 2 - 0.5, -sy / 2 + 0.5, sy / 2 - 0.5)
        grey = (0.6, 0.6, 0.6, 1.0)
        self.floor = self._static_box((sx / 2, sy / 2, 0.05), (0, 0, -0.05),
                                      self._colour() if self.scenario.random_textures else grey)
        h = self.scenario.wall_height
        self.walls = [
            self._static_box((sx / 2, 0.05, h / 2), (0, sy / 2, h / 2), grey),
            self._static_box((sx / 2, 0.05, h / 2), (0, -sy / 2, h / 2), grey),
            self._static_box((0.05, sy / 2, h / 2), (sx / 2, 0, h / 2), grey),
            self._static_box((0.05, sy / 2, h / 2), (-sx / 2, 0, h / 2), grey),
        ]
        if self.scenario.random_textures:
            self.client.changeVisualShape(self.floor, -1, textureUniqueId=self._texture("floor"))
            wall_texture = self._texture("wall", colours=2)
            for wall in self.walls:
                self.client.changeVisualShape(wall, -1, rgbaColor=self._colour(),
                                              textureUniqueId=wall_texture)

    def _free_spot(self, radius: float) -> tuple[float, float]:
        for _ in range(400):
            x = self.rng.uniform(self.bounds[0], self.bounds[1])
            y = self.rng.uniform(self.bounds[2], self.bounds[3])
            if all(math.hypot(x - ox, y - oy) > radius + orad for ox, oy, orad in self._occupied):
                self._occupied.append((x, y, radius))
                return x, y
        raise RuntimeError(f"no free spot of radius {radius} m left in scenario {self.scenario.name!r}")

    def _add_target(self, rng: random.Random) -> Person:
        """The watched person: by default on the scenario's tracking script, starting within its
        start bearing and distance; the world's options pin the start or the repertoire (tests,
        training curricula)."""
        motion = self.scenario.target
        bearing = self.config.target_bearing
        if bearing is None:
            bearing = math.radians(rng.uniform(-motion.start_bearing_deg, motion.start_bearing_deg))
            distance = rng.uniform(*motion.start_distance)
        else:
            bearing, distance = (rng.uniform(*bearing) if isinstance(bearing, tuple) else bearing), \
                EXPECTED_DISTANCE_M
        heading = rng.uniform(-math.pi, math.pi)
        if isinstance(self.config.target_heading, tuple):
            heading = float(rng.choice(self.config.target_heading))
        elif self.config.target_heading is not None:
            heading = self.config.target_heading
        start = (distance * math.cos(bearing), distance * math.sin(bearing), heading)
        if self.config.target_actions is not None:
            script = random_script(rng, self.scenario.episode_seconds, start, self.bounds,
                                   kinds=self.config.target_actions)
        else:
            script = tracking_script(rng, self.scenario.episode_seconds, start, self.bounds, motion)
        return Person(self.client, script, start, rng)

    def _add_distractor(self, start: tuple[float, float, float], clothes: Clothes | None = None) -> Person:
        """Another person, who only walks and turns (drawn from the world's generator, not the
        target's)."""
        kinds = ("walk", "walk", "turn_left", "turn_right")
        script = random_script(self.rng, self.scenario.episode_seconds, start, self.bounds, kinds=kinds)
        return Person(self.client, script, start, self.rng, clothes)

    def _build_clutter(self) -> None:
        sx, sy = self.scenario.room
        for item in self.scenario.clutter:
            for _ in range(item.count):
                if item.kind in ("door", "window"):
                    self._wall_feature(item.kind, sx, sy)
                    continue
                half = {"box": (0.25, 0.25, 0.25), "table": (0.6, 0.4, 0.38), "shelf": (0.2, 0.7, 0.9),
                        "desk": (0.7, 0.35, 0.37), "steps": (0.6, 0.5, 0.08)}[item.kind]
                try:
                    x, y = self._free_spot(math.hypot(half[0], half[1]) + 0.2)
                except RuntimeError:  # a crowded room: leave this piece out rather than fail
                    self.clutter_left_out += 1
                    continue
                yaw = self.rng.uniform(-math.pi, math.pi)
                if item.kind == "steps":  # three steps, each higher
                    for k in range(3):
                        self._static_box((half[0], half[1] - 0.15 * k, half[2] * (k + 1)),
                                         (x, y, half[2] * (k + 1)), self._colour(), yaw)
                else:
                    self._static_box(half, (x, y, half[2]), self._colour(), yaw)

    def _wall_feature(self, kind: str, sx: float, sy: float) -> None:
        along = self.rng.uniform(-sx / 2 + 1, sx / 2 - 1)
        side = self.rng.choice([-1, 1]) * (sy / 2 - 0.06)
        if kind == "door":
            self._static_box((0.45, 0.02, 1.0), (along, side, 1.0), (0.45, 0.3, 0.15, 1.0), collide=False)
        else:
            self._static_box((0.6, 0.02, 0.45), (along, side, 1.5), (0.6, 0.8, 0.95, 1.0), collide=False)

    def _draw_light(self) -> dict[str, object]:
        elevation = math.radians(self.rng.uniform(*self.scenario.light_elevation_deg))
        azimuth = self.rng.uniform(-math.pi, math.pi)
        return {"lightDirection": [math.cos(elevation) * math.cos(azimuth),
                                   math.cos(elevation) * math.sin(azimuth), math.sin(elevation)],
                "lightAmbientCoeff": self.rng.uniform(*self.scenario.light_ambient),
                "lightDiffuseCoeff": 0.5, "lightSpecularCoeff": 0.05}

    # -- running ---------------------------------------------------------------------------

    def step(self, dt: float) -> None:
        """Advance the world by `dt` seconds: actors along their scripts (unless `people_held`),
        then the physics."""
        self._pending += dt
        substeps = int(self._pending * PHYSICS_HZ + 1e-9)
        self._pending -= substeps / PHYSICS_HZ
        for _ in range(substeps):
            if self.people_held:
                self.held_s += 1.0 / PHYSICS_HZ
            else:
                x, y, _ = self.robot.pose()
                for crosser in self.crossers:
                    crosser.plan((x, y), (self.target.x, self.target.y))
                for person in (self.target, *self.distractors):
                    person.update(1.0 / PHYSICS_HZ, keep_clear=(x, y, PERSON_CLEARANCE))
            self.client.stepSimulation()
        self.time += substeps / PHYSICS_HZ

    def _matrices(self) -> tuple[list[float], list[float]]:
        camera = self.robot.camera_pose()
        view = self.client.computeViewMatrix(camera.eye.tolist(), (camera.eye + camera.forward).tolist(),
                                             camera.up.tolist())
        aspect = self.config.width / self.config.height
        vfov = math.degrees(2 * math.atan(math.tan(math.radians(D435_HFOV_DEG) / 2) / aspect))
        projection = self.client.computeProjectionMatrixFOV(vfov, aspect, NEAR, FAR)
        return view, projection

    def _capture(self, segmentation: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """One TinyRenderer call: the H x W x 3 RGB image, pybullet's raw H x W depth buffer and,
        if asked (it costs the renderer a pass), the H x W segmentation buffer."""
        view, projection = self._matrices()
        shape = (self.config.height, self.config.width)
        flags = {} if segmentation else {"flags": p.ER_NO_SEGMENTATION_MASK}  # pybullet's default: the mask
        _, _, rgba, buffer, mask = self.client.getCameraImage(
            self.config.width, self.config.height, view, projection, renderer=p.ER_TINY_RENDERER,
            **flags, **self._light)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(*shape, 4)[:, :, :3]
        labels = np.asarray(mask).reshape(shape) if segmentation else None
        return rgb, np.asarray(buffer).reshape(shape), labels

    def render(self) -> np.ndarray:
        """The camera image, H x W x 3 RGB."""
        return self._capture()[0]

    def render_with_depth(self) -> tuple[np.ndarray, np.ndarray]:
        """The camera image and, from the same render, its depth: a H x W float32 image of each
        pixel's distance along the optical axis in metres (the D435's depth stream, aligned to
        colour; what nothing hits reads FAR)."""
        rgb, buffer, _ = self._capture()
        # pybullet's depth buffer is OpenGL's, non-linear in [0, 1]: back to metres.
        depth = FAR * NEAR / (FAR - (FAR - NEAR) * buffer.astype(np.float64))
        return rgb, depth.astype(np.float32)

    def render_labelled(self) -> tuple[np.ndarray, np.ndarray]:
        """The camera image and, from the same render, a H x W bool mask of the pixels that show a
        person (the target or a distractor): labels for pretraining an encoder in the twin."""
        rgb, _, segmentation = self._capture(segmentation=True)
        assert segmentation is not None
        people = [person.id for person in (self.target, *self.distractors)]
        # The mask holds body id + (link index + 1) << 24; the low 24 bits are the body.
        bodies = segmentation.astype(np.int64) & ((1 << 24) - 1)
        mask = np.isin(bodies, people) & (segmentation >= 0)
        return rgb, mask

    def _project_box(self, low, high) -> tuple[float, float, float, float] | None:  # type: ignore[no-untyped-def]
        view, projection = self._matrices()
        v = np.array(view).reshape(4, 4).T
        pr = np.array(projection).reshape(4, 4).T
        corners = np.array([[x, y, z, 1.0] for x in (low[0], high[0]) for y in (low[1], high[1])
                            for z in (low[2], high[2])]).T
        clip = pr @ v @ corners
        if np.any(clip[3] <= NEAR):  # a corner behind the camera: treat as not cleanly in view
            in_front = clip[3] > NEAR
            if not in_front.any():
                return None
            clip = clip[:, in_front]
        ndc = clip[:2] / clip[3]
        xs = (ndc[0] + 1) / 2 * self.config.width
        ys = (1 - ndc[1]) / 2 * self.config.height
        box = (max(0.0, xs.min()), max(0.0, ys.min()), min(float(self.config.width), xs.max()),
               min(float(self.config.height), ys.max()))
        if box[0] >= box[2] or box[1] >= box[3]:
            return None
        return box

    def bearing_from_camera(self, x: float, y: float) -> tuple[float, float]:
        """The floor point (x, y)'s bearing from the camera's axis (rad, left positive) and its
        distance from the camera (m)."""
        camera = self.robot.camera_pose()
        dx, dy = x - camera.eye[0], y - camera.eye[1]
        axis = math.atan2(camera.forward[1], camera.forward[0])
        bearing = math.atan2(math.sin(math.atan2(dy, dx) - axis), math.cos(math.atan2(dy, dx) - axis))
        return bearing, math.hypot(dx, dy)

    def truth(self) -> Truth:
        x, y, yaw = self.robot.pose()
        target = (self.target.x, self.target.y, self.target.yaw)
        bearing, distance = self.bearing_from_camera(target[0], target[1])
        box = self._project_box(*self.target.aabb())
        in_view = box is not None and abs(bearing) < math.radians(D435_HFOV_DEG / 2 + 10)
        # The script's times in world time: a held script runs `held_s` late.
        span = self.target.current()
        return Truth(time=self.time, robot=(x, y, yaw), target=target, distance=distance,
                     bearing=bearing, in_view=in_view, box=box,
                     action=dataclasses.replace(span, start=span.start + self.held_s),
                     boundaries=[b + self.held_s for b in self.target.script.boundaries()])

    # -- the base's sensors -----------------------------------------------------------------

    def bumper(self) -> int:
        """Kobuki bumper bits from contacts on the body's front half (0x01 R, 0x02 C, 0x04 L)."""
        x, y, yaw = self.robot.pose()
        bits = 0
        for contact in self.client.getContactPoints(bodyA=self.robot.id, linkIndexA=-1):
            if contact[2] in self._floor_ids:
                continue
            px, py = contact[5][0] - x, contact[5][1] - y
            angle = math.atan2(math.sin(math.atan2(py, px) - yaw), math.cos(math.atan2(py, px) - yaw))
            if abs(angle) < math.radians(90):
                bits |= 0x04 if angle > math.radians(25) else 0x01 if angle < math.radians(-25) else 0x02
        return bits

    def cliff(self) -> int:
        """Kobuki cliff bits: no floor within 5 cm under the front, left or right sensor."""
        x, y, yaw = self.robot.pose()
        bits = 0
        for bit, angle in ((0x01, -0.6), (0x02, 0.0), (0x04, 0.6)):
            sx = x + (BODY_RADIUS - 0.03) * math.cos(yaw + angle)
            sy = y + (BODY_RADIUS - 0.03) * math.sin(yaw + angle)
            hit = self.client.rayTest((sx, sy, 0.05), (sx, sy, -0.05))[0]
            if hit[0] < 0:
                bits |= bit
        return bits

    def close(self) -> None:
        self.client.disconnect()
        self._textures.cleanup()
