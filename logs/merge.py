"""Merge the MCAP logs of the two-process SITL pair into one hytrack log.

``hytrack fly`` runs the controller and the vehicle as two processes, each writing its own log
(the controller's topics; the vehicle's ``/sitl/*``; both ``/link``). :func:`merge_logs` reads
them with :func:`logs.reader.read_log` (so an input whose process was killed is merged as far as
its last complete chunk) and writes one file through :class:`logs.writer.TelemetryWriter`: every
message in log-time order, ``publish_time = log_time``, one ``hytrack.run`` metadata record
(the caller's, plus ``merged_from``) and the ``config.toml`` attachment.

Order
-----
Messages are sorted by log time; messages of equal log time keep the order of the inputs (as
given), then each input's own file order (the order its writer wrote them in; see
``TopicData.file_index``). MCAP sequence numbers are renumbered 1, 2, ... per channel by the
writer, so ``/link`` events of both processes count up together.

``python -m logs.merge`` times a merge of 20 s of a 250 Hz pair run on this machine.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from logs import schemas
from logs.reader import LogData, read_log
from logs.writer import TelemetryWriter

__all__ = ["MERGED_FROM_KEY", "merge_logs"]

#: Metadata key added by :func:`merge_logs`: a JSON list of ``{file, truncated, messages}``.
MERGED_FROM_KEY = "merged_from"


def merge_logs(
    inputs: Sequence[Path],
    output: Path,
    *,
    metadata: dict[str, str],
    config_toml: str | None,
) -> dict[str, int]:
    """Merge hytrack MCAP logs into one, in log-time order.

    Parameters
    ----------
    inputs : sequence of Path
        The logs to merge, complete or truncated; at equal log times earlier inputs come first.
    output : Path
        The merged log; overwritten if it exists. Written to ``<output>.part`` first and renamed
        once finished, so a failed merge never leaves a complete-looking file. Must not be one
        of the inputs.
    metadata : dict[str, str]
        The ``hytrack.run`` metadata record of the merged file (see ``logs.writer.run_metadata``);
        the key ``merged_from`` is added: a JSON list with one ``{"file": str, "truncated":
        bool, "messages": int}`` per input, in input order.
    config_toml : str or None
        The ``config.toml`` attachment of the merged file (None: no attachment).

    Returns
    -------
    dict[str, int]
        Messages written per topic, for every topic of :data:`logs.schemas.TOPICS` (0 for those
        without messages); equals ``logs.reader.summary_message_counts(output)``.

    Raises
    ------
    ValueError
        No inputs, ``output`` among the inputs, ``merged_from`` already in ``metadata``, or an
        input holding messages on a topic the writer does not know.
    logs.reader.LogReadError
        An input is missing or not an MCAP file (nothing is written then).
    """
    if not inputs:
        raise ValueError("merge_logs needs at least one input log")
    output = Path(output)
    paths = [Path(p) for p in inputs]
    if any(_same_file(p, output) for p in paths):
        raise ValueError(f"the merged log {output} must not be one of the inputs")
    if MERGED_FROM_KEY in metadata:
        raise ValueError(f"metadata already has the key {MERGED_FROM_KEY!r} (merge_logs sets it)")

    logs = [read_log(p) for p in paths]  # read everything before writing anything
    for log in logs:
        unknown = sorted(t for t, d in log.topics.items() if len(d) and t not in schemas.TOPICS)
        if unknown:
            raise ValueError(f"{log.path}: messages on unknown topics {unknown}")

    topics, messages, order = _merged_order(logs)
    merged_from = [
        {"file": str(log.path), "truncated": log.truncated, "messages": _count(log)} for log in logs
    ]
    part = output.with_name(output.name + ".part")
    counts = dict.fromkeys(schemas.TOPICS, 0)
    try:
        with TelemetryWriter(
            part,
            metadata={**metadata, MERGED_FROM_KEY: json.dumps(merged_from)},
            config_toml=config_toml,
        ) as writer:
            write = writer.write
            for k in order.tolist():
                topic, t_ns, message = messages[k]
                write(topics[topic], t_ns, message)
                counts[topics[topic]] += 1
        os.replace(part, output)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return counts


def _count(log: LogData) -> int:
    return sum(len(d) for d in log.topics.values())


def _merged_order(logs: Sequence[LogData]) -> tuple[list[str], list[tuple[int, int, Any]], Any]:
    """Every message of ``logs`` and the permutation that puts them in merged order.

    Returns ``(topics, messages, order)``: ``messages[k] = (topic index, log_time_ns, message)``
    and ``order`` the indexes of ``messages`` sorted by (log time, input, file position).
    """
    topics: list[str] = []
    topic_index: dict[str, int] = {}
    messages: list[tuple[int, int, Any]] = []
    times, sources, positions = [], [], []
    for i, log in enumerate(logs):
        for topic, data in log.topics.items():
            if not len(data):
                continue
            ti = topic_index.setdefault(topic, len(topics))
            if ti == len(topics):
                topics.append(topic)
            messages += zip([ti] * len(data), data.log_time_ns.tolist(), data.messages, strict=True)
            times.append(data.log_time_ns)
            sources.append(np.full(len(data), i, np.int64))
            positions.append(data.file_index)
    if not messages:
        return topics, messages, np.empty(0, np.int64)
    # np.lexsort: the last key is the primary one
    order = np.lexsort((np.concatenate(positions), np.concatenate(sources), np.concatenate(times)))
    return topics, messages, order


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (b.exists() and a.samefile(b))
    except OSError:
        return False


# ---------------------------------------------------------------------------------------------
# Benchmark
# ---------------------------------------------------------------------------------------------
def _write_pair_logs(directory: Path, duration_s: float, rate_hz: float) -> list[Path]:
    """Synthetic controller and vehicle logs of a pair run (the topics each writes per step)."""
    import math

    def vec(x: float) -> list[float]:
        return [math.sin(x), math.cos(x) / 3.0, x * 1e-3 + 0.1]

    q = [math.cos(0.2), 0.0, 0.0, math.sin(0.2)]
    n = round(duration_s * rate_hz)
    ctl, veh = directory / "controller.mcap", directory / "vehicle.mcap"
    with (
        TelemetryWriter(ctl, metadata={}, config_toml=None) as wc,
        TelemetryWriter(veh, metadata={}, config_toml=None) as wv,
    ):
        wc.write(
            schemas.LINK_EVENT,
            0,
            {"t_s": 0.0, "source": "controller", "event": "armed", "detail": ""},
        )
        for k in range(n + 1):
            t_ns = round(k * 1e9 / rate_hz)
            t = t_ns * 1e-9
            state = {
                "t_s": t,
                "p_w_m": vec(t),
                "v_w_m_s": vec(2 * t),
                "q_wb": q,
                "omega_b_rad_s": vec(3 * t),
            }
            wv.write(schemas.GROUND_TRUTH, t_ns, state)
            wv.write(
                schemas.VEHICLE_TIMING,
                t_ns,
                {"t_s": t, "latency_s": 4e-4 + 1e-5 * (k % 7), "wall_time_s": 1.7e9 + t},
            )
            wc.write(schemas.VEHICLE_STATE, t_ns, state)
            wc.write(
                schemas.REFERENCE,
                t_ns,
                {
                    "t_s": t,
                    "p_w_m": vec(t),
                    "v_w_m_s": vec(t),
                    "a_w_m_s2": vec(t),
                    "jerk_w_m_s3": vec(t),
                    "snap_w_m_s4": vec(t),
                },
            )
            wc.write(
                schemas.COMMAND,
                t_ns,
                {
                    "t_s": t,
                    "thrust_n": 9.81 + t,
                    "torque_b_nm": vec(t),
                    "thrust_applied_n": 9.81,
                    "torque_applied_b_nm": vec(t),
                    "saturated": False,
                },
            )
            wc.write(
                schemas.TRACKER,
                t_ns,
                {
                    "t_s": t,
                    "h": 1,
                    "jump": False,
                    "V0": 1.0 + t,
                    "V1": 2.0 + t,
                    "V2": 3.0 + t,
                    "jump_gap": 0.5 * t,
                    "p0_w_m": vec(t),
                    "v0_w_m_s": vec(t),
                    "position_error_m": 1.0 / (1.0 + t),
                    "q0_wb": q,
                    "q1": q,
                    "omega0_b_rad_s": vec(t),
                    "omega0_dot_b_rad_s2": vec(t),
                    "omega1_star_rad_s": vec(t),
                    "omega1_rad_s": vec(t),
                    "omega_error_rad_s": 0.1 / (1.0 + t),
                    "T0_n": 9.81 + t,
                    "thrust_dir_w": vec(t),
                },
            )
            wc.write(schemas.VEHICLE_POSE, t_ns, schemas.pose_in_frame(t_ns, vec(t), q))
            wc.write(schemas.REFERENCE_POSE, t_ns, schemas.pose_in_frame(t_ns, vec(t), q))
            wc.write(
                schemas.CONTROLLER_TIMING,
                t_ns,
                {"t_s": t, "jitter_s": 1e-5 * ((k % 5) - 2), "wall_time_s": 1.7e9 + t},
            )
    return [ctl, veh]


def _benchmark(duration_s: float = 20.0, rate_hz: float = 250.0) -> dict[str, float]:
    """Wall time of :func:`merge_logs` on synthetic pair logs [s] and the message count."""
    import tempfile
    import time

    with tempfile.TemporaryDirectory() as d:
        inputs = _write_pair_logs(Path(d), duration_s, rate_hz)
        t0 = time.perf_counter()
        counts = merge_logs(inputs, Path(d) / "run.mcap", metadata={}, config_toml="a = 1\n")
        elapsed = time.perf_counter() - t0
        t0 = time.perf_counter()
        for p in inputs:
            read_log(p)
        read_s = time.perf_counter() - t0
    return {"messages": float(sum(counts.values())), "merge_s": elapsed, "read_inputs_s": read_s}


if __name__ == "__main__":  # pragma: no cover
    result = _benchmark()
    print(
        f"merged {result['messages']:.0f} messages (20 s at 250 Hz) in {result['merge_s']:.3f} s"
        f" (reading the inputs alone: {result['read_inputs_s']:.3f} s)"
    )
