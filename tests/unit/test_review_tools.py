"""``hytrack review``'s tools: time range, per-topic statistics, figures, CSV, HTML, A/B compare.

Synthetic logs from ``test_logs_review.write_run`` (every topic, validated against the schemas)
whose answers are known: a 100 Hz run, a gap of lost messages injected where needed, a changed
gain for the comparison.
"""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from test_logs_review import CONFIG, main, write_pair_extras, write_run

from logs import schemas
from logs.compare import compare, config_differences, format_compare
from logs.export_csv import csv_file_name, flatten, numeric_topics, write_csv
from logs.plots import FIGURE_NAMES, TIMING_FIGURE, build_figures, timing_note, write_figures
from logs.reader import read_log
from logs.report_html import write_html
from logs.review import review_log
from logs.runs import run_labels
from logs.select import TimeRangeError, check_time_range, select_time_range
from logs.summary import format_topic_stats

GOLDEN = Path(__file__).parent / "golden"
DT_S = 0.01


@pytest.fixture(scope="module")
def logs_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A: 4 s at 100 Hz; B: kp 1.5 and 20 % more thrust; GAP: steps in (1.0, 1.1) lost."""
    d = tmp_path_factory.mktemp("review_tools")
    write_run(d / "a.mcap", duration_s=4.0, dt_s=DT_S)
    config_b = {**CONFIG, "tracker": {**CONFIG["tracker"], "kp": 1.5}}
    write_run(d / "b.mcap", duration_s=4.0, dt_s=DT_S, config=config_b, thrust_scale=1.2)
    write_run(d / "gap.mcap", duration_s=2.0, dt_s=DT_S, drop=lambda t: 1.005 < t < 1.095)
    return d


# ---------------------------------------------------------------------------------------------
# Time range
# ---------------------------------------------------------------------------------------------
def test_time_range_is_checked_against_the_span() -> None:
    span = (0.0, 4.0)
    assert check_time_range(span, None, None) is None
    assert check_time_range(span, 1.0, None) == (1.0, 4.0)
    assert check_time_range(span, None, 2.5) == (0.0, 2.5)
    for t_from, t_to, option in [
        (-1.0, None, "--from"),
        (None, 4.5, "--to"),
        (math.nan, None, "--from"),
        (5.0, None, "--from"),
    ]:
        with pytest.raises(TimeRangeError) as e:
            check_time_range(span, t_from, t_to)
        assert str(e.value).startswith(option) and "[0, 4] s" in str(e.value)
    with pytest.raises(TimeRangeError, match="--from must be before --to"):
        check_time_range(span, 3.0, 2.0)
    with pytest.raises(TimeRangeError, match="no messages"):
        check_time_range(None, 1.0, None)


def test_selection_keeps_only_the_window(logs_dir: Path) -> None:
    log = read_log(logs_dir / "a.mcap")
    part = select_time_range(log, 1.0, 2.5)
    for name, data in part.topics.items():
        t = data.t_s
        assert len(t) == 0 or (t.min() >= 1.0 - 1e-12 and t.max() <= 2.5 + 1e-12), name
    assert part.count(schemas.TRACKER) == 151  # 1.00, 1.01, ..., 2.50
    assert part.count(schemas.JUMP_EVENT) == 0  # the jump at t = 0 is outside
    assert log.count(schemas.TRACKER) == 401  # the original is untouched
    t, e = part.series(schemas.TRACKER, "position_error_m")
    t_all, e_all = log.series(schemas.TRACKER, "position_error_m")
    k = np.flatnonzero((t_all >= 1.0 - 1e-12) & (t_all <= 2.5 + 1e-12))
    assert np.array_equal(e, e_all[k]) and np.array_equal(t, t_all[k])


def test_range_changes_summary_and_figures(logs_dir: Path) -> None:
    whole = review_log(logs_dir / "a.mcap")
    part = review_log(logs_dir / "a.mcap", t_from_s=1.0, t_to_s=2.5)
    s = part.summary
    assert s["t_start_s"] == pytest.approx(1.0) and s["t_end_s"] == pytest.approx(2.5)
    assert s["selection_s"] == {"from": 1.0, "to": 2.5, "log_t_start_s": 0.0, "log_t_end_s": 4.0}
    assert whole.summary["selection_s"] is None
    assert s["jump_count"] == 0 and whole.summary["jump_count"] == 1
    # the statistics are those of the samples in the window
    t, e = whole.log.series(schemas.TRACKER, "position_error_m")
    inside = (t >= 1.0 - 1e-12) & (t <= 2.5 + 1e-12)
    k = int(np.argmax(np.where(inside, e, -1.0)))
    assert s["position_error_m"]["max"] == e[k] < whole.summary["position_error_m"]["max"]
    assert s["position_error_m"]["t_max_s"] == t[k]
    assert s["position_error_m"]["initial"] == e[np.flatnonzero(inside)[0]]
    assert [r["t_s"] for r in s["series"]] == [1.0, 2.0, 2.5]
    assert s["topic_stats"][schemas.TRACKER]["count"] == 151

    for run, (lo, hi) in ((whole, (0.0, 4.0)), (part, (1.0, 2.5))):
        figs = build_figures([run])
        for name in (FIGURE_NAMES[1], FIGURE_NAMES[3], FIGURE_NAMES[4]):
            ax = figs[name].axes[0]
            x0, x1 = ax.get_xlim()
            margin = 0.011 * (hi - lo)
            assert lo - margin <= x0 < lo and hi < x1 <= hi + margin, name
            curve = ax.get_lines()[0].get_xdata()
            assert min(curve) == pytest.approx(lo) and max(curve) == pytest.approx(hi), name
        # jump lines (vertical, axvline) only where the window holds the jump
        lines = figs[FIGURE_NAMES[1]].axes[0].get_lines()
        verticals = [ln for ln in lines if ln.get_linestyle() == "--"]
        assert len(verticals) == (1 if run is whole else 0)


def test_range_options_refused_in_one_line(
    logs_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = str(logs_dir / "a.mcap")
    for args, needle in [
        (["--from", "-1"], "--from must be a time in [0, 4] s"),
        (["--to", "9"], "--to must be a time in [0, 4] s"),
        (["--from", "3", "--to", "1"], "--from must be before --to"),
        (["--from", "abc"], "argument --from: must be a time in seconds"),
        (["--to", "nan"], "--to must be a time in [0, 4] s"),
    ]:
        assert main([log, *args]) == 2, args
        captured = capsys.readouterr()
        assert captured.out == ""
        assert captured.err.count("\n") == 1 and needle in captured.err, captured.err
        assert captured.err.startswith("hytrack review: error: ")


# ---------------------------------------------------------------------------------------------
# Per-topic statistics
# ---------------------------------------------------------------------------------------------
def test_stats_of_a_regular_log(logs_dir: Path) -> None:
    stats = review_log(logs_dir / "a.mcap", display=False).summary["topic_stats"]
    s = stats[schemas.TRACKER]
    assert s["count"] == 401
    assert s["rate_hz"] == pytest.approx(100.0)
    assert s["first_s"] == 0.0 and s["last_s"] == pytest.approx(4.0)
    assert s["median_period_s"] == pytest.approx(DT_S)
    assert s["max_gap_s"] == pytest.approx(DT_S, abs=2e-9) and s["gaps"] == 0
    assert stats[schemas.JUMP_EVENT]["count"] == 1 and stats[schemas.JUMP_EVENT]["rate_hz"] is None
    assert (
        stats[schemas.VEHICLE_TIMING]["count"] == 0 and stats[schemas.VEHICLE_TIMING]["gaps"] == 0
    )


def test_stats_detect_an_injected_gap(logs_dir: Path) -> None:
    stats = review_log(logs_dir / "gap.mcap", display=False).summary["topic_stats"]
    for topic in (schemas.VEHICLE_STATE, schemas.TRACKER, schemas.COMMAND, schemas.VEHICLE_POSE):
        s = stats[topic]
        assert s["count"] == 201 - 9, topic  # 1.01 .. 1.09 lost
        assert s["gaps"] == 1, topic
        assert s["max_gap_s"] == pytest.approx(0.1, abs=1e-6), topic
        assert s["max_gap_at_s"] == pytest.approx(1.0, abs=1e-6), topic
    text = format_topic_stats(stats)
    row = next(line for line in text.splitlines() if line.split()[0] == schemas.TRACKER)
    assert row.split()[-1] == "1" and "0.1000" in row


def test_equal_log_times_are_not_gaps(tmp_path: Path) -> None:
    """/ctl/timing logs several ticks at the same simulated time: not a lost-packet signature."""
    path = tmp_path / "ticks.mcap"
    w = write_run(path, duration_s=1.0, dt_s=0.01, close=False)
    for k in range(100):
        t_ns = (k // 2) * 10_000_000  # two ticks per state
        w.write(
            schemas.CONTROLLER_TIMING,
            t_ns,
            {"t_s": t_ns * 1e-9, "jitter_s": 0.0, "wall_time_s": 0.0},
        )
    w.close()
    s = review_log(path, display=False).summary["topic_stats"][schemas.CONTROLLER_TIMING]
    assert s["count"] == 100 and s["gaps"] == 0
    assert s["median_period_s"] == pytest.approx(0.01)


def test_stats_on_a_truncated_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "open.mcap"
    w = write_run(path, duration_s=2.0, dt_s=DT_S, close=False, drop=lambda t: 0.505 < t < 0.595)
    w.flush()  # on disk as after a crash: no summary, no footer
    assert main([str(path), "--topics"]) == 0
    captured = capsys.readouterr()
    assert "truncated" in captured.err and "TRUNCATED" in captured.out
    row = next(line for line in captured.out.splitlines() if line.split()[:1] == ["/tracker"])
    assert row.split()[1] == str(201 - 9) and row.split()[-1] == "1"
    assert main([str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["truncated"] is True and out["topic_stats"]["/tracker"]["gaps"] == 1
    w.close()


# ---------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------
def test_figures_and_the_timing_note(tmp_path: Path, logs_dir: Path) -> None:
    runs = [review_log(logs_dir / "a.mcap")]
    assert list(build_figures(runs)) == list(FIGURE_NAMES)  # lockstep: no timing figure
    note = timing_note(runs)
    assert note is not None and TIMING_FIGURE in note and "/sitl/timing" in note

    pair = tmp_path / "pair.mcap"
    w = write_run(pair, duration_s=1.0, dt_s=DT_S, close=False)
    write_pair_extras(w)
    w.close()
    paths, notes = write_figures([review_log(pair)], tmp_path / "realtime", dpi=40)
    assert [p.name for p in paths] == [*FIGURE_NAMES, TIMING_FIGURE] and notes == []
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5_000, p.name
    hist = build_figures([review_log(pair)])[TIMING_FIGURE].axes[0]
    assert sum(patch.get_height() for patch in hist.patches) == 100  # every latency sample


def test_h_v2_figure_marks_the_jumps(logs_dir: Path, tmp_path: Path) -> None:
    path = tmp_path / "jumps.mcap"
    write_run(path, duration_s=2.0, dt_s=DT_S, jump_times_s=(0.5, 1.5))
    fig = build_figures([review_log(path)])[FIGURE_NAMES[4]]
    h_ax = fig.axes[0]
    jumps = [ln.get_xdata()[0] for ln in h_ax.get_lines() if ln.get_linestyle() == "--"]
    assert jumps == pytest.approx([0.5, 1.5])
    step = h_ax.get_lines()[0].get_ydata()
    assert set(np.unique(step)) == {-1.0, 1.0}


# ---------------------------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------------------------
def test_flatten_uses_foxglove_paths() -> None:
    msg = {"t_s": 1.0, "p": [1, 2], "pose": {"position": {"x": 3.5}}, "ok": True}
    assert list(flatten(msg)) == [
        ("t_s", 1.0),
        ("p[0]", 1),
        ("p[1]", 2),
        ("pose.position.x", 3.5),
        ("ok", True),
    ]
    assert csv_file_name("/sitl/ground_truth") == "sitl_ground_truth.csv"


def test_csv_round_trip_equals_the_log(logs_dir: Path, tmp_path: Path) -> None:
    log = read_log(logs_dir / "a.mcap")
    assert set(numeric_topics(log)) == {
        schemas.VEHICLE_STATE,
        schemas.REFERENCE,
        schemas.COMMAND,
        schemas.TRACKER,
    }  # the poses, /tf, /log and /events/jump carry text
    paths = write_csv(log, tmp_path / "csv")
    assert sorted(p.name for p in paths) == ["command.csv", "reference.csv", "tracker.csv",
                                              "vehicle_state.csv"]  # fmt: skip
    for topic in numeric_topics(log):
        with open(tmp_path / "csv" / csv_file_name(topic), newline="") as f:
            rows = list(csv.reader(f))
        header, body = rows[0], rows[1:]
        assert header[:2] == ["t_s", "log_time_ns"]
        assert len(body) == log.count(topic)
        assert [int(r[1]) for r in body] == log.topics[topic].log_time_ns.tolist()
        for j, column in enumerate(header):
            if column == "log_time_ns":
                continue
            _, values = log.series(topic, column)
            got = np.array([float(r[j]) for r in body])
            assert np.array_equal(got, values.astype(np.float64)), (topic, column)
    with open(tmp_path / "csv" / "tracker.csv", newline="") as f:
        tracker_header = next(csv.reader(f))
    assert "p0_w_m[2]" in tracker_header and "q1[3]" in tracker_header


def test_csv_of_chosen_topics_and_window(logs_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "chosen"
    code = main([str(logs_dir / "a.mcap"), "--from", "1", "--to", "2", "--csv", str(out),
                 "--topic", "/events/jump", "--topic", "/command", "--json"])  # fmt: skip
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["command.csv", "events_jump.csv"]
    with open(out / "command.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert len(rows) == 1 + 101 and float(rows[1][0]) == pytest.approx(1.0)
    with open(out / "events_jump.csv", newline="") as f:
        assert len(list(csv.reader(f))) == 1  # the header only: the jump at t = 0 is outside


def test_csv_unknown_topic_and_topic_without_csv(
    logs_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = str(logs_dir / "a.mcap")
    assert main([log, "--csv", str(tmp_path / "x"), "--topic", "/nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--topic: no topic '/nope'" in err and "/tracker" in err
    assert main([log, "--topic", "/tracker"]) == 2
    assert "--topic needs --csv DIR" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# HTML
# ---------------------------------------------------------------------------------------------
_SCRIPT_SRC = re.compile(r"<script[^>]*\bsrc\s*=", re.IGNORECASE)


def _plot_data(text: str, div: str) -> list[dict]:
    """The traces of the plot in ``<div id="hytrack-{div}">``, as plotly.js receives them."""
    m = re.search(rf'Plotly\.newPlot\(\s*"hytrack-{div}",\s*', text)
    assert m is not None, div
    start = m.end()
    data, _ = json.JSONDecoder().raw_decode(text, start)
    return data


def _summary_json(text: str) -> object:
    m = re.search(
        r'<script type="application/json" id="hytrack-summary">(.*?)</script>', text, re.S
    )
    assert m is not None
    return json.loads(m.group(1).replace("<\\/", "</"))


def test_html_is_self_contained_and_holds_the_data(logs_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "report.html"
    assert main([str(logs_dir / "gap.mcap"), "--html", str(out), "--json"]) == 0
    text = out.read_text(encoding="utf-8")
    assert _SCRIPT_SRC.search(text) is None  # nothing loaded from elsewhere
    assert not re.search(r"""<link[^>]+href=["']?https?:""", text)
    assert "Plotly.newPlot" in text and len(text) > 3_000_000  # plotly.js is inlined
    for name in ("fig1", "fig2", "fig3", "height", "thrust_torque", "h_V2"):
        assert f'id="hytrack-{name}"' in text, name
    assert 'id="hytrack-timing"' not in text and "skipped: no /sitl/timing" in text
    log = read_log(logs_dir / "gap.mcap")
    _, e = log.series(schemas.TRACKER, "position_error_m")
    assert all(json.dumps(float(v)) in text for v in e[::37])  # the samples themselves
    summary = _summary_json(text)
    assert summary["topic_stats"]["/tracker"]["gaps"] == 1
    assert summary["position_error_m"]["final"] == pytest.approx(float(e[-1]))
    assert "rate_hz = 100" in text  # the config.toml attachment
    assert "gaps &gt; 2x median" in text or "gaps > 2x median" in text


