"""The wire's float32, for the runs that fly without the link: the in-process simulation
(``hytrack sim --quantize-wire``) and the batch (:mod:`hytrack.batch`).

What the controller decodes of a state (ODOMETRY, :mod:`link.odometry`) and the vehicle of a
command (HIL_ACTUATOR_CONTROLS, :mod:`link.actuator_controls`), bit for bit, without bytes: the
functions of those modules, in one namespace.
"""

from __future__ import annotations

from link.actuator_controls import ActuatorScale, command_roundtrip, command_roundtrip_kernel
from link.odometry import state_roundtrip, state_roundtrip_kernel

__all__ = [
    "ActuatorScale",
    "command_roundtrip",
    "command_roundtrip_kernel",
    "state_roundtrip",
    "state_roundtrip_kernel",
]
