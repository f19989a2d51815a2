"""Settings shared by the two processes of a pair: ports, mode, ids.

The vehicle process binds ``vehicle`` and sends to ``controller``; the controller binds
``controller`` for the vehicle link and ``gcs`` for ground stations, to which it also sends
telemetry at ``gcs_out`` (14550, where QGroundControl and MAVProxy listen). Everything binds
to loopback. A second pair runs beside the first with another ``base`` (every port + offset).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from base.errors import ConfigError

DEFAULT_BASE_PORT = 14600
GCS_PORT = 14550

VEHICLE_SYSID = 1
"""The vehicle process speaks as component ``VEHICLE_COMPID`` of system 1 (the simulator)."""
VEHICLE_COMPID = 191
CONTROLLER_SYSID = 1
CONTROLLER_COMPID = 1
"""The controller is the autopilot: sysid 1, compid 1 (what ground stations look for)."""


@dataclass(frozen=True)
class PairPorts:
    host: str = "127.0.0.1"
    vehicle: int = DEFAULT_BASE_PORT
    controller: int = DEFAULT_BASE_PORT + 1
    gcs: int = DEFAULT_BASE_PORT + 2
    gcs_out: int = GCS_PORT

    def __post_init__(self) -> None:
        for name in ("vehicle", "controller", "gcs", "gcs_out"):
            port = getattr(self, name)
            if not 0 < port < 65536:
                raise ConfigError(
                    f"--{name.replace('_', '-')}-port", f"must be in (0, 65536), got {port}"
                )
        if len({self.vehicle, self.controller, self.gcs}) != 3:
            raise ConfigError("ports", "vehicle, controller and gcs ports must differ")

    @classmethod
    def from_base(cls, base: int, gcs_out: int = GCS_PORT, host: str = "127.0.0.1") -> PairPorts:
        return cls(host, base, base + 1, base + 2, gcs_out)


@dataclass(frozen=True)
class GeodeticOrigin:
    """Where the paper frame's origin is on Earth, for ground stations that draw a map.

    Default: Instituto Superior Técnico, Lisbon (the paper's authors' institute), 100 m above
    mean sea level. Only GLOBAL_POSITION_INT and HOME_POSITION use it.
    """

    lat_deg: float = 38.736946
    lon_deg: float = -9.142685
    alt_m: float = 100.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat_deg) and -90.0 <= self.lat_deg <= 90.0):
            raise ConfigError("--origin", f"latitude must be in [-90, 90] deg: {self.lat_deg}")
        if not (math.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 180.0):
            raise ConfigError(
                "--origin", f"longitude must be in [-180, 180] deg, got {self.lon_deg}"
            )
        if not (math.isfinite(self.alt_m) and -1000.0 <= self.alt_m <= 10000.0):
            raise ConfigError("--origin", f"altitude must be in [-1000, 10000] m: {self.alt_m}")

    @classmethod
    def parse(cls, spec: str) -> GeodeticOrigin:
        """``"LAT,LON,ALT"`` in degrees and metres."""
        try:
            lat, lon, alt = (float(x) for x in spec.split(","))
        except ValueError:
            raise ConfigError(
                "--origin", f"must be LAT,LON,ALT_M (degrees, metres), got {spec!r}"
            ) from None
        return cls(lat, lon, alt)
