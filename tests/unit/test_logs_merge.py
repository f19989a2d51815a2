"""``logs.merge``: the per-process logs of a pair run merged into one ordered, finished file."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from logs import schemas
from logs.merge import merge_logs
from logs.reader import LogReadError, read_log, summary_message_counts
from logs.writer import TelemetryWriter

CONFIG_TOML = "[sim]\nrate_hz = 250\n"
METADATA = {"config_json": '{"sim": {"rate_hz": 250}}', "hytrack": "0.0", "command": "hytrack fly"}


class FakeClock:
    """A wall clock that advances ``step_s`` per call [s] (drives the writer's flushes)."""

    def __init__(self, step_s: float) -> None:
        self.now = 0.0
        self.step_s = step_s

    def __call__(self) -> float:
        self.now += self.step_s
        return self.now


def state(t: float, z: float) -> dict[str, Any]:
    return {
        "t_s": t,
        "p_w_m": [1.0 / 3.0, -t, z],
        "v_w_m_s": [0.0, 1e-300, 0.1],
        "q_wb": [math.cos(0.3), 0.0, 0.0, math.sin(0.3)],
        "omega_b_rad_s": [0.1, 0.2, 0.3],
    }


def command(t: float) -> dict[str, Any]:
    return {
        "t_s": t,
        "thrust_n": 9.81 + t,
        "torque_b_nm": [0.0, 0.01, -0.02],
        "thrust_applied_n": 9.81,
        "torque_applied_b_nm": [0.0, 0.01, -0.02],
        "saturated": False,
    }


def link(t: float, source: str, event: str) -> dict[str, Any]:
    return {"t_s": t, "source": source, "event": event, "detail": f"{source} at {t}"}


Written = list[tuple[str, int, dict[str, Any]]]


def write_log(path: Path, items: Written, **kwargs: Any) -> TelemetryWriter:
    w = TelemetryWriter(path, metadata={"k": path.stem}, config_toml=None, validate=True, **kwargs)
    for topic, t_ns, msg in items:
        w.write(topic, t_ns, msg)
    return w


def controller_items(n: int = 6) -> Written:
    """Steps at 0, 4, 8, ... ms; /command written *before* /vehicle/state at each step."""
    items: Written = [(schemas.LINK_EVENT, 0, link(0.0, "controller", "armed"))]
    for k in range(n):
        t_ns = 4_000_000 * k
        t = t_ns * 1e-9
        items += [
            (schemas.COMMAND, t_ns, command(t)),
            (schemas.VEHICLE_STATE, t_ns, state(t, 1.0 + k)),
        ]
        if k == 2:
            items.append((schemas.LINK_EVENT, t_ns, link(t, "controller", "params")))
    return items


def vehicle_items(n: int = 12) -> Written:
    """Ground truth every 2 ms (interleaved with the controller's steps), a resend at 8 ms."""
    items: Written = []
    for k in range(n):
        t_ns = 2_000_000 * k
        t = t_ns * 1e-9
        items.append((schemas.GROUND_TRUTH, t_ns, state(t, -1.0 - k)))
        items.append(
            (schemas.VEHICLE_TIMING, t_ns, {"t_s": t, "latency_s": 4e-4, "wall_time_s": 1.7e9 + t})
        )
        if k == 4:
            items.append((schemas.LINK_EVENT, t_ns, link(t, "vehicle", "resend")))
    return items


def merged_sequence(path: Path) -> list[tuple[str, int, dict[str, Any]]]:
    """Every message of a log in file order."""
    log = read_log(path)
    rows = [
        (int(i), topic, int(t), m)
        for topic, data in log.topics.items()
        for i, t, m in zip(data.file_index, data.log_time_ns, data.messages, strict=True)
    ]
    return [(topic, t, m) for _, topic, t, m in sorted(rows, key=lambda r: r[0])]


def expected_merge(*inputs: Written) -> Written:
    """The merge by its definition: log time, then input order, then each input's order."""
    keyed = [
        (t, i, j, topic, m)
        for i, items in enumerate(inputs)
        for j, (topic, t, m) in enumerate(items)
    ]
    return [(topic, t, m) for t, _, _, topic, m in sorted(keyed, key=lambda r: r[:3])]


def test_interleaved_logs_merge_into_one_ordered_file(tmp_path: Path) -> None:
    ctl, veh, out = tmp_path / "controller.mcap", tmp_path / "vehicle.mcap", tmp_path / "run.mcap"
    ctl_items, veh_items = controller_items(), vehicle_items()
    write_log(ctl, ctl_items).close()
    write_log(veh, veh_items).close()

    counts = merge_logs([ctl, veh], out, metadata=METADATA, config_toml=CONFIG_TOML)

    log = read_log(out)
    assert log.truncated is False and log.stop_reason is None
    # every message, in log-time order; ties: controller first, each in its own write order
    assert merged_sequence(out) == expected_merge(ctl_items, veh_items)
    times = [t for _, t, _ in merged_sequence(out)]
    assert times == sorted(times)
    # per topic, the merged contents equal the inputs'
    inputs = [read_log(ctl), read_log(veh)]
    for topic in schemas.TOPICS:
        want = [
            (t, m)
            for lg in inputs
            for t, m in zip(lg.topics[topic].log_time_ns.tolist(), lg.messages(topic), strict=True)
        ]
        want.sort(key=lambda tm: tm[0])  # stable: the controller's first at equal times
        got = list(zip(log.topics[topic].log_time_ns.tolist(), log.messages(topic), strict=True))
        assert got == want, topic
        data = log.topics[topic]
        assert data.publish_time_ns.tolist() == data.log_time_ns.tolist()
        assert data.sequence.tolist() == list(range(1, len(data) + 1))
    assert [(m["source"], m["event"]) for m in log.messages(schemas.LINK_EVENT)] == [
        ("controller", "armed"),
        ("controller", "params"),
        ("vehicle", "resend"),
    ]
    # the counts returned are those of the file's summary, for every topic
    assert counts == summary_message_counts(out)
    assert list(counts) == list(schemas.TOPICS)
    assert counts[schemas.VEHICLE_STATE] == 6 and counts[schemas.GROUND_TRUTH] == 12
    assert counts[schemas.LINK_EVENT] == 3 and counts[schemas.TRACKER] == 0
    # metadata: the caller's record plus merged_from; the attachment
    assert list(log.metadata) == [schemas.RUN_METADATA_NAME]
    run = dict(log.run_metadata)
    merged_from = json.loads(run.pop("merged_from"))
    assert run == METADATA
    assert merged_from == [
        {"file": str(ctl), "truncated": False, "messages": len(ctl_items)},
        {"file": str(veh), "truncated": False, "messages": len(veh_items)},
    ]
    assert list(log.attachments) == [schemas.CONFIG_ATTACHMENT_NAME]
    assert log.config_toml == CONFIG_TOML
    assert not out.with_name(out.name + ".part").exists()


def test_input_order_decides_ties(tmp_path: Path) -> None:
    ctl, veh = tmp_path / "c.mcap", tmp_path / "v.mcap"
    write_log(ctl, controller_items(3)).close()
    write_log(veh, vehicle_items(3)).close()
    merge_logs([veh, ctl], tmp_path / "run.mcap", metadata={}, config_toml=None)
    seq = merged_sequence(tmp_path / "run.mcap")
    assert seq == expected_merge(vehicle_items(3), controller_items(3))
    assert seq[0][0] == schemas.GROUND_TRUTH  # the vehicle's t = 0 messages first now
    assert read_log(tmp_path / "run.mcap").attachments == {}  # config_toml=None: none


def test_truncated_input_is_merged_as_far_as_it_goes(tmp_path: Path) -> None:
    ctl, veh, out = tmp_path / "controller.mcap", tmp_path / "vehicle.mcap", tmp_path / "run.mcap"
    ctl_items = controller_items()
    veh_items = vehicle_items(40)
    write_log(ctl, ctl_items).close()
    # a flush every 5 writes; the process dies while writing
    full = tmp_path / "vehicle-full.mcap"
    w = write_log(full, veh_items, flush_interval_s=5.0, clock=FakeClock(1.0))
    on_disk = full.read_bytes()  # what a killed writer leaves: the flushed chunks, no footer
    veh.write_bytes(on_disk[: len(on_disk) * 2 // 3])  # cut anywhere: inside a chunk, say
    w.close()
    cut = read_log(veh)
    assert cut.truncated
    n_cut = sum(len(d) for d in cut.topics.values())
    assert 0 < n_cut < len(veh_items)

    counts = merge_logs([ctl, veh], out, metadata=METADATA, config_toml=CONFIG_TOML)

    log = read_log(out)
    assert log.truncated is False
    # the vehicle's part is a prefix of what it wrote (complete chunks, in write order)
    assert merged_sequence(out) == expected_merge(ctl_items, veh_items[:n_cut])
    assert counts[schemas.GROUND_TRUTH] == cut.count(schemas.GROUND_TRUTH) > 0
    merged_from = json.loads(log.run_metadata["merged_from"])
    assert merged_from == [
        {"file": str(ctl), "truncated": False, "messages": len(ctl_items)},
        {"file": str(veh), "truncated": True, "messages": n_cut},
    ]
    assert log.config_toml == CONFIG_TOML
    assert counts == summary_message_counts(out)


def test_refusals_leave_no_output(tmp_path: Path) -> None:
    ctl, out = tmp_path / "controller.mcap", tmp_path / "run.mcap"
    write_log(ctl, controller_items(2)).close()
    with pytest.raises(ValueError, match="at least one"):
        merge_logs([], out, metadata={}, config_toml=None)
    with pytest.raises(ValueError, match="must not be one of the inputs"):
        merge_logs([ctl], ctl, metadata={}, config_toml=None)
    with pytest.raises(ValueError, match="merged_from"):
        merge_logs([ctl], out, metadata={"merged_from": "[]"}, config_toml=None)
    with pytest.raises(LogReadError, match="no such file"):
        merge_logs([ctl, tmp_path / "missing.mcap"], out, metadata={}, config_toml=None)
    (tmp_path / "empty.mcap").write_bytes(b"")  # a process killed before its header
    with pytest.raises(LogReadError):
        merge_logs([ctl, tmp_path / "empty.mcap"], out, metadata={}, config_toml=None)
    assert not out.exists() and not out.with_name(out.name + ".part").exists()
    assert read_log(ctl).count(schemas.COMMAND) == 2  # the input is untouched


def test_merge_of_one_log_and_of_empty_logs(tmp_path: Path) -> None:
    ctl, empty, out = tmp_path / "c.mcap", tmp_path / "e.mcap", tmp_path / "run.mcap"
    write_log(ctl, controller_items(2)).close()
    write_log(empty, []).close()
    out.write_bytes(b"old content")  # overwritten
    counts = merge_logs([empty, ctl], out, metadata={}, config_toml=None)
    assert merged_sequence(out) == controller_items(2)
    assert sum(counts.values()) == len(controller_items(2))
    counts = merge_logs([empty], out, metadata={}, config_toml=None)
    assert sum(counts.values()) == 0 and read_log(out).truncated is False
