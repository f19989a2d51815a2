"""The MCAP telemetry contract: schemas, writer, reader, crash safety.

Over 600 lines: the writer and the reader are one contract, each tested against the other.
"""

from __future__ import annotations

import json
import math
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from logs import schemas
from logs.reader import LogReadError, read_log, summary_message_counts
from logs.writer import TelemetryWriter, package_versions, run_metadata

REPO = Path(__file__).resolve().parents[2]
CONFIG = {"tracker": {"K": 1.0, "delta": 0.5, "k": 2.0}, "sim": {"rate_hz": 500}}
CONFIG_TOML = "[tracker]\nK = 1.0\ndelta = 0.5\nk = 2.0\n\n[sim]\nrate_hz = 500\n"


def sample_messages(t_ns: int) -> dict[str, dict[str, Any]]:
    """One valid message per topic at ``t_ns``, with awkward floats (full precision, tiny, big)."""
    t = t_ns * 1e-9
    q = [math.cos(0.4), 0.0, math.sin(0.4) / math.sqrt(2), -math.sin(0.4) / math.sqrt(2)]
    return {
        schemas.VEHICLE_STATE: {
            "t_s": t,
            "p_w_m": [2.0, 0.1 + t, 1.0 / 3.0],
            "v_w_m_s": [0.0, -1e-300, 123456789.125],
            "q_wb": q,
            "omega_b_rad_s": [0.1, -0.2, 0.3],
        },
        schemas.REFERENCE: {
            "t_s": t,
            "p_w_m": [1.0, 0.0, 0.0],
            "v_w_m_s": [0.0, 1.8, 0.0],
            "a_w_m_s2": [-1.62, 0.0, 0.0],
            "jerk_w_m_s3": [0.0, -2.0616, 0.0],
            "snap_w_m_s4": [2.62, 0.0, 0.0],
        },
        schemas.COMMAND: {
            "t_s": t,
            "thrust_n": 12.5,
            "torque_b_nm": [0.01, -0.02, 5e-7],
            "thrust_applied_n": 10.0,
            "torque_applied_b_nm": [0.01, -0.02, 5e-7],
            "saturated": True,
        },
        schemas.TRACKER: {
            "t_s": t,
            "h": -1,
            "jump": True,
            "V0": 1.25,
            "V1": 9.25,
            "V2": 9.5,
            "jump_gap": 8.0,
            "p0_w_m": [1.0, 0.0, 1.0],
            "v0_w_m_s": [0.0, -1.8, 0.0],
            "position_error_m": math.sqrt(2.0),
            "q0_wb": [0.5, 0.5, -0.5, 0.5],
            "q1": [-1.0, 0.0, 0.0, 0.0],
            "omega0_b_rad_s": [0.3, -0.1, 0.0],
            "omega0_dot_b_rad_s2": [0.01, 0.02, 0.0],
            "omega1_star_rad_s": [4.0, -3.0, 0.0],
            "omega1_rad_s": [4.3, -3.1, 0.0],
            "omega_error_rad_s": 0.316,
            "T0_n": 12.5,
            "thrust_dir_w": [0.6, 0.0, 0.8],
            "horizon_s": 0.013,
            "latency_s": 0.011,
            "compensation_level": 1,
            "correction_rad_s": 1.5e-7,
            "accel_estimate_w_m_s2": [0.2, -0.1, 0.05],
            "alpha_estimate_b_rad_s2": [0.3, 0.0, -0.2],
            "mass_estimate_kg": 1.45,
            "inertia_factor_b": [1.1, 0.9, 1.0],
        },
        schemas.JUMP_EVENT: {
            "t_s": t,
            "h_before": 1,
            "h_after": -1,
            "V2_before": 16.25,
            "V2_after": 8.25,
            "eta1": -1.0,
            "rule": "V2 gap >= delta",
        },
        schemas.VEHICLE_POSE: schemas.pose_in_frame(t_ns, [2.0, 0.0, 1.0], q),
        schemas.REFERENCE_POSE: schemas.pose_in_frame(t_ns, [1.0, 0.0, 0.0], [1.0, 0, 0, 0]),
        schemas.LOG: schemas.log_entry(t_ns, schemas.LogLevel.WARNING, "jump at t = 0", line=7),
        schemas.GROUND_TRUTH: {
            "t_s": t,
            "p_w_m": [2.0 + 1e-17, 0.1 + t, 1.0 / 7.0],
            "v_w_m_s": [0.0, -5e-324, 9007199254740993.0],
            "q_wb": q,
            "omega_b_rad_s": [0.1, -0.2, math.pi],
        },
        schemas.VEHICLE_TIMING: {
            "t_s": t,
            "latency_s": 4.123456789e-4,
            "wall_time_s": 1754000000.123456,
        },
        schemas.ROTORS: {
            "t_s": t,
            "command_n": [3.6787500000000001, 7.5, 0.0, 1e-300],
            "thrust_n": [3.7, 7.2999999999999998, 0.12345678901234567, 2.0],
            "saturated_rotors": 10,
            "yaw_reduced": True,
            "thrust_moved": False,
            "roll_pitch_reduced": True,
        },
        schemas.DISTURBANCE: {
            "t_s": t,
            "force_w_n": [0.3, -0.2, 1e-300],
            "torque_b_nm": [0.0, 0.0049999999999999992, -1.0 / 3.0],
        },
        schemas.CONTROLLER_TIMING: {
            "t_s": t,
            "jitter_s": -1.25e-5,
            "wall_time_s": 1754000000.125,
        },
        schemas.LINK_EVENT: {
            "t_s": t,
            "source": "vehicle",
            "event": "resend",
            "detail": 'no command for t = 4000 us: "null" NaN ±∞ \u00e9\n',
        },
        schemas.TRANSFORM: schemas.frame_transform(t_ns, [1.0, -2.5, 1e-9], q),
    }


