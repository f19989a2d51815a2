"""MAVSDK (4.x, its own C++ MAVLink stack) as a ground station of a real-time process pair.

The client (:mod:`mavsdk_client`, its own process) listens where the controller sends
telemetry, discovers the autopilot, waits for ``health_all_ok()`` as PX4-style scripts do
before arming, reads the attitude (quaternion and Euler angles), the NED position and
velocity and the geodetic position, then arms with ``Action.arm()`` and reads the position
again after a few seconds of flight: it has moved. (How well the real-time flight tracks
depends on the machine keeping up; ``test_pair.py`` checks convergence.) The disarmed vehicle
holds the known pose of :mod:`clients`, so every value is checked against numbers derived by
hand: NED/FRD on the wire, not ENU/FLU. The controller runs with ``--origin`` at another
place than the default, and the map position must follow it.

``mavsdk`` is in the ``dev`` extra; when it is missing the set-up installs it, and skips with
the reason if that fails.
"""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from clients import (
    EXPECTED_EULER_NED_DEG,
    EXPECTED_NED_M,
    RealtimePair,
    euler_to_quat_ned,
    free_udp_port,
    pip_install,
)

from logs.reader import read_log

CLIENT = Path(__file__).with_name("mavsdk_client.py")
CLIENT_TIMEOUT_S = 120.0
ORIGIN = (47.397742, 8.545594, 488.0)  # LAT, LON, ALT_M given to --origin
EARTH_RADIUS_M = 6_378_137.0


@pytest.fixture(scope="session")
def mavsdk_python() -> str:
    """The interpreter that has MAVSDK 4 (the native API); installed when missing."""
    if importlib.util.find_spec("mavsdk") is None:
        reason = pip_install("mavsdk>=4")
        if reason is not None:
            pytest.skip(f"MAVSDK is not installed and could not be: {reason}")
    probe = subprocess.run(
        [sys.executable, "-c", "from mavsdk import Mavsdk, ComponentType, Configuration"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    if probe.returncode != 0:
        tail = (probe.stderr.strip().splitlines() or ["(no output)"])[-1]
        pytest.skip(f"MAVSDK 4 (native API) not importable: {tail}")
    return sys.executable


def test_mavsdk_reads_ned_attitude_and_position_and_arms(
    mavsdk_python: str, tmp_path: Path
) -> None:
    port = free_udp_port()
    origin = ",".join(str(x) for x in ORIGIN)
    with RealtimePair(tmp_path, port, controller_args=("--origin", origin)) as pair:
        try:
            done = subprocess.run(
                [mavsdk_python, str(CLIENT), str(port)],
                capture_output=True,
                text=True,
                timeout=CLIENT_TIMEOUT_S,
                check=False,
            )
        finally:
            codes = pair.stop()
    (tmp_path / "mavsdk.txt").write_text(done.stdout + done.stderr)
    print(f"--- MAVSDK client ---\n{done.stdout}{done.stderr[-3000:]}")
    assert codes == (0, 0), pair.output("ctl") + pair.output("sitl")
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    assert lines, done.stderr[-3000:]
    report = json.loads(lines[-1])
    assert "error" not in report, report["error"]
    assert done.returncode == 0

    assert all(report["health"].values()), report["health"]

    roll, pitch, yaw = report["euler_deg"]
    assert (roll, pitch, yaw) == pytest.approx(EXPECTED_EULER_NED_DEG, abs=1e-3)
    q_expected = euler_to_quat_ned(*EXPECTED_EULER_NED_DEG)
    dot = sum(a * b for a, b in zip(report["quaternion_wxyz"], q_expected, strict=True))
    assert abs(dot) == pytest.approx(1.0, abs=1e-6)  # the same rotation (q and -q)

    assert report["position_ned_m"] == pytest.approx(EXPECTED_NED_M, abs=1e-5)
    assert report["velocity_ned_m_s"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-6)

    # The map position: the origin moved 2 m north, 1 m east and 3 m up.
    north, east, down = EXPECTED_NED_M
    lat0, lon0, alt0 = ORIGIN
    gp, home = report["global"], report["home"]
    assert gp["lat_deg"] == pytest.approx(lat0 + math.degrees(north / EARTH_RADIUS_M), abs=2e-7)
    dlon = math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    assert gp["lon_deg"] == pytest.approx(lon0 + dlon, abs=2e-7)
    assert gp["rel_alt_m"] == pytest.approx(-down, abs=0.01)
    assert gp["abs_alt_m"] == pytest.approx(alt0 - down, abs=0.01)
    assert (home["lat_deg"], home["lon_deg"]) == pytest.approx((lat0, lon0), abs=1e-7)
    assert home["abs_alt_m"] == pytest.approx(alt0, abs=0.01)

    assert report["armed_before"] is False
    assert report["arm_result"] == "SUCCESS"
    assert report["armed_after"] is True
    # Armed, the vehicle flies (toward the hover reference, on a machine that keeps up with
    # real time): MAVSDK's position follows it away from the pose it held.
    assert math.dist(report["position_ned_m_after"], report["position_ned_m"]) > 0.05
    events = read_log(pair.controller_log).messages("/link")
    assert [e["event"] for e in events if e["source"] == "controller"].count("armed") == 1
