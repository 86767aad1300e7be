"""The devices answering: the Kobuki with its versions, the Dynamixel bus against the robot
description, the camera at its configured size and rate, the CANopen wheel drives."""

from __future__ import annotations

import time

from drivers.doctor.findings import Finding, Verdict, failed, passed
from drivers.doctor.serial_port import open_port
from drivers.locobot.base_kobuki import firmware_problem, identify_kobuki
from drivers.locobot.config import (
    DYNAMIXEL_BAUD_RATES,
    DYNAMIXEL_UDEV_HINT,
    KOBUKI_UDEV_HINT,
    ArmConfig,
    CameraConfig,
    CanopenBaseConfig,
    KobukiBaseConfig,
)
from firmware_bridge.links.serial import SerialConfig, SerialLink, SerialLinkError
from firmware_bridge.protocols import dynamixel as d
from firmware_bridge.protocols import kobuki as k
from firmware_bridge.protocols.dynamixel.control_table import ServoModel
from robot_core.description import ARMS


def kobuki(config: KobukiBaseConfig) -> list[Finding]:
    port, link = open_port("kobuki port", SerialConfig(config.port, config.baud, udev_hint=KOBUKI_UDEV_HINT))
    if link is None:
        return [port, Finding("kobuki", Verdict.SKIP, "its port did not open")]
    with link:
        identity = identify_kobuki(link, k.Parser())
    if identity.firmware is None:
        return [port, failed("kobuki", f"no answer on {config.port} at {config.baud} baud",
                             "switch the base on (the power switch on its side) and check that this "
                             "is the Kobuki's port (docs/hardware.md, the udev rule)")]
    found = (f"firmware {identity.firmware}, hardware {identity.hardware or '?'}, "
             f"serial {identity.unique_id or '?'}")
    problem = firmware_problem(identity.firmware, config.port)
    if problem:
        return [port, failed("kobuki", f"{found}: {problem}", "update the base's firmware")]
    return [port, passed("kobuki", found)]


def _ping_all(link: SerialLink, ids: list[int], latency_timer_ms: float) -> dict[int, d.PingResult]:
    return d.DynamixelBus(link, retries=0, latency_timer_ms=latency_timer_ms).ping_each(ids)


def _other_rate(config: ArmConfig, ids: list[int]) -> int | None:
    """The first other rate at which any of the servos answers (for a wrong configured baud)."""
    for rate in DYNAMIXEL_BAUD_RATES:
        if rate == config.baud:
            continue
        try:
            with SerialLink(SerialConfig(config.port, rate)) as link:
                if _ping_all(link, ids[:2], config.latency_timer_ms):
                    return rate
        except SerialLinkError:
            return None
    return None


def _model_name(number: int) -> str:
    try:
        return ServoModel(number).name
    except ValueError:
        return f"model {number}"


def dynamixel(config: ArmConfig) -> list[Finding]:
    port, link = open_port("dynamixel port",
                           SerialConfig(config.port, config.baud, udev_hint=DYNAMIXEL_UDEV_HINT))
    if link is None:
        return [port, Finding("dynamixel servos", Verdict.SKIP, "their port did not open")]
    arm = ARMS[config.model]
    servos = arm.servos
    expected = {servo_id: model for servo_id, (_, model) in servos.items()}
    scan = sorted(set(range(0, 21)) | set(expected))  # the ids a LoCoBot's bus could carry, and more
    with link:
        answered = _ping_all(link, scan, config.latency_timer_ms)
    if not answered:
        rate = _other_rate(config, list(expected))
        fix = (f"the servos answer at {rate} baud: set [arm] baud = {rate}" if rate else
               "power the arm (its 12 V supply) and check the U2D2's cable; if the servos were set to "
               "another rate, scan with DYNAMIXEL Wizard")
        return [port, failed("dynamixel servos",
                             f"no servo answered at {config.baud} baud on {config.port}", fix)]
    missing = sorted(set(expected) - set(answered))
    extra = sorted(set(answered) - set(expected))
    wrong = {i: r for i, r in answered.items() if i in expected and r.model_number != int(expected[i])}
    listed = ", ".join(f"{i}: {_model_name(r.model_number)} fw {r.firmware_version}"
                       for i, r in sorted(answered.items()))
    problems, fixes = [], []
    if missing:
        problems.append("missing id(s) " + ", ".join(f"{i} ({servos[i][0]})" for i in missing))
        fixes.append("check the daisy-chain cable to the missing servo(s) and their ids (DYNAMIXEL Wizard)")
    if extra:
        problems.append(f"id(s) {', '.join(map(str, extra))} not in {arm.name}'s description")
        fixes.append(f"give the extra servo(s) the ids of {arm.name}, or set [arm] model to the arm you have")
    if wrong:
        problems.append("; ".join(f"id {i} is {_model_name(r.model_number)}, {arm.name} has "
                                  f"{expected[i].name}" for i, r in wrong.items()))
        fixes.append("set [arm] model to the arm you have")
    if problems:
        return [port, failed("dynamixel servos", f"{'; '.join(problems)} (found {listed})", "; ".join(fixes))]
    return [port, passed("dynamixel servos",
                         f"{len(answered)} of {len(expected)} as {arm.name} describes: {listed}")]


