"""``hytrack fly --realtime --foxglove``: the run, live, to a real Foxglove WebSocket client.

``foxglove_live.cjs`` runs under node with ``@foxglove/ws-protocol`` (over the ``ws``
package, offering the SDK's subprotocol) and Foxglove's ROS 2 decoders, installed by npm into
a cache folder on first use (skipped, with the reason, without node or npm). It subscribes to
every channel the server advertises and decodes every message against its advertised schema.
Checked: the channels are ``run.mcap``'s (topic names, schema names, encodings and schema
bytes, from :data:`logs.schemas.TOPICS`, so a field added there is checked too), within 5 s
of connecting the client gets at least five topics, a pose with a Foxglove schema at 20 Hz or
more and ``/tracker`` at the controller's full rate, nothing fails to decode, and a message
received live equals the one ``run.mcap`` holds at the same log time.
"""

from __future__ import annotations

import json
import os
import re
import select
import socket
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest
from conftest import ROOT, free_base_port, hytrack_command, npm_modules

from logs import schemas

SCRIPT = Path(__file__).with_name("foxglove_live.cjs")
PACKAGES = (
    "@foxglove/ws-protocol@^0.8",
    "ws@^8",
    "@foxglove/rosmsg@^5",
    "@foxglove/rosmsg2-serialization@^3",
)
LISTEN_S = 5.0
RATE_HZ = 250.0  # the paper scenario's controller rate


@pytest.fixture(scope="module")
def node_modules() -> Path:
    return npm_modules(PACKAGES, "foxglove", "the Foxglove WebSocket client")


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def listen(modules: Path, url: str, seconds: float) -> dict[str, Any]:
    done = subprocess.run(
        ["node", str(SCRIPT), url, str(seconds)],
        capture_output=True,
        text=True,
        timeout=seconds + 30,
        env={**os.environ, "NODE_PATH": str(modules)},
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[0])


