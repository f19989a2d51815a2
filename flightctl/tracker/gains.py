"""The numbers one tracker step needs, as a compiled-kernel argument.

:class:`flightctl.params.TrackerParams` validates a configuration and builds a
:class:`Gains`; kernels read it by field name.
"""

from __future__ import annotations

from typing import NamedTuple

from flightctl.vec3 import Mat3

JUMP_RULE_PAPER = 0
"""Jump rule (A): the paper's abstract form, ``omega1`` held across the jump (NOTES.md)."""
JUMP_RULE_MEASURED = 1
"""Jump rule (B): ``V2`` of the measured state for both ``h`` (NOTES.md)."""


class Gains(NamedTuple):
    """Tracker gains and the vehicle model the torque law inverts (all SI)."""

    K: float
    """Saturation level of ``sigma_K`` [m/s^2] (Definition 7)."""
    kp: float
    """Position gain [1/s^2] (Proposition 1; ``kp = c``)."""
    kv: float
    """Velocity gain [1/s] (Proposition 1; ``kv = a c / b``)."""
    a: float
    b: float
    c: float
    """``P = [[a, -b], [-b, c]]`` of eq. (16)."""
    k: float
    """Attitude gain ``k`` of eqs. (9), (10a), (14)."""
    Gamma: Mat3
    """Angular-rate gain ``Gamma`` of eq. (14) [1/s]."""
    delta: float
    """Hysteresis width ``delta`` of eq. (13), in ``(0, 4k)``."""
    jump_rule: int
    """:data:`JUMP_RULE_PAPER` or :data:`JUMP_RULE_MEASURED`."""
    mass_kg: float
    J: Mat3
    """Inertia tensor [kg m^2], body frame."""
    g: float
    """Gravity [m/s^2]."""
