"""Measurement noise on the state the vehicle sends (``[noise]``), seeded and repeatable.

The vehicle measures its state with noise before it goes on the wire: position, velocity and
body rate get independent zero-mean Gaussian errors of the given standard deviations per axis,
the attitude a rotation by a Gaussian rotation vector in body axes,

    q_measured = q ⊗ exp(delta / 2),   delta ~ N(0, sigma_att^2 I)   (the sign of q kept)

Every number is a function of ``(seed, k, channel)`` alone (``k`` the control step the state
belongs to): a counter-based generator (SplitMix64 of the three, Box-Muller), not a stream. So
a state sent again is measured the same, and the pair, ``hytrack sim`` and the batch fly the
same noisy states bit for bit whatever the order they make them in. All deviations zero (the
default): the state is returned as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from base import quat
from base._jit import kernel
from base.errors import ConfigError
from base.quat import Quat
from base.validation import check_keys, parse_numbers, require_range
from base.vec3 import Vec3

NoiseVector = tuple[float, float, float, float, float]
"""``(sigma_p [m], sigma_v [m/s], sigma_att [rad], sigma_omega [rad/s], seed)``."""

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_STEP = np.uint64(0xD1B54A32D192ED03)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_TWO_53 = 1.0 / 9007199254740992.0


@kernel
def _uniform(seed: float, k: int, channel: int) -> float:
    """A uniform number in ``(0, 1]`` from ``(seed, k, channel)`` (SplitMix64 finalizer)."""
    z = np.uint64(int(seed)) * _GOLDEN + np.uint64(k) * _STEP + np.uint64(channel)
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    z = z ^ (z >> np.uint64(31))
    return (float(z >> np.uint64(11)) + 1.0) * _TWO_53


@kernel
def uniform(seed: float, k: int, channel: int) -> float:
    """A uniform number in ``(0, 1]`` from ``(seed, k, channel)``: the generator's own draw, for
    other seeded quantities (the sweep's initial conditions) that must not depend on order."""
    return _uniform(seed, k, channel)


@kernel
def gaussian(seed: float, k: int, channel: int) -> float:
    """A standard normal number from ``(seed, k, channel)`` (Box-Muller on two uniforms)."""
    u1 = _uniform(seed, k, 2 * channel)
    u2 = _uniform(seed, k, 2 * channel + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@kernel
def _noisy3(a: Vec3, sigma: float, seed: float, k: int, first: int) -> Vec3:
    return (
        a[0] + sigma * gaussian(seed, k, first),
        a[1] + sigma * gaussian(seed, k, first + 1),
        a[2] + sigma * gaussian(seed, k, first + 2),
    )


@kernel
def measured(
    p_w: Vec3, v_w: Vec3, q_wb: Quat, omega_b: Vec3, k: int, noise: NoiseVector
) -> tuple[Vec3, Vec3, Quat, Vec3]:
    """The state as the vehicle measures it at control step ``k`` (module notes)."""
    sp, sv, sa, sw, seed = noise
    if sp == 0.0 and sv == 0.0 and sa == 0.0 and sw == 0.0:
        return p_w, v_w, q_wb, omega_b
    p = _noisy3(p_w, sp, seed, k, 0) if sp > 0.0 else p_w
    v = _noisy3(v_w, sv, seed, k, 3) if sv > 0.0 else v_w
    w = _noisy3(omega_b, sw, seed, k, 9) if sw > 0.0 else omega_b
    q = q_wb
    if sa > 0.0:
        d = _noisy3((0.0, 0.0, 0.0), sa, seed, k, 6)
        angle = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if angle > 0.0:
            s = math.sin(0.5 * angle) / angle
            q = quat.normalize(
                quat.multiply(q_wb, (math.cos(0.5 * angle), s * d[0], s * d[1], s * d[2]))
            )
    return p, v, q, w


@dataclass(frozen=True, slots=True)
class NoiseParams:
    """``[noise]``: standard deviations of what the vehicle measures (module notes)."""

    position_m: float = 0.0
    velocity_m_s: float = 0.0
    attitude_rad: float = 0.0
    rate_rad_s: float = 0.0
    seed: int = 1

    def __post_init__(self) -> None:
        for key, unit, high in (
            ("position_m", "m", 10.0),
            ("velocity_m_s", "m/s", 10.0),
            ("attitude_rad", "rad", 1.0),
            ("rate_rad_s", "rad/s", 10.0),
        ):
            require_range(getattr(self, key), f"noise.{key}", 0.0, high, low_open=False,
                          high_open=False, unit=unit)  # fmt: skip
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ConfigError("noise.seed", f"must be an integer, got {self.seed!r}")
        if not 0 <= self.seed < 2**53:
            raise ConfigError("noise.seed", f"must be in [0, 2^53), got {self.seed}")

    @property
    def is_off(self) -> bool:
        return not (self.position_m or self.velocity_m_s or self.attitude_rad or self.rate_rad_s)

    def vector(self) -> NoiseVector:
        """What :func:`measured` takes."""
        return (
            float(self.position_m),
            float(self.velocity_m_s),
            float(self.attitude_rad),
            float(self.rate_rad_s),
            float(self.seed),
        )

    @classmethod
    def from_dict(cls, table: dict[str, Any]) -> NoiseParams:
        check_keys(table, [f for f in cls.__dataclass_fields__], "noise")
        return cls(**table)

    def to_dict(self) -> dict[str, Any]:
        return {f: getattr(self, f) for f in self.__dataclass_fields__}


def parse_noise(spec: str) -> dict[str, Any]:
    """``--noise position=0.01,attitude=0.005,seed=3``: the ``[noise]`` keys given (short names
    ``position``, ``velocity``, ``attitude``, ``rate`` accepted)."""
    names = {"position": "position_m", "velocity": "velocity_m_s", "attitude": "attitude_rad",
             "rate": "rate_rad_s", "seed": "seed"}  # fmt: skip
    return parse_numbers(spec, "--noise", names, integers={"seed"})