def test_html_of_a_window_and_of_a_truncated_log(tmp_path: Path) -> None:
    path = tmp_path / "open.mcap"
    w = write_run(path, duration_s=2.0, dt_s=DT_S, close=False)
    w.flush()
    run = review_log(path, t_from_s=0.5, t_to_s=1.5)
    text = write_html([run], tmp_path / "r.html").read_text(encoding="utf-8")
    assert "TRUNCATED" in text and "selected t in [0.5, 1.5] s" in text
    for div in ("fig1", "fig2", "thrust_torque", "h_V2", "height"):
        times = [x for trace in _plot_data(text, div) for x in trace["x"] if x is not None]
        assert min(times) == pytest.approx(0.5) and max(times) == pytest.approx(1.5), div
    w.close()


# ---------------------------------------------------------------------------------------------
# A/B compare
# ---------------------------------------------------------------------------------------------
def test_config_differences() -> None:
    a = {"tracker": {"kp": 1.0, "kv": 2.0}, "rate_hz": 100}
    b = {"tracker": {"kp": 1.5, "kv": 2.0}, "extra": [1, 2]}
    assert config_differences(a, b) == [
        {"key": "tracker.kp", "a": 1.0, "b": 1.5},
        {"key": "rate_hz", "a": 100, "b": None},
        {"key": "extra", "a": None, "b": [1, 2]},
    ]
    assert config_differences(a, a) == []


