"""The LoCoBot in pybullet, built in code from the real dimensions (shared/reference/hardware.md):
a Kobuki body on two velocity-driven wheels and two casters, the camera mast with its pan/tilt
head, and the arm's links. The camera looks out of the tilt link with the D435 colour field of
view (69 x 42 degrees)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_core.description import LOCOBOT_WX250S
from robot_core.differential_drive import KOBUKI_WHEELS
from sim_twin.bodies import BuiltBody, Link, Shape, build
from sim_twin.bullet import BulletClient, p

BODY_RADIUS, BODY_HEIGHT, BODY_MASS = 0.178, 0.109, 2.4
WHEEL_WIDTH, WHEEL_Y = 0.021, 0.115
BODY_CENTRE_Z = KOBUKI_WHEELS.radius + 0.02 + BODY_HEIGHT / 2  # 2 cm ground clearance
CASTER_RADIUS = 0.017
CASTER_LIFT = 0.003
MAST_HEIGHT = 0.42
CAMERA_HEIGHT_OVER_BODY = MAST_HEIGHT + 0.05
WHEEL_FORCE = 5.0  # N m: enough to drive, small enough that an obstacle stops the base

_DARK, _WHITE, _GREY = (0.15, 0.15, 0.17, 1), (0.9, 0.9, 0.9, 1), (0.4, 0.4, 0.45, 1)
_ROT_X_90 = tuple(p.getQuaternionFromEuler((math.pi / 2, 0, 0)))


def _links() -> list[Link]:
    z_wheel = KOBUKI_WHEELS.radius - BODY_CENTRE_Z
    top = BODY_HEIGHT / 2
    links = [
        Link("base", None, Shape("cylinder", (BODY_RADIUS, BODY_HEIGHT), _DARK), BODY_MASS, (0, 0, 0)),
        Link("left_wheel", "base", Shape("cylinder", (KOBUKI_WHEELS.radius, WHEEL_WIDTH), _GREY), 0.1,
             (0, WHEEL_Y, z_wheel), "revolute", (0, 0, 1), _ROT_X_90),
        Link("right_wheel", "base", Shape("cylinder", (KOBUKI_WHEELS.radius, WHEEL_WIDTH), _GREY), 0.1,
             (0, -WHEEL_Y, z_wheel), "revolute", (0, 0, 1), _ROT_X_90),
        # The casters ride 3 mm above the floor, so the weight rests on the driven wheels (as on
        # the Kobuki, whose casters are sprung) and a caster only catches the body as it pitches.
        Link("front_caster", "base", Shape("sphere", (CASTER_RADIUS,), _GREY), 0.02,
             (0.13, 0, CASTER_RADIUS + CASTER_LIFT - BODY_CENTRE_Z)),
        Link("rear_caster", "base", Shape("sphere", (CASTER_RADIUS,), _GREY), 0.02,
             (-0.13, 0, CASTER_RADIUS + CASTER_LIFT - BODY_CENTRE_Z)),
        Link("mast", "base", Shape("box", (0.015, 0.015, MAST_HEIGHT / 2), _DARK, (0, 0, MAST_HEIGHT / 2),
                                   collide=False), 0.3, (-0.05, 0, top)),
        Link("pan", "mast", Shape("box", (0.02, 0.03, 0.015), _DARK, collide=False), 0.05,
             (0, 0, MAST_HEIGHT + 0.02), "revolute", (0, 0, 1)),
        Link("tilt", "pan", Shape("box", (0.0125, 0.045, 0.0125), _WHITE, (0.02, 0, 0), collide=False),
             0.05, (0, 0, 0.03), "revolute", (0, 1, 0)),
        # The arm: waist, shoulder, elbow, forearm roll, wrist angle, wrist rotate, gripper.
        Link("waist", "base", Shape("cylinder", (0.04, 0.04), _DARK, (0, 0, 0.02), collide=False), 0.2,
             (0.08, 0, top), "revolute", (0, 0, 1)),
        Link("shoulder", "waist", Shape("box", (0.02, 0.02, 0.125), _DARK, (0, 0, 0.125), collide=False),
             0.2, (0, 0, 0.05), "revolute", (0, 1, 0)),
        Link("elbow", "shoulder", Shape("box", (0.018, 0.018, 0.125), _DARK, (0, 0, 0.125), collide=False),
             0.15, (0, 0, 0.25), "revolute", (0, 1, 0)),
        Link("forearm_roll", "elbow", None, 0.05, (0, 0, 0.25), "revolute", (0, 0, 1)),
        Link("wrist_angle", "forearm_roll", Shape("box", (0.015, 0.015, 0.035), _DARK, (0, 0, 0.035),
                                                  collide=False), 0.05, (0, 0, 0.0), "revolute", (0, 1, 0)),
        Link("wrist_rotate", "wrist_angle", None, 0.03, (0, 0, 0.07), "revolute", (0, 0, 1)),
        Link("gripper", "wrist_rotate", Shape("box", (0.01, 0.03, 0.02), _GREY, (0, 0, 0.02), collide=False),
             0.03, (0, 0, 0.0), "revolute", (0, 0, 1)),
    ]
    return links


@dataclass(frozen=True)
class CameraPose:
    eye: np.ndarray
    forward: np.ndarray
    up: np.ndarray


class LoCoBotModel:
    """The simulated robot: wheel velocities and joint targets in; poses, wheel angles out."""

    JOINTS = LOCOBOT_WX250S.names  # waist ... gripper, pan, tilt: the driver's joint names

    def __init__(self, client: BulletClient, position: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0):
        self.client = client
        self.body: BuiltBody = build(client, _links(), (position[0], position[1], BODY_CENTRE_Z),
                                     tuple(p.getQuaternionFromEuler((0, 0, yaw))))
        self.id = self.body.id
        for caster in ("front_caster", "rear_caster"):
            client.changeDynamics(self.id, self.body.links[caster], lateralFriction=0.0,
                                  spinningFriction=0.0, rollingFriction=0.0)
        for wheel in ("left_wheel", "right_wheel"):
            client.changeDynamics(self.id, self.body.links[wheel], lateralFriction=1.2)
        self.set_wheel_speeds(0.0, 0.0)
        self.joint_targets = dict.fromkeys(self.JOINTS, 0.0)
        sleep = {j.name: j.sleep_rad for j in LOCOBOT_WX250S.joints}
        for name, angle in sleep.items():
            client.resetJointState(self.id, self.body.links[name], angle)
        self.set_joint_targets(sleep)

    def set_wheel_speeds(self, left_m_s: float, right_m_s: float) -> None:
        # The wheels' joint axes point along the body's y after the x rotation, so positive joint
        # velocity turns a wheel backwards: drive them with the opposite sign.
        for wheel, speed in (("left_wheel", left_m_s), ("right_wheel", right_m_s)):
            self.client.setJointMotorControl2(self.id, self.body.links[wheel], p.VELOCITY_CONTROL,
                                              targetVelocity=-speed / KOBUKI_WHEELS.radius, force=WHEEL_FORCE)

    def drive(self, linear: float, angular: float) -> None:
        """Body velocity (m/s, rad/s), as the Kobuki's firmware turns it into wheel speeds."""
        self.set_wheel_speeds(*KOBUKI_WHEELS.rim_speeds(linear, angular))

    def wheel_angles(self) -> tuple[float, float]:
        """Cumulative wheel rotation, forward positive (what the encoders count)."""
        left = self.client.getJointState(self.id, self.body.links["left_wheel"])[0]
        right = self.client.getJointState(self.id, self.body.links["right_wheel"])[0]
        return -left, -right

    def set_joint_targets(self, targets: dict[str, float]) -> None:
        self.joint_targets.update(targets)
        for name, angle in targets.items():
            self.client.setJointMotorControl2(self.id, self.body.links[name], p.POSITION_CONTROL,
                                              targetPosition=angle, force=5.0, maxVelocity=math.pi)

    def joint_states(self) -> tuple[list[float], list[float]]:
        states = [self.client.getJointState(self.id, self.body.links[n]) for n in self.JOINTS]
        return [s[0] for s in states], [s[1] for s in states]

    def pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the base on the floor."""
        position, orientation = self.client.getBasePositionAndOrientation(self.id)
        return position[0], position[1], p.getEulerFromQuaternion(orientation)[2]

    def velocity(self) -> tuple[float, float]:
        """(forward m/s, yaw rate rad/s) in the body frame."""
        linear, angular = self.client.getBaseVelocity(self.id)
        _, _, yaw = self.pose()
        return linear[0] * math.cos(yaw) + linear[1] * math.sin(yaw), angular[2]

    def camera_pose(self) -> CameraPose:
        state = self.client.getLinkState(self.id, self.body.links["tilt"], computeForwardKinematics=True)
        position, orientation = np.array(state[4]), state[5]
        matrix = np.array(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        forward, up = matrix[:, 0], matrix[:, 2]
        return CameraPose(position + 0.04 * forward, forward, up)