@pytest.fixture(scope="module")
def live_run(node_modules: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    tmp = tmp_path_factory.mktemp("foxglove")
    port, base = _free_tcp_port(), free_base_port()
    argv = [
        "fly", "--realtime", "--duration", "12", "--quiet", "--base-port", str(base),
        "--gcs-out-port", str(free_base_port()), "--run-dir", str(tmp / "run"),
        "--foxglove", f"127.0.0.1:{port}",
    ]  # fmt: skip
    fly = subprocess.Popen(
        hytrack_command(*argv),
        cwd=tmp,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        assert fly.stderr is not None
        ready, _, _ = select.select([fly.stderr], [], [], 150)  # a first run compiles
        line = fly.stderr.readline() if ready else ""
        match = re.search(r"Foxglove live at (ws://\S+) ", line)
        assert match, f"no Foxglove address printed: {line!r}"
        assert match.group(1) == f"ws://127.0.0.1:{port}"
        report = listen(node_modules, match.group(1), LISTEN_S)
        _, rest = fly.communicate(timeout=120)
        err = line + rest
    finally:
        if fly.poll() is None:
            fly.kill()
            fly.wait()
    assert fly.returncode == 0, err
    assert "Error" not in rest, rest  # the client closed cleanly; nothing else went wrong
    return {"report": report, "log": tmp / "run" / "run.mcap", "stderr": err}


def test_the_channels_are_run_mcaps(live_run: dict[str, Any]) -> None:
    report = live_run["report"]
    assert report["problems"] == [] and report["server"]["capabilities"] == []
    advertised = {c["topic"]: c for c in report["channels"]}
    assert set(advertised) == set(schemas.TOPICS)
    for topic, spec in schemas.TOPICS.items():
        c = advertised[topic]
        assert (c["encoding"], c["schemaName"], c["schemaEncoding"]) == (
            spec.message_encoding,
            spec.schema_name,
            spec.schema_encoding,
        ), topic
        assert c["schema"].encode() == spec.schema_bytes, topic
    for name in (schemas.VEHICLE_POSE, schemas.REFERENCE_POSE):
        assert advertised[name]["schemaName"] == "foxglove.PoseInFrame"
    assert advertised[schemas.TRANSFORM]["schemaName"] == "foxglove.FrameTransform"


def test_within_five_seconds_topics_poses_and_the_tracker_at_full_rate(
    live_run: dict[str, Any],
) -> None:
    report = live_run["report"]
    topics = report["topics"]
    for topic, seen in topics.items():
        assert seen["errors"] == [], (topic, seen["errors"])
    got = [t for t, seen in topics.items() if seen["count"] and seen["first_ms"] <= 5000]
    assert len(got) >= 5, got
    pose = topics[schemas.VEHICLE_POSE]
    wall_s = (pose["last_ms"] - pose["first_ms"]) / 1000
    assert wall_s > 3.0 and (pose["count"] - 1) / wall_s >= 20.0, pose
    tracker = topics[schemas.TRACKER]
    span_s = (tracker["last_log_ns"] - tracker["first_log_ns"]) / 1e9
    assert (tracker["count"] - 1) / span_s >= 0.75 * RATE_HZ  # the real-time tracker's steps
    tracker_wall_s = (tracker["last_ms"] - tracker["first_ms"]) / 1000
    assert tracker_wall_s == pytest.approx(span_s, rel=0.2)  # live: as they happen
    # and every one of them (test_what_came_live_is_what_run_mcap_holds): the full rate
    # the schema's every field, decoded (an added field of logs/schemas.py is in the set)
    layout = schemas.TOPICS[schemas.TRACKER].layout
    assert layout is not None
    assert set(tracker["last"]) == {f.ros2_name for f in layout.fields}


def test_what_came_live_is_what_run_mcap_holds(live_run: dict[str, Any]) -> None:
    from logs.reader import read_log

    topics = live_run["report"]["topics"]
    log = read_log(live_run["log"])
    for topic in (schemas.VEHICLE_POSE, schemas.TRACKER, schemas.VEHICLE_STATE):
        seen = topics[topic]
        data = log.topics[topic]
        times = data.log_time_ns.tolist()
        between = [t for t in times if seen["first_log_ns"] <= t <= seen["last_log_ns"]]
        assert len(between) == seen["count"], topic  # every message: the full rate
        at = [k for k, t in enumerate(times) if t == seen["last_log_ns"]]
        assert at, topic
        logged = data.messages[at[0]]
        if topic == schemas.VEHICLE_POSE:
            assert logged == seen["last"]
        elif topic == schemas.TRACKER:  # CDR: ROS 2 names are lower case (V2 is v2)
            live = seen["last"]
            assert live["position_error_m"] == logged["position_error_m"]
            assert live["v2"] == logged["V2"] and live["q0_wb"] == list(logged["q0_wb"])


@pytest.mark.usefixtures("warm_realtime_pair")  # the client's nine seconds below
def test_the_ground_view_republishes_what_it_receives(node_modules: Path, tmp_path: Path) -> None:
    """``hytrack ground --foxglove``: a real-time flight as a ground station receives it."""
    port, base, udp = _free_tcp_port(), free_base_port(), free_base_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = [
        "ground", "--port", str(udp), "--controller", f"127.0.0.1:{base + 2}",
        "--foxglove", f"127.0.0.1:{port}",
    ]  # fmt: skip
    ground = subprocess.Popen(
        hytrack_command(*argv),
        cwd=tmp_path,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    fly = None
    try:
        assert ground.stderr is not None
        ready, _, _ = select.select([ground.stderr], [], [], 30)
        line = ground.stderr.readline() if ready else ""
        assert f"Foxglove live at ws://127.0.0.1:{port}" in line, line
        client = subprocess.Popen(
            ["node", str(SCRIPT), f"ws://127.0.0.1:{port}", "9"],
            stdout=subprocess.PIPE,
            text=True,
            env={**os.environ, "NODE_PATH": str(node_modules)},
        )
        time.sleep(1.0)  # subscribed before the flight: its first jump's text is seen too
        fly_argv = [
            "fly", "--realtime", "--duration", "10", "--quiet", "--base-port", str(base),
            "--gcs-out-port", str(udp), "--run-dir", str(tmp_path / "run"),
        ]  # fmt: skip
        fly = subprocess.Popen(
            hytrack_command(*fly_argv),
            cwd=tmp_path,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
        )
        out, _ = client.communicate(timeout=60)
        report = json.loads(out.splitlines()[0])
    finally:
        for proc in (fly, ground):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=30)
    assert report["problems"] == []
    names = {c["topic"]: c["schemaName"] for c in report["channels"]}
    assert names == {
        "/vehicle/pose": "foxglove.PoseInFrame",
        "/tf": "foxglove.FrameTransform",
        "/reference/pose": "foxglove.PoseInFrame",
        "/log": "foxglove.Log",
        "/ground/tracker": "hytrack.GroundTracker",
    }
    topics = report["topics"]
    for topic, seen in topics.items():
        assert seen["errors"] == [], (topic, seen["errors"])
    pose = topics["/vehicle/pose"]
    wall_s = (pose["last_ms"] - pose["first_ms"]) / 1000
    assert wall_s > 3.0 and (pose["count"] - 1) / wall_s >= 20.0, pose
    step = topics["/ground/tracker"]
    assert step["count"] >= 30  # ten a second
    last = step["last"]
    gap = sum((a - b) ** 2 for a, b in zip(last["p_w_m"], last["pd_w_m"], strict=True)) ** 0.5
    assert gap == pytest.approx(last["position_error_m"], abs=1e-3)  # one step's figures
    for field in ("position_error_peak_m", "omega_error_peak_rad_s", "h", "V2"):  # the layout's
        assert isinstance(last[field], int | float), field
    assert any("jump at t=0.000s" in m["message"] for m in topics["/log"]["first"])


def test_the_layout_of_docs_foxglove_shows_the_live_run(live_run: dict[str, Any]) -> None:
    """The one layout (``docs/foxglove/hytrack.json``, for files and live): every plot path of
    a topic the fly serves ends on a number of what the client decoded, the 3D panel's
    topics have Foxglove's schemas, the Log panel's topic is ``foxglove.Log``."""
    layout = json.loads((ROOT / "docs" / "foxglove" / "hytrack.json").read_text())
    report = live_run["report"]
    schema_of = {c["topic"]: c["schemaName"] for c in report["channels"]}
    plotted = 0
    for panel_id, config in layout["configById"].items():
        kind = panel_id.split("!", 1)[0]
        if kind == "Plot":
            for path in config["paths"]:
                topic = max((t for t in schema_of if path["value"].startswith(t + ".")), key=len,
                            default=None)  # fmt: skip
                if topic is None:
                    assert path["value"].startswith("/ground/"), path["value"]
                    continue
                value: Any = report["topics"][topic]["last"]
                for part in re.findall(r"[^.\[\]]+|\[\d+\]", path["value"][len(topic) + 1 :]):
                    value = value[int(part[1:-1])] if part.startswith("[") else value[part]
                assert isinstance(value, int | float), path["value"]
                plotted += 1
        elif kind == "3D":
            for topic in config["topics"]:
                assert schema_of[topic] in ("foxglove.PoseInFrame", "foxglove.FrameTransform")
        elif kind == "RosOut":
            assert schema_of[config["topicToRender"]] == "foxglove.Log"
    assert plotted >= 8