def test_compare_reports_the_changed_gain(logs_dir: Path) -> None:
    a, b = review_log(logs_dir / "a.mcap"), review_log(logs_dir / "b.mcap")
    c = compare(a.summary, b.summary, "a.mcap", "b.mcap")
    assert c["config_differences"] == [{"key": "tracker.kp", "a": 1.0, "b": 1.5}]
    rows = {r["name"]: r for r in c["quantities"]}
    assert rows["thrust max"]["b"] == pytest.approx(1.2 * rows["thrust max"]["a"])
    assert rows["thrust max"]["diff"] == pytest.approx(0.2 * rows["thrust max"]["a"])
    assert rows["|p - pd| final"]["diff"] == pytest.approx(0.0)  # same errors written
    assert "latency p50" not in rows  # neither run has timing
    json.dumps(c, allow_nan=False)


def test_compare_text_is_golden(logs_dir: Path) -> None:
    a, b = review_log(logs_dir / "a.mcap"), review_log(logs_dir / "b.mcap")
    text = format_compare(compare(a.summary, b.summary, "a.mcap", "b.mcap")) + "\n"
    golden = GOLDEN / "review_compare.txt"
    assert text == golden.read_text(encoding="utf-8"), (
        "compare text changed; if intended: python tests/unit/golden/regenerate.py"
    )


