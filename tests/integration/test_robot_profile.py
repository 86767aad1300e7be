"""The robot profile against a real router process: `ease certs` makes the files, `ease router`
enforces them (mutual TLS, passwords, access control, default deny), nodes in their own processes
join with their identities; refused sessions and publications are explained; a restarted router
is rejoined without restarting anyone."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from drive_configs import emulated_config
from peers import Peer, start_router_process
from waiting import publish_for, wait_for

from ease_cli.options import bus_options, load_config
from firmware_bridge.bus import certificates, security
from firmware_bridge.bus.messages import EmergencyStop, VelocityCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.profiles import Credentials, ProfileError, SessionProfile, free_port
from firmware_bridge.bus.topics import Topic, spec

SUPPORT = Path(__file__).resolve().parents[1] / "support"


def _ease(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ease_cli.main", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def robot_files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    folder, port = tmp_path_factory.mktemp("robot") / "certs", free_port()
    done = _ease("certs", "--out", str(folder), "--passwords", "--router-port", str(port))
    assert done.returncode == 0, done.stderr
    return folder, port


def profile_of(folder: Path) -> Callable[[str], SessionProfile]:
    def load(identity: str) -> SessionProfile:
        path = folder / f"{identity}.toml"
        args = type("Args", (), {"config": path, "robot": None, "profile": None, "port": None})()
        return bus_options(args, load_config(path)).session_profile()  # type: ignore[arg-type]
    return load


@pytest.fixture
def start_router(robot_files: tuple[Path, int]) -> Iterator[Callable[[], Peer]]:
    folder, _ = robot_files
    started: list[Peer] = []

    def start() -> Peer:
        router = start_router_process(folder / "router.toml")
        started.append(router)
        return router

    yield start
    for router in started:
        router.stop()


def put_around_its_node(node: Node, topic: Topic, payload: bytes, times: int) -> None:
    """Put `payload` on `topic` with Zenoh itself, past the node's own access check (as a
    hostile client would): only the router's access control can stop it."""
    raw = node.session.declare_publisher(spec(topic).key("locobot"))
    time.sleep(1.0)  # the router must know the publisher before its puts count
    for _ in range(times):
        raw.put(payload)
        time.sleep(0.02)


def peer(folder: Path, mode: str, identity: str, *args: str) -> Peer:
    command = [sys.executable, str(SUPPORT / "peer.py"), mode, "--port", "1", "--config",
               str(folder / f"{identity}.toml"), *args]
    return Peer(command, {**os.environ, "PYTHONUNBUFFERED": "1"})


def test_ease_certs_issues_what_each_side_needs(robot_files: tuple[Path, int]) -> None:
    folder, port = robot_files
    for identity in security.Identity:
        cert = folder / f"{identity}.pem"
        key = folder / f"{identity}.key"
        assert certificates.problems(cert, key, folder / "ca.pem", identity.value) == []
        assert certificates.common_name(certificates.load_certificate(cert)) == identity.value
        assert (folder / f"{identity}.key").stat().st_mode & 0o077 == 0  # private keys: owner only
        assert (folder / f"{identity}.password").stat().st_mode & 0o077 == 0
        loaded = profile_of(folder)(identity.value)
        assert loaded.name == "robot" and loaded.identity == identity.value
        assert loaded.router == f"tls/127.0.0.1:{port}"
    assert certificates.problems(folder / "router.pem", folder / "router.key", folder / "ca.pem") == []
    users = dict(line.split(":", 1) for line in (folder / "users.txt").read_text().split())
    assert set(users) == set(security.Identity) and len(set(users.values())) == len(users)
    assert load_config(folder / "router.toml")["router"]["users_file"] == "users.txt"
    assert load_config(folder / "router.toml")["bus"]["robot"] == "locobot"  # the keys its table covers
    again = _ease("certs", "--out", str(folder))
    assert again.returncode == 2 and "already holds a CA" in again.stderr  # never overwritten silently