def write_sample_log(path: Path, steps: int = 5, **kwargs: Any) -> list[tuple[str, int, dict]]:
    """Write ``steps`` messages on every topic; returns what was written, in order."""
    written = []
    with TelemetryWriter(
        path,
        metadata=run_metadata(CONFIG, ["hytrack", "sim", "--config", "my run.toml"]),
        config_toml=CONFIG_TOML,
        validate=True,
        **kwargs,
    ) as w:
        for i in range(steps):
            t_ns = 2_000_000 * i + 7  # not a round number of seconds
            for topic, msg in sample_messages(t_ns).items():
                w.write(topic, t_ns, msg)
                written.append((topic, t_ns, msg))
    return written


# ---------------------------------------------------------------------------------------------
# Schemas
# ---------------------------------------------------------------------------------------------
def test_every_topic_has_a_well_formed_schema() -> None:
    assert list(schemas.TOPICS) == [
        "/vehicle/state",
        "/reference",
        "/command",
        "/tracker",
        "/events/jump",
        "/vehicle/pose",
        "/reference/pose",
        "/log",
        "/sitl/ground_truth",
        "/sitl/timing",
        "/ctl/timing",
        "/link",
        "/tf",
        "/sitl/rotors",
        "/sitl/disturbance",
    ]
    for topic, spec in schemas.TOPICS.items():
        assert spec.topic == topic
        assert schemas.check_schema(spec.schema) == [], topic
        assert spec.schema["type"] == "object"
        if spec.layout is None:  # JSON: the schema record is the JSON Schema
            assert spec.schema["title"] == spec.schema_name
            assert json.loads(spec.schema_bytes) == spec.schema
        else:  # CDR: ROS 2 naming, the ros2msg text derived from the JSON Schema
            assert spec.schema_name == spec.schema["title"].replace(".", "/msg/")
            text = spec.schema_bytes.decode("ascii")
            assert [line.split()[1] for line in text.splitlines() if line[:1] != "#"] == [
                name.lower() for name in spec.schema["properties"]
            ]
        for name, prop in spec.schema["properties"].items():
            assert "type" in prop or "oneOf" in prop, (topic, name)
    names = {t: s.schema_name for t, s in schemas.TOPICS.items()}
    assert names["/vehicle/state"] == "hytrack/msg/VehicleState"
    assert names["/reference"] == "hytrack/msg/Reference"
    assert names["/command"] == "hytrack/msg/Command"
    assert names["/tracker"] == "hytrack/msg/TrackerDiagnostics"
    assert names["/events/jump"] == "hytrack.JumpEvent"
    assert names["/vehicle/pose"] == names["/reference/pose"] == "foxglove.PoseInFrame"
    assert names["/log"] == "foxglove.Log"
    assert names["/tf"] == "foxglove.FrameTransform"
    assert names["/sitl/ground_truth"] == "hytrack/msg/VehicleState"
    assert names["/sitl/timing"] == "hytrack/msg/VehicleTiming"
    assert names["/ctl/timing"] == "hytrack/msg/ControllerTiming"
    assert names["/link"] == "hytrack.LinkEvent"
    # the vehicle's ground truth has the controller's state schema: one schema record in a file
    assert schemas.TOPICS["/sitl/ground_truth"].schema is schemas.TOPICS["/vehicle/state"].schema


