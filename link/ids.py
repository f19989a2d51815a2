"""The numbers the process shells dispatch on and compare against, so that they need no
pymavlink: message ids, component ids, a few enum values, and enum names for display.

A ground-station client's own messages (:func:`~link.messages.gcs_heartbeat`,
:func:`~link.messages.arm_command`) are in :mod:`link.messages`.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as ml

CONTROLLER_COMPONENT_ID: int = ml.MAV_COMP_ID_AUTOPILOT1
"""Component id of the controller: ground stations only take compid 1 as a vehicle."""
SIMULATOR_COMPONENT_ID: int = ml.MAV_COMP_ID_ONBOARD_COMPUTER
"""Suggested component id of the simulator process: not 1, so that QGC ignores it."""

# Message ids and enum values the shells need, so that they can dispatch without pymavlink.
ODOMETRY_ID: int = ml.MAVLINK_MSG_ID_ODOMETRY
HIL_ACTUATOR_CONTROLS_ID: int = ml.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
HEARTBEAT_ID: int = ml.MAVLINK_MSG_ID_HEARTBEAT
SYS_STATUS_ID: int = ml.MAVLINK_MSG_ID_SYS_STATUS
ATTITUDE_ID: int = ml.MAVLINK_MSG_ID_ATTITUDE
ATTITUDE_QUATERNION_ID: int = ml.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
LOCAL_POSITION_NED_ID: int = ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED
POSITION_TARGET_LOCAL_NED_ID: int = ml.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED
ATTITUDE_TARGET_ID: int = ml.MAVLINK_MSG_ID_ATTITUDE_TARGET
NAMED_VALUE_FLOAT_ID: int = ml.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT
DEBUG_FLOAT_ARRAY_ID: int = ml.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY
STATUSTEXT_ID: int = ml.MAVLINK_MSG_ID_STATUSTEXT
COMMAND_LONG_ID: int = ml.MAVLINK_MSG_ID_COMMAND_LONG
PARAM_SET_ID: int = ml.MAVLINK_MSG_ID_PARAM_SET
COMMAND_ACK_ID: int = ml.MAVLINK_MSG_ID_COMMAND_ACK
TIMESYNC_ID: int = ml.MAVLINK_MSG_ID_TIMESYNC
AUTOPILOT_VERSION_ID: int = ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION
GLOBAL_POSITION_INT_ID: int = ml.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
HOME_POSITION_ID: int = ml.MAVLINK_MSG_ID_HOME_POSITION
MAV_STATE_BOOT: int = ml.MAV_STATE_BOOT
MAV_STATE_STANDBY: int = ml.MAV_STATE_STANDBY
MAV_STATE_ACTIVE: int = ml.MAV_STATE_ACTIVE
MAV_STATE_CRITICAL: int = ml.MAV_STATE_CRITICAL
MAV_STATE_POWEROFF: int = ml.MAV_STATE_POWEROFF
MAV_STATE_FLIGHT_TERMINATION: int = ml.MAV_STATE_FLIGHT_TERMINATION
MAV_CMD_COMPONENT_ARM_DISARM: int = ml.MAV_CMD_COMPONENT_ARM_DISARM
MAV_RESULT_ACCEPTED: int = ml.MAV_RESULT_ACCEPTED
MAV_RESULT_DENIED: int = ml.MAV_RESULT_DENIED
MAV_MODE_FLAG_SAFETY_ARMED: int = ml.MAV_MODE_FLAG_SAFETY_ARMED
"""The armed bit of HEARTBEAT ``base_mode``."""


def enum_name(enum: str, value: int) -> str | None:
    """The name of ``value`` in the MAVLink enum ``enum`` (``"MAV_STATE"``, 3:
    ``"MAV_STATE_STANDBY"``), None when the dialect does not know it."""
    entry = ml.enums.get(enum, {}).get(value)
    return None if entry is None else str(entry.name)