def test_the_access_table_follows_the_registry_and_denies_by_default() -> None:
    table = security.access_control("locobot", by_username=True, by_certificate=True)
    assert table["default_permission"] == "deny" and table["enabled"] is True
    rules = {rule["id"]: rule for rule in table["rules"]}
    assert spec(Topic.BASE_CMD_VEL).key("locobot") in rules["publish-agent"]["key_exprs"]
    assert spec(Topic.BASE_CMD_VEL).key("locobot") not in rules["publish-drivers"]["key_exprs"]
    assert spec(Topic.BASE_ODOMETRY).key("locobot") in rules["publish-drivers"]["key_exprs"]
    assert "publish-viewer" not in rules  # a viewer only listens
    viewer = next(p for p in table["policies"] if p["subjects"] == ["viewer"])
    assert viewer["rules"] == ["listen", "receive", "hear-tokens", "announce-viewer"]
    # Liveliness: only a node's own identity may declare its token (no viewer posing as a driver).
    assert "liveliness_token" not in rules["listen"]["messages"]
    assert rules["announce-drivers"]["key_exprs"] == [f"locobot/node/{n}" for n in security.NODES[
        security.Identity.DRIVERS]]
    assert "locobot/node/base_driver" not in rules["announce-viewer"]["key_exprs"]
    assert security.may_publish("operator", Topic.SAFETY_ESTOP) and not security.may_publish("operator",
                                                                                            Topic.BASE_CMD_VEL)
    assert not security.may_publish("nobody", Topic.AGENT_STATUS)
    # The agent may engage the emergency stop, never release it; only a person may.
    assert security.may_publish("agent", Topic.SAFETY_ESTOP)
    assert security.allowed_publishers(Topic.SAFETY_ESTOP_RELEASE) == {security.Identity.OPERATOR}


@pytest.mark.timeout(180)
def test_only_the_operator_releases_the_emergency_stop(robot_files: tuple[Path, int],
                                                        start_router: Callable[[], Peer]) -> None:
    folder, _ = robot_files
    start_router()
    release = EmergencyStop(engaged=False, source="operator").encode()
    with Node("base_driver", profile=profile_of(folder)("drivers")) as drivers:
        heard = drivers.subscribe(Topic.SAFETY_ESTOP_RELEASE, capacity=64)
        with Node("agent", profile=profile_of(folder)("agent")) as agent:
            with pytest.raises(security.AccessDenied, match="only for operator"):
                agent.publisher(Topic.SAFETY_ESTOP_RELEASE)
            # Around its node, posing as the operator in the payload: the router drops it.
            put_around_its_node(agent, Topic.SAFETY_ESTOP_RELEASE, release, 10)
            assert heard.recv(1.5) is None
        with Node("operator", profile=profile_of(folder)("operator")) as operator:
            publisher = operator.publisher(Topic.SAFETY_ESTOP_RELEASE)
            time.sleep(1.0)
            publisher.publish(EmergencyStop(engaged=False, source="operator"))
            item = heard.recv(5.0)
            assert item is not None and item.message.source == "operator"


@pytest.mark.timeout(180)
def test_only_the_agent_drives_and_a_viewer_only_listens(robot_files: tuple[Path, int],
                                                         start_router: Callable[[], Peer]) -> None:
    folder, _ = robot_files
    start_router()
    driver = peer(folder, "subscribe", "drivers", "--topics", "base/cmd_vel", "--duration", "60")
    agent = None
    try:
        driver.wait_ready()
        agent = peer(folder, "publish", "agent", "--topics", "base/cmd_vel", "--rate", "20",
                     "--duration", "2", "--delay", "0.5")
        assert agent.process.wait(60) == 0, agent.stderr_text()
        assert wait_for(lambda: len(driver.lines) > 1, 10), driver.stderr_text()
        from_agent = len(driver.lines) - 1
        assert from_agent >= 20
        # A viewer's publisher is refused before it is declared, with who may publish instead ...
        refused = peer(folder, "publish", "viewer", "--topics", "base/cmd_vel", "--duration", "1")
        assert refused.process.wait(60) != 0
        assert "may not publish base/cmd_vel" in refused.stderr_text() and "agent" in refused.stderr_text()
        # ... and a viewer that goes around it to Zenoh itself is dropped by the router, while it
        # still receives everything it subscribes to.
        with Node("viewer", profile=profile_of(folder)("viewer")) as viewer:
            listening = viewer.subscribe(Topic.BASE_CMD_VEL)
            command = VelocityCommand(linear_x=0.3, angular_z=0.0, source="intruder").encode()
            put_around_its_node(viewer, Topic.BASE_CMD_VEL, command, 20)
            time.sleep(1.0)
            assert len(driver.lines) - 1 == from_agent  # nothing of the viewer's reached the driver
            assert driver.process.poll() is None  # (and the driver is still there to receive)
            with Node("ease_agent", profile=profile_of(folder)("agent")) as agent_node:
                publisher = agent_node.publisher(Topic.BASE_CMD_VEL)
                time.sleep(1.0)
                publisher.publish(VelocityCommand(linear_x=0.1, angular_z=0.0, source="ease_agent"))
                assert listening.recv(5.0) is not None  # the viewer hears the agent
                assert wait_for(lambda: len(driver.lines) - 1 == from_agent + 1, 5)  # and so does the driver
        # The drivers' identity may not command the base either, even going around its node.
        with Node("base_driver", profile=profile_of(folder)("drivers")) as drivers:
            with pytest.raises(security.AccessDenied, match="only for agent"):
                drivers.publisher(Topic.BASE_CMD_VEL)
            put_around_its_node(drivers, Topic.BASE_CMD_VEL, command, 20)
            time.sleep(1.0)
            assert len(driver.lines) - 1 == from_agent + 1
    finally:
        driver.stop()
        if agent is not None:
            agent.stop()
    assert all(json.loads(line)["topic"] == "base/cmd_vel" for line in driver.lines[1:])