def test_hytrack_schemas_are_closed_and_documented() -> None:
    for spec in schemas.TOPICS.values():
        if not spec.schema["title"].startswith("hytrack."):
            continue
        props = spec.schema["properties"]
        assert spec.schema["required"] == list(props)
        assert spec.schema["additionalProperties"] is False
        assert "t_s" in props
        for name, prop in props.items():
            assert prop["description"], name
            if prop["type"] == "number" or name.endswith(("_m", "_m_s", "_rad_s", "_n", "_nm")):
                # numbers and unit-suffixed fields say their unit in brackets
                assert "[" in prop["description"] and "]" in prop["description"], name


def test_schema_field_lists_match_the_contract() -> None:
    props = {t: list(s.schema["properties"]) for t, s in schemas.TOPICS.items()}
    assert props["/vehicle/state"] == ["t_s", "p_w_m", "v_w_m_s", "q_wb", "omega_b_rad_s"]
    assert props["/reference"] == [
        "t_s", "p_w_m", "v_w_m_s", "a_w_m_s2", "jerk_w_m_s3", "snap_w_m_s4",
    ]  # fmt: skip
    assert props["/command"] == [
        "t_s", "thrust_n", "torque_b_nm", "thrust_applied_n", "torque_applied_b_nm", "saturated",
    ]  # fmt: skip
    assert props["/tracker"] == [
        "t_s", "h", "jump", "V0", "V1", "V2", "jump_gap", "p0_w_m", "v0_w_m_s",
        "position_error_m", "q0_wb", "q1", "omega0_b_rad_s", "omega0_dot_b_rad_s2",
        "omega1_star_rad_s", "omega1_rad_s", "omega_error_rad_s", "T0_n", "thrust_dir_w",
        "horizon_s", "latency_s", "compensation_level", "correction_rad_s",
        "accel_estimate_w_m_s2", "alpha_estimate_b_rad_s2", "mass_estimate_kg",
        "inertia_factor_b",
    ]  # fmt: skip
    assert props["/events/jump"] == [
        "t_s", "h_before", "h_after", "V2_before", "V2_after", "eta1", "rule",
    ]  # fmt: skip
    assert props["/sitl/ground_truth"] == props["/vehicle/state"]
    assert props["/sitl/timing"] == ["t_s", "latency_s", "wall_time_s"]
    assert props["/ctl/timing"] == ["t_s", "jitter_s", "wall_time_s"]
    assert props["/link"] == ["t_s", "source", "event", "detail"]


def test_sample_messages_conform() -> None:
    for topic, msg in sample_messages(1_500_000_000).items():
        assert schemas.validate_message(topic, msg) == [], topic


