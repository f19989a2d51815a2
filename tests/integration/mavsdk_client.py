"""A MAVSDK ground station run by tests/integration/test_mavsdk.py in its own process.

``python mavsdk_client.py PORT`` listens on loopback ``PORT`` (``udpin://``) with MAVSDK 4's
native C++ core, waits for an autopilot, reads its health, attitude, NED position and
geodetic position, arms it with ``Action.arm()``, waits for it to report armed, reads the
NED position again after a few seconds of flight, and prints one JSON report on stdout. A
failure prints ``{"error": ...}`` and exits 1. Its own process, because a crash of the C++
core must not take pytest with it; every wait is bounded.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from typing import Any

from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.telemetry import Telemetry

DISCOVERY_TIMEOUT_S = 30.0
WAIT_TIMEOUT_S = 15.0
FLY_S = 3.0


def wait_until(ok: Callable[[], bool], what: str, timeout_s: float = WAIT_TIMEOUT_S) -> float:
    """Poll ``ok`` until true; the seconds it took. Raises after ``timeout_s``."""
    start = time.monotonic()
    while not ok():
        if time.monotonic() - start > timeout_s:
            raise TimeoutError(f"{what} not within {timeout_s:.0f} s")
        time.sleep(0.05)
    return time.monotonic() - start


def run(port: int) -> dict[str, Any]:
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    report: dict[str, Any] = {"mavsdk": sdk.version()}
    result = sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    if result != ConnectionResult.SUCCESS:
        raise RuntimeError(f"add_any_connection: {result!r}")
    start = time.monotonic()
    system = sdk.first_autopilot(timeout_s=DISCOVERY_TIMEOUT_S)
    if system is None:
        raise TimeoutError(f"no autopilot within {DISCOVERY_TIMEOUT_S:.0f} s")
    report["discovery_s"] = time.monotonic() - start
    telemetry, action = Telemetry(system), Action(system)

    report["health_wait_s"] = wait_until(telemetry.health_all_ok, "health_all_ok()")
    health = telemetry.health()
    report["health"] = {
        name: getattr(health, name)
        for name in dir(health)
        if name.startswith("is_") and isinstance(getattr(health, name), bool)
    }
    wait_until(lambda: telemetry.attitude_quaternion().timestamp_us > 0, "an attitude")
    wait_until(lambda: telemetry.position().latitude_deg != 0.0, "a global position")
    q = telemetry.attitude_quaternion()
    e = telemetry.attitude_euler()
    pv = telemetry.position_velocity_ned()
    gp, home = telemetry.position(), telemetry.home()
    report["quaternion_wxyz"] = [q.w, q.x, q.y, q.z]
    report["euler_deg"] = [e.roll_deg, e.pitch_deg, e.yaw_deg]
    report["position_ned_m"] = [pv.position.north_m, pv.position.east_m, pv.position.down_m]
    report["velocity_ned_m_s"] = [
        pv.velocity.north_m_s,
        pv.velocity.east_m_s,
        pv.velocity.down_m_s,
    ]
    report["global"] = {
        "lat_deg": gp.latitude_deg,
        "lon_deg": gp.longitude_deg,
        "abs_alt_m": gp.absolute_altitude_m,
        "rel_alt_m": gp.relative_altitude_m,
    }
    report["home"] = {
        "lat_deg": home.latitude_deg,
        "lon_deg": home.longitude_deg,
        "abs_alt_m": home.absolute_altitude_m,
    }
    report["armed_before"] = telemetry.armed()
    report["arm_result"] = action.arm().name  # raises ActionError unless SUCCESS
    report["armed_wait_s"] = wait_until(telemetry.armed, "armed()")
    report["armed_after"] = telemetry.armed()
    time.sleep(FLY_S)  # the tracker flies toward its reference meanwhile
    pv = telemetry.position_velocity_ned()
    report["position_ned_m_after"] = [
        pv.position.north_m,
        pv.position.east_m,
        pv.position.down_m,
    ]
    return report


def main() -> int:
    try:
        report = run(int(sys.argv[1]))
    except Exception as exc:  # report anything, as one line, to the test
        print(json.dumps({"error": f"{type(exc).__name__}: {exc}"}), flush=True)
        return 1
    print(json.dumps(report), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
