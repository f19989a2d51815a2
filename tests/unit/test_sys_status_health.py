"""SYS_STATUS sensor bits as MAVSDK's ``Telemetry.health()`` reads them.

MAVSDK counts a check as passed when its bit is present, enabled and healthy. It maps
``MAV_SYS_STATUS_SENSOR_GPS`` to ``is_local_position_ok`` and ``is_global_position_ok``,
``MAV_SYS_STATUS_SENSOR_3D_MAG`` to ``is_magnetometer_calibration_ok`` and
``MAV_SYS_STATUS_PREARM_CHECK`` to ``is_armable``; scripts written for PX4 wait for these
before they arm (tests/integration/test_mavsdk.py checks them against MAVSDK itself).
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as ml

from link import messages
from link.codec import Codec

MAVSDK_HEALTH_BITS = {
    "is_gyrometer_calibration_ok": ml.MAV_SYS_STATUS_SENSOR_3D_GYRO,
    "is_accelerometer_calibration_ok": ml.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    "is_magnetometer_calibration_ok": ml.MAV_SYS_STATUS_SENSOR_3D_MAG,
    "is_local_position_ok": ml.MAV_SYS_STATUS_SENSOR_GPS,
    "is_global_position_ok": ml.MAV_SYS_STATUS_SENSOR_GPS,
    "is_armable": ml.MAV_SYS_STATUS_PREARM_CHECK,
}


def passed(msg: ml.MAVLink_sys_status_message, bit: int) -> bool:
    return bool(
        msg.onboard_control_sensors_present
        & msg.onboard_control_sensors_enabled
        & msg.onboard_control_sensors_health
        & bit
    )


def decoded(healthy: bool) -> ml.MAVLink_sys_status_message:
    frame = Codec(1, 1).pack(messages.sys_status(healthy=healthy))
    (msg,) = ml.MAVLink(None).parse_buffer(frame)
    return msg


@pytest.mark.parametrize("check", sorted(MAVSDK_HEALTH_BITS))
def test_every_mavsdk_health_check_passes_while_states_arrive(check: str) -> None:
    assert passed(decoded(healthy=True), MAVSDK_HEALTH_BITS[check])


@pytest.mark.parametrize(
    "check", ["is_armable", "is_global_position_ok", "is_gyrometer_calibration_ok"]
)
def test_state_checks_and_arming_fail_without_vehicle_states(check: str) -> None:
    msg = decoded(healthy=False)
    bit = MAVSDK_HEALTH_BITS[check]
    assert msg.onboard_control_sensors_present & bit  # still there, only unhealthy
    assert not passed(msg, bit)


def test_control_bits_stay_healthy_without_vehicle_states() -> None:
    msg = decoded(healthy=False)
    assert passed(msg, ml.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
    assert msg.onboard_control_sensors_health & ml.MAV_SYS_STATUS_GEOFENCE