@pytest.mark.parametrize(
    ("topic", "change", "expected"),
    [
        (schemas.VEHICLE_STATE, {"p_w_m": [1.0, 2.0]}, "minItems"),
        (schemas.VEHICLE_STATE, {"q_wb": [1.0, 0.0, 0.0, 0.0, 0.0]}, "maxItems"),
        (schemas.VEHICLE_STATE, {"t_s": True}, "expected number"),
        (schemas.VEHICLE_STATE, {"t_s": "0"}, "expected number"),
        (schemas.VEHICLE_STATE, {"omega_b_rad_s": [0.0, math.nan, 0.0]}, "finite"),
        (schemas.VEHICLE_STATE, {"extra_m": 1.0}, "unexpected key"),
        (schemas.COMMAND, {"saturated": 1}, "expected boolean"),
        (schemas.TRACKER, {"h": 0}, "not in"),
        (schemas.TRACKER, {"h": 1.0}, "expected integer"),
        (schemas.JUMP_EVENT, {"rule": 3}, "expected string"),
        (schemas.LOG, {"level": 9}, "oneOf"),
        (schemas.VEHICLE_POSE, {"frame_id": None}, "expected string"),
        (schemas.GROUND_TRUTH, {"q_wb": [1.0, 0.0, 0.0]}, "minItems"),
        (schemas.VEHICLE_TIMING, {"latency_s": "1 ms"}, "expected number"),
        (schemas.CONTROLLER_TIMING, {"jitter_ms": 0.1}, "unexpected key"),
        (schemas.LINK_EVENT, {"detail": None}, "expected string"),
    ],
)
def test_validator_catches_bad_messages(topic: str, change: dict, expected: str) -> None:
    msg = {**sample_messages(0)[topic], **change}
    problems = schemas.validate_message(topic, msg)
    assert any(expected in p for p in problems), problems


def test_validator_catches_missing_keys_and_nested_errors() -> None:
    msg = dict(sample_messages(0)[schemas.TRACKER])
    del msg["V2"]
    assert any("missing required key 'V2'" in p for p in schemas.validate_message("/tracker", msg))
    pose = sample_messages(0)[schemas.VEHICLE_POSE]
    del pose["pose"]["orientation"]["w"]
    pose["timestamp"]["nsec"] = 10**9
    problems = schemas.validate_message(schemas.VEHICLE_POSE, pose)
    assert any("orientation: missing required key 'w'" in p for p in problems), problems
    assert any("nsec" in p and "maximum" in p for p in problems), problems
    with pytest.raises(ValueError, match="unknown topic"):
        schemas.validate_message("/nope", {})


def test_pose_in_frame_reorders_the_quaternion_without_changing_its_sign() -> None:
    q = [-0.5, 0.1, -0.7, 0.5]  # scalar first, negative scalar: keep the sign
    m = schemas.pose_in_frame(3_000_000_123, [1.0, 2.0, 3.0], q)
    assert m["timestamp"] == {"sec": 3, "nsec": 123}
    assert m["frame_id"] == "world"
    assert m["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": 3.0}
    assert m["pose"]["orientation"] == {"x": 0.1, "y": -0.7, "z": 0.5, "w": -0.5}
    with pytest.raises(ValueError):
        schemas.foxglove_time(-1)


# ---------------------------------------------------------------------------------------------
# Round trip
# ---------------------------------------------------------------------------------------------
def test_round_trip_of_every_topic(tmp_path: Path) -> None:
    path = tmp_path / "rt.mcap"
    written = write_sample_log(path, steps=4)
    log = read_log(path)
    assert log.truncated is False and log.stop_reason is None
    assert log.library.startswith("hytrack logs.writer")
    assert set(log.topics) == set(schemas.TOPICS)
    for topic, spec in schemas.TOPICS.items():
        expected = [(t, m) for (tp, t, m) in written if tp == topic]
        data = log.topics[topic]
        assert data.schema_name == spec.schema_name
        assert data.messages == [m for _, m in expected]  # floats survive exactly
        assert data.log_time_ns.tolist() == [t for t, _ in expected]
        assert data.publish_time_ns.tolist() == data.log_time_ns.tolist()
        assert data.sequence.tolist() == list(range(1, len(expected) + 1))
        # file_index: the position among all messages of the file, in the order written
        assert data.file_index.tolist() == [
            i for i, (tp, _, _) in enumerate(written) if tp == topic
        ]
        for msg in data.messages:
            assert schemas.validate_message(topic, msg) == []
    # the file is finished: its summary agrees (what Foxglove and PlotJuggler read)
    assert summary_message_counts(path) == dict.fromkeys(schemas.TOPICS, 4)


