"""The robot core's shared pieces: statuses cut to their schema, and the arm's servos by id."""

from __future__ import annotations

from firmware_bridge.bus.messages import BaseStatus, DriverState, DriverStatus, LinkState
from robot_core.description import LOCOBOT_WX250S
from robot_core.status import fit_to_schema


def test_a_status_with_too_much_is_cut_to_its_schema_and_then_encodes() -> None:
    faults = tuple(f"fault {i}" for i in range(70))
    driver = fit_to_schema(DriverStatus(driver="arm", state=DriverState.DEGRADED, faults=faults,
                                        detail="x" * 600))
    assert driver.faults == faults[:64] and driver.detail == "x" * 512
    DriverStatus.decode(driver.encode())  # the schema accepts what is left
    base = fit_to_schema(BaseStatus(link=LinkState.ALIVE, firmware_version="1" * 40, faults=faults))
    assert len(base.faults) == 64 and base.firmware_version == "1" * 32
    BaseStatus.decode(base.encode())
    within = DriverStatus(driver="camera", state=DriverState.RUNNING, faults=("one",))
    assert fit_to_schema(within) is within  # nothing to cut: the same message


def test_the_arm_lists_every_servo_shadows_included() -> None:
    servos = LOCOBOT_WX250S.servos
    assert list(servos) == LOCOBOT_WX250S.all_servo_ids == sorted(servos)
    assert servos[2][0] == "shoulder" and servos[3][0] == "shoulder shadow"
    assert servos[3][1] is servos[2][1]  # a shadow is its master's model
    assert len(servos) == 11