def camera(config: CameraConfig, frames: int = 10) -> list[Finding]:
    import cv2

    capture = cv2.VideoCapture(config.source)
    try:
        if not capture.isOpened():
            return [failed("camera", f"{config.source!r} did not open",
                           "plug the camera in (its /dev/video index or path in [camera] source); for a "
                           "RealSense, check `v4l2-ctl --list-devices`")]
        capture.set(cv2.CAP_PROP_FRAME_WIDTH, config.width)
        capture.set(cv2.CAP_PROP_FRAME_HEIGHT, config.height)
        capture.set(cv2.CAP_PROP_FPS, config.fps)
        started, shapes = time.monotonic(), []
        for _ in range(frames):
            ok, frame = capture.read()
            if not ok:
                break
            shapes.append(frame.shape[:2])
        elapsed = time.monotonic() - started
        reported_fps = capture.get(cv2.CAP_PROP_FPS)
    finally:
        capture.release()
    if not shapes:
        return [failed("camera", f"{config.source!r} opened but gave no frame",
                       "another process may hold the camera, or it needs more USB bandwidth (a USB 3 port)")]
    height, width = shapes[-1]
    # Said where it is checked: the agent uses `camera/depth` where frames come with it, and this
    # driver (OpenCV) streams colour alone, so on the robot the agent steers by the image alone.
    found = (f"{config.source!r}: {width}x{height}, {len(shapes)} frames in {elapsed:.2f} s, "
             f"reports {reported_fps:g} fps; colour only (the camera driver publishes no camera/depth: "
             "the agent steers by the image alone)")
    if (width, height) != (config.width, config.height):
        return [Finding("camera", Verdict.WARN, found,
                        f"the camera gives {width}x{height}, not the configured "
                        f"{config.width}x{config.height}: set [camera] width and height to what it gives")]
    return [passed("camera", found)]


def canopen(config: CanopenBaseConfig, timeout_s: float = 2.0) -> list[Finding]:
    from firmware_bridge.links.can import CanConfig, CanLinkError, open_network
    from firmware_bridge.protocols import cia402

    try:
        network = open_network(CanConfig(config.interface, config.channel))
    except CanLinkError as exc:
        return [failed("can interface", str(exc),
                       f"bring the interface up: "
                       f"sudo ip link set {config.channel} up type can bitrate 1000000")]
    findings = [passed("can interface", f"{config.interface} {config.channel} open")]
    try:
        for name, node_id in (("left", config.left_node), ("right", config.right_node)):
            # Asked over SDO, not by waiting for a heartbeat: a drive produces none until its host
            # sets the heartbeat time (the driver does, at start).
            node = network.add_node(node_id, cia402.wheel_drive_dictionary())
            node.sdo.RESPONSE_TIMEOUT = timeout_s
            check = f"can node {node_id} ({name} wheel)"
            try:
                device_type = int(node.sdo[cia402.DEVICE_TYPE].raw)
                state = cia402.state_of(int(node.sdo[cia402.STATUSWORD].raw))
            except Exception as exc:  # canopen's SdoCommunicationError, or an abort
                findings.append(failed(check,
                                       f"no SDO answer within {timeout_s:g} s ({type(exc).__name__})",
                                       "power the drive, check its node id and the bus termination "
                                       "(120 ohm at each end)"))
                continue
            profile = device_type & 0xFFFF
            if profile != 402:
                findings.append(failed(check, f"device profile {profile}, not CiA 402 "
                                              f"(device type 0x{device_type:08x})",
                                       "check the node id: this is not a drive"))
            else:
                findings.append(passed(check, f"CiA 402 drive, state {state}"))
    finally:
        network.disconnect()
    return findings