def test_metadata_and_attachment(tmp_path: Path) -> None:
    path = tmp_path / "meta.mcap"
    write_sample_log(path, steps=1)
    log = read_log(path)
    assert list(log.metadata) == ["hytrack.run", "hytrack.summary"]
    run = log.run_metadata
    assert set(run) == {"config_json", "hytrack", "python", "numpy", "numba", "mcap", "command"}
    assert all(isinstance(v, str) for v in run.values())
    assert log.config == CONFIG
    assert run["command"] == "hytrack sim --config 'my run.toml'"
    assert run["python"] == sys.version.split()[0]
    assert run["numpy"] == np.__version__
    assert {k: run[k] for k in package_versions()} == package_versions()
    assert list(log.attachments) == ["config.toml"]
    assert log.config_toml == CONFIG_TOML


def test_series(tmp_path: Path) -> None:
    path = tmp_path / "series.mcap"
    write_sample_log(path, steps=3)
    log = read_log(path)
    t, p = log.series(schemas.VEHICLE_STATE, "p_w_m")
    assert t.tolist() == pytest.approx([7e-9, 0.002 + 7e-9, 0.004 + 7e-9])
    assert p.shape == (3, 3) and p[:, 0].tolist() == [2.0, 2.0, 2.0]
    _, z = log.series(schemas.VEHICLE_STATE, "p_w_m[2]")
    assert z.tolist() == [1.0 / 3.0] * 3
    _, w = log.series(schemas.VEHICLE_POSE, "pose.orientation.w")
    assert w.tolist() == [math.cos(0.4)] * 3
    _, sat = log.series(schemas.COMMAND, "saturated")
    assert sat.dtype == bool and sat.all()
    with pytest.raises(KeyError):
        log.series(schemas.VEHICLE_STATE, "nope")
    with pytest.raises(KeyError):
        log.series("/absent", "t_s")


def test_numpy_values_are_accepted(tmp_path: Path) -> None:
    path = tmp_path / "np.mcap"
    msg = sample_messages(0)[schemas.VEHICLE_STATE]
    np_msg = {**msg, "t_s": np.float64(0.5), "p_w_m": np.array([1.0, 2.0, 3.0])}
    with TelemetryWriter(path, metadata={}, config_toml=None, validate=True) as w:
        w.write(schemas.VEHICLE_STATE, 500_000_000, np_msg)
    (got,) = read_log(path).messages(schemas.VEHICLE_STATE)
    assert got["p_w_m"] == [1.0, 2.0, 3.0] and got["t_s"] == 0.5


# ---------------------------------------------------------------------------------------------
# Refusals
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_refused(tmp_path: Path, bad: float) -> None:
    path = tmp_path / "nan.mcap"
    good = sample_messages(0)[schemas.VEHICLE_STATE]
    with TelemetryWriter(path, metadata={}, config_toml=None) as w:
        w.write(schemas.VEHICLE_STATE, 0, good)
        with pytest.raises(ValueError, match="/vehicle/state"):
            w.write(schemas.VEHICLE_STATE, 1, {**good, "omega_b_rad_s": [0.0, bad, 0.0]})
        with pytest.raises(ValueError):
            w.write(schemas.TRACKER, 1, {**sample_messages(0)[schemas.TRACKER], "V2": bad})
        w.write(schemas.VEHICLE_STATE, 2, good)
    log = read_log(path)
    assert log.topics[schemas.VEHICLE_STATE].log_time_ns.tolist() == [0, 2]
    assert log.topics[schemas.VEHICLE_STATE].sequence.tolist() == [1, 2]  # no gap left behind
    assert log.count(schemas.TRACKER) == 0


def test_link_events_are_free_text_but_numbers_stay_finite(tmp_path: Path) -> None:
    path = tmp_path / "link.mcap"
    event = sample_messages(0)[schemas.LINK_EVENT]
    with TelemetryWriter(path, metadata={}, config_toml=None, validate=True) as w:
        w.write(schemas.LINK_EVENT, 0, {**event, "detail": "null"})  # text, not a null
        with pytest.raises(ValueError, match="/link"):
            w.write(schemas.LINK_EVENT, 1, {**event, "t_s": math.nan})
    assert [m["detail"] for m in read_log(path).messages(schemas.LINK_EVENT)] == ["null"]


