"""The quad-X mixer's saturation, counted by the controller for the ground stations.

The controller runs the vehicle's mixer (:func:`plant.actuators.mix_with_flags`) on
each command as the vehicle decodes it (after the wire's float32), as an autopilot runs its
own mixer: the shares of control periods in which each rotor saturated, and in which the
mixer gave up yaw, moved the collective thrust or scaled roll/pitch. In lockstep these are
the vehicle's own (``/sitl/rotors``, the same mixer on the same numbers); in real time a lost
command is counted here and not there. Ground stations get them as NAMED_VALUE_FLOAT
(:data:`NAMES`, shares in [0, 1] of the periods flown so far).
"""

from __future__ import annotations

from base.loop import Command
from link.messages import MIXER_SATURATION_NAMES
from plant.actuators import (
    FLAG_ROLL_PITCH_REDUCED,
    FLAG_ROTOR_SATURATED,
    FLAG_THRUST_MOVED,
    FLAG_YAW_REDUCED,
    mix_with_flags,
)
from plant.params import VehicleParams

NAMES = MIXER_SATURATION_NAMES

_BITS = (*FLAG_ROTOR_SATURATED, FLAG_YAW_REDUCED, FLAG_THRUST_MOVED, FLAG_ROLL_PITCH_REDUCED)


class MixerWatch:
    """Counts, per control period, what the quad-X mixer could not make as commanded."""

    def __init__(self, vehicle: VehicleParams) -> None:
        self.rotors = vehicle.quadx
        self.periods = 0
        self.counts = [0] * len(NAMES)

    @classmethod
    def of(cls, vehicle: VehicleParams) -> MixerWatch | None:
        """A watch for a quad-X vehicle; None for ideal actuators (no mixer)."""
        return cls(vehicle) if vehicle.actuators == "quadx" else None

    def add(self, command: Command) -> int:
        """Count one period flown with ``command`` (as the vehicle decodes it); its flags."""
        _, flags = mix_with_flags(command.thrust_n, command.torque_b_nm, self.rotors)
        self.periods += 1
        for i, bit in enumerate(_BITS):
            self.counts[i] += (flags & bit) != 0
        return flags

    def shares(self) -> dict[str, float]:
        """Each name's share of the periods counted (0 before the first)."""
        n = max(self.periods, 1)
        return {name: count / n for name, count in zip(NAMES, self.counts, strict=True)}