def test_topic_stats_text_is_golden(logs_dir: Path) -> None:
    text = (
        format_topic_stats(review_log(logs_dir / "gap.mcap", display=False).summary["topic_stats"])
        + "\n"
    )
    assert text == (GOLDEN / "review_topics_gap.txt").read_text(encoding="utf-8")


def test_compare_on_the_command_line(
    logs_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a, b = str(logs_dir / "a.mcap"), str(logs_dir / "b.mcap")
    html_path = tmp_path / "ab.html"
    assert main([a, b, "--html", str(html_path), "--from", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "a.mcap (A) vs b.mcap (B)" in out and "tracker.kp" in out
    assert "a.mcap: t in [0.5, 4] s" in out
    # --plot draws these overlays (write_figures is the same for one run or two)
    legend = build_figures([review_log(logs_dir / "a.mcap", label="a.mcap"),
                            review_log(logs_dir / "b.mcap", label="b.mcap")])  # fmt: skip
    labels = [t.get_text() for t in legend[FIGURE_NAMES[1]].axes[0].get_legend().get_texts()]
    assert "a.mcap" in labels and "b.mcap" in labels
    text = html_path.read_text(encoding="utf-8")
    assert _SCRIPT_SRC.search(text) is None and "A/B comparison" in text
    assert "vehicle p (a.mcap)" in text and "vehicle p (b.mcap)" in text
    payload = _summary_json(text)
    assert payload["comparison"]["config_differences"][0]["key"] == "tracker.kp"

    assert main([a, b, "--json"]) == 0
    c = json.loads(capsys.readouterr().out)
    assert c["labels"] == ["a.mcap", "b.mcap"] and len(c["runs"]) == 2
    assert c["config_differences"] == [{"key": "tracker.kp", "a": 1.0, "b": 1.5}]

    assert main([a, b, a]) == 2
    assert "not 3" in capsys.readouterr().err


def test_compare_with_a_truncated_log(
    logs_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "open.mcap"
    w = write_run(path, duration_s=2.0, dt_s=DT_S, close=False)
    w.flush()
    assert main([str(logs_dir / "a.mcap"), str(path)]) == 0
    captured = capsys.readouterr()
    assert "open.mcap is TRUNCATED" in captured.out and "truncated" in captured.err
    w.close()


def test_run_labels_tell_same_names_apart(tmp_path: Path) -> None:
    assert run_labels([tmp_path / "a.mcap", tmp_path / "b.mcap"]) == ["a.mcap", "b.mcap"]
    assert run_labels([tmp_path / "x" / "run.mcap", tmp_path / "y" / "run.mcap"]) == [
        "x/run.mcap",
        "y/run.mcap",
    ]
    assert run_labels([tmp_path / "a.mcap", tmp_path / "a.mcap"]) == ["a.mcap (A)", "a.mcap (B)"]