def test_unknown_topic_is_refused(tmp_path: Path) -> None:
    w = TelemetryWriter(tmp_path / "u.mcap", metadata={}, config_toml=None)
    with pytest.raises(ValueError, match=r"unknown telemetry topic '/vehicle/sate'"):
        w.write("/vehicle/sate", 0, {"t_s": 0.0})
    w.close()
    assert read_log(tmp_path / "u.mcap").count("/vehicle/sate") == 0


def test_other_refusals(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match="str to str"):
        TelemetryWriter(tmp_path / "m.mcap", metadata={"rate_hz": 500}, config_toml=None)  # type: ignore[dict-item]
    with pytest.raises(ValueError, match="flush_interval_s"):
        TelemetryWriter(tmp_path / "f.mcap", metadata={}, config_toml=None, flush_interval_s=0)
    w = TelemetryWriter(tmp_path / "v.mcap", metadata={}, config_toml=None, validate=True)
    with pytest.raises(ValueError, match="breaks its schema"):
        w.write(schemas.VEHICLE_STATE, 0, {"t_s": 0.0})
    good = sample_messages(0)[schemas.VEHICLE_STATE]
    for bad_time in (-5, 1.5, 2**64, True, "0"):
        with pytest.raises(ValueError, match="log_time_ns"):
            w.write(schemas.VEHICLE_STATE, bad_time, good)  # type: ignore[arg-type]
    w.write(schemas.VEHICLE_STATE, np.int64(3), good)  # numpy integers are fine
    w.close()
    # the refused times left no trace: the file is complete and holds the one good message
    log = read_log(tmp_path / "v.mcap")
    assert not log.truncated and log.topics[schemas.VEHICLE_STATE].log_time_ns.tolist() == [3]
    w.close()  # idempotent
    assert w.closed
    with pytest.raises(ValueError, match="closed"):
        w.write(schemas.VEHICLE_STATE, 0, sample_messages(0)[schemas.VEHICLE_STATE])


def test_exception_inside_the_with_block_still_finishes_the_file(tmp_path: Path) -> None:
    path = tmp_path / "exc.mcap"
    with pytest.raises(RuntimeError, match="boom"):  # noqa: SIM117
        with TelemetryWriter(path, metadata={}, config_toml="a = 1\n") as w:
            w.write(schemas.VEHICLE_STATE, 0, sample_messages(0)[schemas.VEHICLE_STATE])
            raise RuntimeError("boom")
    log = read_log(path)
    assert log.truncated is False and log.count(schemas.VEHICLE_STATE) == 1
    assert summary_message_counts(path)[schemas.VEHICLE_STATE] == 1


def test_read_errors(tmp_path: Path) -> None:
    with pytest.raises(LogReadError, match="no such file"):
        read_log(tmp_path / "missing.mcap")
    (tmp_path / "text.mcap").write_text("hello, not an mcap file")
    with pytest.raises(LogReadError, match="not an MCAP file"):
        read_log(tmp_path / "text.mcap")
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(LogReadError):
        read_log(tmp_path / "empty.mcap")
    with pytest.raises(LogReadError, match="directory"):
        read_log(tmp_path)


# ---------------------------------------------------------------------------------------------
# Flushing and truncated files
# ---------------------------------------------------------------------------------------------
class FakeClock:
    """A wall clock that advances ``step_s`` per call [s]."""

    def __init__(self, step_s: float) -> None:
        self.now = 0.0
        self.step_s = step_s

    def __call__(self) -> float:
        self.now += self.step_s
        return self.now


def test_periodic_flush_puts_complete_chunks_on_disk(tmp_path: Path) -> None:
    path = tmp_path / "open.mcap"
    msg = sample_messages(0)[schemas.VEHICLE_STATE]
    # one clock call at start, one per write: a flush every 10 writes
    w = TelemetryWriter(
        path, metadata={"k": "v"}, config_toml="a = 1\n", flush_interval_s=10.0,
        clock=FakeClock(1.0),
    )  # fmt: skip
    for i in range(25):
        w.write(schemas.VEHICLE_STATE, i, msg)
    assert w.flush_count == 2
    log = read_log(path)  # read while the writer is still open, as after a crash
    assert log.truncated is True and log.stop_reason is not None
    assert log.count(schemas.VEHICLE_STATE) == 20  # the last 5 are in the open chunk
    assert log.metadata == {"hytrack.run": {"k": "v"}} and log.config_toml == "a = 1\n"
    with pytest.raises(LogReadError):
        summary_message_counts(path)
    w.close()
    assert read_log(path).count(schemas.VEHICLE_STATE) == 25