@pytest.mark.timeout(180)
def test_refused_sessions_say_why(robot_files: tuple[Path, int], start_router: Callable[[], Peer],
                                  tmp_path: Path) -> None:
    folder, port = robot_files
    agent = profile_of(folder)("agent")
    assert agent.credentials is not None
    endpoint = f"tls/127.0.0.1:{port}"
    # No router yet.
    with pytest.raises(ProfileError, match="no router answers at"):
        Node("ease_agent", profile=agent)
    start_router()
    # A wrong password.
    wrong = tmp_path / "wrong.password"
    wrong.write_text("not-it\n")
    creds = agent.credentials
    with pytest.raises(ProfileError, match=r"the password in .*wrong.password is not the one"):
        Node("ease_agent", profile=SessionProfile(name="robot", router=endpoint, credentials=Credentials(
            "agent", creds.ca, creds.certificate, creds.private_key, wrong)))
    # A certificate the robot's CA did not sign.
    stranger = tmp_path / "stranger"
    stranger.mkdir()
    other_ca = certificates.create_authority(stranger, "elsewhere")
    alien = certificates.issue(other_ca, stranger, "agent")
    with pytest.raises(ProfileError, match="not by the robot's CA"):
        Node("ease_agent", profile=SessionProfile(name="robot", router=endpoint, credentials=Credentials(
            "agent", creds.ca, alien.certificate, alien.private_key, creds.password_file)))
    # A certificate that names another identity.
    with pytest.raises(ProfileError, match="names 'agent', but this node claims to be 'viewer'"):
        Node("viewer", profile=SessionProfile(name="robot", router=endpoint, credentials=Credentials(
            "viewer", creds.ca, creds.certificate, creds.private_key, folder / "viewer.password")))
    # And the command line says the same, without a traceback.
    done = _ease("echo", "base/cmd_vel", "--count", "1", "--config", str(folder / "agent.toml"),
                 "--timeout", "1")
    assert done.returncode == 1 and "no message on" in done.stderr, done.stderr  # joined; nothing came
    bad = folder / "agent-wrong-password.toml"  # beside the files it names, as a deployment keeps them
    bad.write_text((folder / "agent.toml").read_text().replace('"agent.password"', f'"{wrong}"'))
    refused = _ease("echo", "base/cmd_vel", "--count", "1", "--config", str(bad))
    assert refused.returncode == 2 and "is not the one the router's users file holds" in refused.stderr
    assert "Traceback" not in refused.stderr


def test_router_configs_that_cannot_work_are_refused_with_the_reason(tmp_path: Path) -> None:
    config = tmp_path / "router.toml"
    config.write_text('[router]\nlisten = ["tcp/127.0.0.1:7449"]\n')
    done = _ease("router", "--config", str(config))
    assert done.returncode == 2 and "would not know who connects" in done.stderr
    config.write_text('[router]\nlisten = ["tls/127.0.0.1:7449"]\n')
    done = _ease("router", "--config", str(config))
    assert done.returncode == 2 and "needs ca, certificate and private_key" in done.stderr
    (tmp_path / "users.txt").write_text("agent:secret\nrobber:x\n")
    config.write_text('[router]\nlisten = ["tcp/127.0.0.1:7449"]\nusers_file = "users.txt"\n')
    done = _ease("router", "--config", str(config))
    assert done.returncode == 2 and "unknown identities ['robber']" in done.stderr
    config.write_text('[router]\nlisten = ["tls/127.0.0.1:7449", "tcp/127.0.0.1:7450"]\n'
                      'users_file = "users.txt"\nca = "ca.pem"\ncertificate = "router.pem"\n'
                      'private_key = "router.key"\n')
    done = _ease("router", "--config", str(config))
    assert done.returncode == 2 and "a tcp/ endpoint carries no certificate" in done.stderr


