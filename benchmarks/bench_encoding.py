"""The encoding of the per-step topics, chosen on these figures (issue 11).

For one controller step of real tracker values (``/vehicle/state``, ``/reference``,
``/command``, ``/tracker``), per candidate encoding: the time to encode the four messages
[us] and the bytes they take, raw and after zstd (level 1, as ``logs.chunks`` writes chunks),
then the time to decode them back into columns for ``hytrack review``:

* ``json``: the dicts of ``logs.telemetry`` through ``orjson`` (what hytrack wrote
  before), decoded with ``orjson.loads``;
* ``cdr``: ROS 2 CDR, one ``struct.pack`` per message from the step record's floats
  (``logs.runlog``), decoded as one numpy structured array per batch (``logs.scan``);
* ``cdr from dicts``: the same bytes from the dicts (``TelemetryWriter.write``'s path).

Protobuf and flatbuffers (the other encodings Foxglove and PlotJuggler read) were not
measured: neither library is a dependency here, and a message of fixed-size float fields is
one ``struct.pack`` in CDR, which is the floor any of them could reach in Python.

    .venv/bin/python benchmarks/bench_encoding.py      # medians of 5 repeats, 5000 steps each
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import orjson
import zstandard

from logs import logsink, schemas, telemetry
from logs.runlog import _STEP_PACKERS

TOPICS = (schemas.VEHICLE_STATE, schemas.REFERENCE, schemas.COMMAND, schemas.TRACKER)


def _steps(n: int) -> list[tuple]:
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "unit"))
    from test_logsink import random_steps

    return random_steps(n)


def _messages(step: tuple) -> dict[str, dict]:
    t_us, state, ref, command, applied, diag = step
    t = t_us / 1e6
    return {
        schemas.VEHICLE_STATE: telemetry.vehicle_state_message(t, state),
        schemas.REFERENCE: telemetry.reference_message(t, ref),
        schemas.COMMAND: telemetry.command_message(t, command, *applied),
        schemas.TRACKER: telemetry.tracker_message(t, diag),
    }


def _median_us(fn, n: int, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) / n * 1e6)
    return statistics.median(times)


def main() -> None:
    n = 5000
    steps = _steps(n)
    dicts = [_messages(s) for s in steps]
    floats = [
        logsink.STEP_RECORD.unpack(logsink._pack_step(t, 0, s, r, c, a, d))[2:]
        for t, s, r, c, a, d in steps
    ]
    layouts = {t: schemas.TOPICS[t].layout for t in TOPICS}

    def json_encode() -> list[bytes]:
        return [orjson.dumps(m[t]) for m in dicts for t in TOPICS]

    def cdr_encode() -> list[bytes]:
        return [pack(t_us, f) for f in floats for pack in _STEP_PACKERS.values()
                for t_us in (0.0,)]  # fmt: skip

    def cdr_from_dicts() -> list[bytes]:
        return [layouts[t].encode(m[t]) for m in dicts for t in TOPICS]

    results = {}
    for name, fn in (
        ("json", json_encode),
        ("cdr", cdr_encode),
        ("cdr from dicts", cdr_from_dicts),
    ):
        data = fn()
        raw = sum(len(d) for d in data)
        packed = len(zstandard.ZstdCompressor(level=1).compress(b"".join(data)))
        results[name] = (_median_us(fn, n), raw / n, packed / n)
    json_data, cdr_data = json_encode(), cdr_encode()

    def json_decode() -> None:
        for d in json_data:
            orjson.loads(d)

    def cdr_decode() -> None:
        for i, t in enumerate(TOPICS):
            np.frombuffer(b"".join(cdr_data[i::4]), layouts[t].dtype)

    decode = {"json": _median_us(json_decode, n), "cdr": _median_us(cdr_decode, n)}
    print(f"one controller step, 4 topics ({', '.join(TOPICS)}), medians of 5 x {n} steps")
    head = ("encoding", "encode [us]", "bytes", "zstd-1 bytes", "decode [us]")
    print(f"  {head[0]:<16} {head[1]:>12} {head[2]:>8} {head[3]:>13} {head[4]:>12}")
    for name, (us, raw, packed) in results.items():
        dec = decode.get(name)
        dec_text = f"{dec:12.2f}" if dec is not None else f"{'-':>12}"
        print(f"  {name:<16} {us:12.2f} {raw:8.0f} {packed:13.0f} {dec_text}")


if __name__ == "__main__":
    main()