def test_file_cut_anywhere_reads_a_prefix(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    msgs = sample_messages(0)
    with TelemetryWriter(
        full, metadata={"k": "v"}, config_toml="a = 1\n", clock=FakeClock(0.25)
    ) as w:
        for i in range(40):
            w.write(schemas.TRACKER, i, {**msgs[schemas.TRACKER], "t_s": float(i)})
    data = full.read_bytes()
    reference = read_log(full).messages(schemas.TRACKER)
    assert len(reference) == 40
    cut = tmp_path / "cut.mcap"
    last = -1
    for size in range(200, len(data), max(1, len(data) // 97)):
        cut.write_bytes(data[:size])
        log = read_log(cut)
        assert log.truncated, size
        got = log.messages(schemas.TRACKER)
        assert got == reference[: len(got)], size  # a prefix, never garbage
        assert len(got) >= last  # more bytes never give fewer messages
        last = len(got)
    assert last >= 36  # all but the last chunk (a flush every 4 writes)


def test_killed_writer_leaves_a_readable_truncated_log(tmp_path: Path) -> None:
    """SIGKILL a process that writes for > 1.5 s: at most ~one flush interval is lost."""
    path = tmp_path / "killed.mcap"
    flush_interval_s = 0.1
    child = f"""
import sys, time
from logs.writer import TelemetryWriter
w = TelemetryWriter(sys.argv[1], metadata={{"config_json": "{{}}"}}, config_toml="a = 1\\n",
                    flush_interval_s={flush_interval_s})
print("ready", flush=True)
i = 0
while True:
    now = time.monotonic_ns()  # CLOCK_MONOTONIC is shared with the parent
    w.write("/vehicle/state", now, {{"t_s": float(i), "p_w_m": [0.0, 0.0, 1.0],
            "v_w_m_s": [0.0, 0.0, 0.0], "q_wb": [1.0, 0.0, 0.0, 0.0],
            "omega_b_rad_s": [0.0, 0.0, 0.0]}})
    i += 1
    time.sleep(0.0002)
"""
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen(
        [sys.executable, "-c", child, str(path)], stdout=subprocess.PIPE, cwd=REPO, env=env
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == b"ready"
        t_start = time.monotonic_ns()
        time.sleep(1.7)
        t_kill = time.monotonic_ns()
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()

    log = read_log(path)
    assert log.truncated is True
    assert log.config == {} and log.config_toml == "a = 1\n"
    data = log.topics[schemas.VEHICLE_STATE]
    n = len(data)
    assert n > 100
    # contiguous from the first message on: nothing lost in the middle
    assert data.sequence.tolist() == list(range(1, n + 1))
    assert [m["t_s"] for m in data.messages] == [float(i) for i in range(n)]
    assert data.log_time_ns[0] <= t_start + 50_000_000
    assert (data.log_time_ns[-1] - data.log_time_ns[0]) * 1e-9 > 1.4  # wrote for > 1.5 s
    lost_s = (t_kill - int(data.log_time_ns[-1])) * 1e-9
    # at most one flush interval, plus scheduling slack on a loaded machine
    assert lost_s < flush_interval_s + 0.25, lost_s


def test_docs_list_every_field_of_every_topic() -> None:
    """docs/telemetry.md documents each topic with all of its schema's fields."""
    doc = (REPO / "docs" / "telemetry.md").read_text()
    for topic, spec in schemas.TOPICS.items():
        heading = f"### `{topic}`"
        assert heading in doc or f", `{topic}`" in doc, topic
        if not spec.schema["title"].startswith("hytrack."):
            continue
        section = doc.split(heading, 1)[1].split("\n### ", 1)[0]
        assert spec.schema_name in section.splitlines()[0], topic
        for name in spec.schema["properties"]:
            assert f"`{name}`" in section, (topic, name)


def test_our_chunks_read_back_through_mcaps_own_readers(tmp_path: Path) -> None:
    """logs.chunks writes the Chunk and Message Index records itself: mcap's seeking reader
    (chunk indexes, summary), its streaming reader and the message indexes all agree with
    what was written, across many chunks and flushes."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, MessageIndex
    from mcap.stream_reader import StreamReader

    path = tmp_path / "chunks.mcap"
    ticks = iter(range(100_000))  # a fake clock: a flush every 100 writes
    written = []
    with TelemetryWriter(
        path, metadata={"a": "b"}, config_toml=None, chunk_size=4096,
        clock=lambda: next(ticks) * 0.01,
    ) as w:  # fmt: skip
        for i in range(600):
            t_ns = 1_000_000 * (i // 3) + 5 * (i % 3)
            for topic, msg in sample_messages(t_ns).items():
                w.write(topic, t_ns, msg)
                written.append((topic, t_ns))
        assert w.flush_count > 10
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and len(summary.chunk_indexes) > 20
        got = [(ch.topic, m.log_time) for _, ch, m in reader.iter_messages(log_time_order=False)]
        counts = summary.statistics.channel_message_counts
    assert got == written
    assert sum(counts.values()) == len(written) == summary.statistics.message_count
    import zstandard

    indexed = 0
    data = b""
    with open(path, "rb") as f:
        for record in StreamReader(f, validate_crcs=True, emit_chunks=True).records:
            if isinstance(record, Chunk):
                data = record.data
                if record.compression == "zstd":
                    data = zstandard.ZstdDecompressor().decompress(
                        data, max_output_size=record.uncompressed_size
                    )
            elif isinstance(record, MessageIndex):
                for t_ns, offset in record.records:  # each entry points at its message
                    assert data[offset] == 0x05  # a Message record
                    channel, _seq, log_time = struct.unpack_from("<HIQ", data, offset + 9)
                    assert (channel, log_time) == (record.channel_id, t_ns)
                    indexed += 1
    assert indexed == len(written)
    assert read_log(path).count(schemas.TRACKER) == 600


def test_cdr_names_are_valid_ros2_field_names() -> None:
    """Foxglove's ros2msg parser refuses field names outside ^[a-z](_?[a-z0-9]+)*$; ours are
    the schema's names in lower case, distinct (a new field that breaks this fails here)."""
    import re

    from logs.cdr import CdrField, CdrLayout

    for spec in schemas.TOPICS.values():
        if spec.layout is not None:
            names = [f.ros2_name for f in spec.layout.fields]
            assert all(re.match(r"^[a-z](?:_?[a-z0-9]+)*$", n) for n in names), names
            assert len(set(names)) == len(names)
    tracker = [f.ros2_name for f in schemas.TOPICS[schemas.TRACKER].layout.fields]
    assert {"v0", "v1", "v2", "t0_n"} <= set(tracker)
    with pytest.raises(ValueError, match="ROS 2"):
        CdrLayout([CdrField("v2", "float64"), CdrField("V2", "float64")])
    with pytest.raises(ValueError, match="ROS 2"):
        CdrLayout([CdrField("a__b", "float64")])


def test_a_chunk_that_does_not_compress_is_stored_raw(tmp_path: Path) -> None:
    """A flush in a quiet second writes a chunk of a few bytes, which zstd makes longer
    (pymcap-cli doctor warns of it): such a chunk is stored uncompressed, and reads back."""
    from mcap.reader import make_reader

    path = tmp_path / "tiny.mcap"
    ticks = iter(range(1000))
    with TelemetryWriter(
        path, metadata={}, config_toml=None, clock=lambda: next(ticks) * 2.0
    ) as w:  # fmt: skip  (a flush a write)
        for k in range(3):
            w.write(schemas.CONTROLLER_TIMING, k * 4_000_000,
                    {"t_s": k * 0.004, "jitter_s": 1e-5, "wall_time_s": 1.7e9})  # fmt: skip
    with open(path, "rb") as f:
        reader = make_reader(f)
        kinds = {c.compression for c in reader.get_summary().chunk_indexes}
        assert "" in kinds
        assert [m.log_time for _, _, m in reader.iter_messages()] == [0, 4_000_000, 8_000_000]
    assert read_log(path).count(schemas.CONTROLLER_TIMING) == 3