@pytest.mark.timeout(240)
def test_every_node_rejoins_a_restarted_router_without_a_restart_of_its_own(
        robot_files: tuple[Path, int], start_router: Callable[[], Peer]) -> None:
    folder, _ = robot_files
    router = start_router()
    driver = peer(folder, "subscribe", "drivers", "--topics", "base/cmd_vel", "--duration", "90")
    agent = peer(folder, "publish", "agent", "--topics", "base/cmd_vel", "--rate", "10", "--duration", "80")
    try:
        driver.wait_ready()
        agent.wait_ready()
        assert wait_for(lambda: len(driver.lines) > 10, 20), driver.stderr_text() + agent.stderr_text()
        router.process.kill()  # the robot's router dies ...
        router.process.wait(10)
        time.sleep(2.0)
        before = len(driver.lines)
        start_router()  # ... and comes back on the same port
        resumed = wait_for(lambda: len(driver.lines) > before + 10, 60)
        assert resumed, driver.stderr_text() + agent.stderr_text()
        seqs = [json.loads(line)["seq"] for line in driver.lines[before:]]
        assert seqs == sorted(seqs) and driver.process.poll() is None and agent.process.poll() is None
    finally:
        driver.stop()
        agent.stop()


def _bus_table(config: Path) -> str:
    """The [bus] table of an identity's config, its paths made absolute (as a deployment that
    copies a drivers config beside the certificates gets by keeping them relative)."""
    table = load_config(config)["bus"]
    for key in ("ca", "certificate", "private_key", "password_file"):
        table[key] = str(config.parent / table[key])
    return "[bus]\n" + "".join(f'{key} = "{value}"\n' for key, value in table.items())


@pytest.mark.timeout(240)
def test_ease_drive_on_the_robot_profile_serves_the_agent_and_refuses_a_viewer(
        robot_files: tuple[Path, int], start_router: Callable[[], Peer], tmp_path: Path) -> None:
    """docs/deployment.md's way to drive: the drivers' config with drivers.toml's [bus] table.
    Every driver process `ease drive` starts must join with the drivers identity."""
    folder, _ = robot_files
    start_router()
    config = emulated_config(tmp_path, "locobot.toml", _bus_table(folder / "drivers.toml"))
    drive = Peer([sys.executable, "-m", "ease_cli.main", "drive", "--config", str(config), "--quiet"],
                 {**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        with Node("agent", profile=profile_of(folder)("agent")) as agent:
            odometry = agent.subscribe(Topic.BASE_ODOMETRY, newest_only=True)
            joints = agent.subscribe(Topic.ARM_JOINT_STATES, newest_only=True)
            first = odometry.recv(timeout=90)
            assert first is not None, drive.stderr_text()[-3000:]
            assert joints.recv(timeout=30) is not None, drive.stderr_text()[-3000:]
            assert drive.process.poll() is None, drive.stderr_text()[-3000:]
            # A viewer that goes around its node's check to Zenoh itself: the router drops it.
            with Node("viewer", profile=profile_of(folder)("viewer")) as viewer:
                raw = viewer.session.declare_publisher(spec(Topic.BASE_CMD_VEL).key("locobot"))
                command = spec(Topic.BASE_CMD_VEL).encode(VelocityCommand(linear_x=0.2, angular_z=0.0))
                for _ in range(40):
                    raw.put(command)
                    time.sleep(0.05)
            still = odometry.recv(timeout=5)
            assert still is not None and abs(still.message.x - first.message.x) < 0.005
            # The agent may drive it (the positive control: the base was able to move).
            commands = agent.publisher(Topic.BASE_CMD_VEL)
            publish_for(commands, VelocityCommand(linear_x=0.2, angular_z=0.0), 2.0)
            moved = odometry.recv(timeout=5)
            assert moved is not None and moved.message.x - first.message.x > 0.05
    finally:
        # SIGTERM: `ease drive` stops its drivers and the emulator (a SIGKILL would orphan them).
        drive.terminate(60)
    assert drive.process.returncode == 0, drive.stderr_text()[-3000:]
    assert "Traceback" not in drive.stderr_text()
