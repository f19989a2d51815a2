"""The largest state the pair's state message carries, in one place.

The controller's ODOMETRY decoder (:mod:`link.odometry`) refuses a state beyond these, and
loading a configuration refuses an initial state beyond them (:mod:`runtime.config`), so a
flight cannot start from a state its own controller would refuse. Apart from
:mod:`link.odometry` so that loading a configuration does not import the MAVLink stack.
"""

from __future__ import annotations

MAX_POSITION_M: float = 1e6
"""Largest ``|x|, |y|, |z|`` [m] accepted in a received ODOMETRY (1000 km from the origin)."""
MAX_SPEED_M_S: float = 1e3
"""Largest velocity component [m/s] accepted in a received ODOMETRY (about Mach 3)."""
MAX_RATE_RAD_S: float = 1e3
"""Largest body-rate component [rad/s] accepted in a received ODOMETRY (about 160 rev/s,
some 30 times the full scale of a typical 2000 deg/s gyro)."""
