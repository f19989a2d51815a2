"""hytrack review in constant memory: the writer's summary, the streamed one and the one of a
log read whole agree; decimation for display keeps every extremum; CSV streams the numbers."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from test_logs_review import write_pair_extras, write_run

from logs import schemas
from logs.display import DISPLAY_BUCKETS, DisplayLog, MinMaxDecimator
from logs.export_csv import write_csv, write_csv_file
from logs.reader import read_log
from logs.review import review_log
from logs.summary import summarize, summarize_file

SUMMARY_KEYS = (
    "t_start_s", "t_end_s", "duration_s", "ended_early", "jumps", "jump_count",
    "tracker_jump_flags", "position_error_m", "omega_error_rad_s", "max_abs_e3_omega0",
    "thrust_n", "height_loss_m", "height_loss_t_s", "series", "messages", "link_events",
)  # fmt: skip


@pytest.fixture(scope="module")
def pair_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("stream") / "pair.mcap"
    w = write_run(path, duration_s=30.0, dt_s=0.004, close=False)
    write_pair_extras(w)
    w.close()
    return path


def test_the_summary_the_writer_kept_is_the_summary_of_the_file(pair_log: Path) -> None:
    kept = summarize_file(pair_log)  # from the hytrack.summary metadata: no message read
    streamed = summarize_file(pair_log, display=DisplayLog(pair_log))  # chunk by chunk
    whole = summarize(read_log(pair_log))  # everything in memory
    for key in SUMMARY_KEYS:
        assert kept[key] == streamed[key] == whole[key], key
    assert kept["timing"] == streamed["timing"]
    assert kept["topic_stats"] == streamed["topic_stats"]


def test_a_window_streams_only_its_chunks_and_summarises_them(pair_log: Path) -> None:
    run = review_log(pair_log, t_from_s=10.0, t_to_s=12.5, display=False)
    assert run.summary["t_start_s"] == pytest.approx(10.0)
    assert run.summary["t_end_s"] == pytest.approx(12.5)
    assert run.summary["messages"][schemas.TRACKER] == 626  # 10.000 .. 12.500 s every 4 ms
    assert run.summary["selection_s"]["log_t_end_s"] == pytest.approx(30.0)


def test_decimation_keeps_every_extremum_and_a_fixed_size() -> None:
    """Any length in, at most buckets x (2 + 2 keys) rows out, with the series' exact
    maximum and minimum (and each bucket's) among them, at their times."""
    rng = np.random.default_rng(5)
    n = 400_000
    t = np.arange(n) * 0.004
    y = np.cumsum(rng.normal(size=n))
    y[123_457] = 1e6  # a one-sample spike
    y[300_001] = -1e6
    rows = np.zeros(n, dtype=[("y", "f8"), ("z", "f8")])
    rows["y"], rows["z"] = y, np.sin(t)
    d = MinMaxDecimator(200, lambda v: np.column_stack((v["y"], v["z"])))
    for i in range(0, n, 3_000):  # batches of a chunk's size, the width unknown in advance
        d.feed(t[i : i + 3_000], rows[i : i + 3_000])
    kt, kept = d.result()
    assert kept is not None and len(kept) <= 200 * 6
    assert kept["y"].max() == 1e6 and kt[np.argmax(kept["y"])] == t[123_457]
    assert kept["y"].min() == -1e6 and kt[np.argmin(kept["y"])] == t[300_001]
    assert kept["z"].max() == np.sin(t).max() and kept["z"].min() == np.sin(t).min()
    assert kt[0] == t[0] and kt[-1] == t[-1] and np.all(np.diff(kt) > 0)
    # every bucket's extrema are kept
    width = d.width
    bucket = np.floor((t - t[0]) / width).astype(int)
    for b in (0, 57, int(bucket[-1])):
        inside = bucket == b
        kin = np.floor((kt - t[0]) / width).astype(int) == b
        assert kept["y"][kin].max() == y[inside].max()
        assert kept["y"][kin].min() == y[inside].min()


def test_the_figures_draw_a_bounded_number_of_samples_with_the_extrema(pair_log: Path) -> None:
    run = review_log(pair_log)  # with display
    log = run.log
    full = read_log(pair_log)
    for topic, (buckets, _) in DISPLAY_BUCKETS.items():
        if full.count(topic):
            t, _ = log.series(topic, "t_s")
            assert len(t) <= buckets * 18
    _, e = log.series(schemas.TRACKER, "position_error_m")
    _, e_all = full.series(schemas.TRACKER, "position_error_m")
    assert e.max() == e_all.max() and e.min() == e_all.min()
    _, z = log.series(schemas.VEHICLE_STATE, "p_w_m[2]")
    _, z_all = full.series(schemas.VEHICLE_STATE, "p_w_m[2]")
    assert z.max() == z_all.max() and z.min() == z_all.min()
    values, counts = log.timing_ms(schemas.VEHICLE_TIMING)
    assert counts.sum() == full.count(schemas.VEHICLE_TIMING)
    latency = full.series(schemas.VEHICLE_TIMING, "latency_s")[1]
    assert values.max() == pytest.approx(1e3 * latency.max(), rel=1e-5)


def _rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_streamed_csv_is_the_csv_of_the_log_read_whole(pair_log: Path, tmp_path: Path) -> None:
    streamed = write_csv_file(pair_log, tmp_path / "s")
    whole = write_csv(read_log(pair_log), tmp_path / "w")
    assert [p.name for p in streamed] == [p.name for p in whole]
    for a, b in zip(streamed, whole, strict=True):
        assert _rows(a) == _rows(b), a.name
    # and the numbers read back exactly
    rows = _rows(tmp_path / "s" / "tracker.csv")
    col = rows[0].index("position_error_m")
    values = [float(r[col]) for r in rows[1:]]
    _, exact = read_log(pair_log).series(schemas.TRACKER, "position_error_m")
    assert values == exact.tolist()
    assert all(math.isfinite(v) for v in values)


def test_a_log_written_before_cdr_is_reviewed_and_drawn(tmp_path: Path) -> None:
    """Logs of earlier hytrack versions hold every topic as JSON: read, summarised, drawn."""
    import json

    from mcap.writer import Writer

    path = tmp_path / "old.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("hytrack.TrackerDiagnostics", "jsonschema", b"{}")
        cid = w.register_channel(schemas.TRACKER, "json", sid)
        for k in range(500):
            t = k * 0.004
            message = {"t_s": t, "h": 1, "jump": False, "V2": 1.0 / (1 + t),
                       "position_error_m": 1.0 / (1 + t), "omega_error_rad_s": 0.5,
                       "omega0_b_rad_s": [0.0, 0.0, 0.0]}  # fmt: skip
            w.add_message(cid, round(t * 1e9), json.dumps(message).encode(), round(t * 1e9))
        w.finish()
    run = review_log(path)
    assert run.summary["position_error_m"]["initial"] == 1.0
    assert run.summary["messages"][schemas.TRACKER] == 500
    t, e = run.log.series(schemas.TRACKER, "position_error_m")
    assert e.max() == 1.0 and len(t) <= 500
