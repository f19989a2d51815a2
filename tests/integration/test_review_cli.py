"""``hytrack review`` as a user runs it on a real ``hytrack sim`` log: time range, CSV, HTML,
per-topic statistics and an A/B comparison, each through a real process."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import run_hytrack as hytrack

from logs.reader import read_log


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("review_cli")
    log = d / "paper.mcap"
    proc = hytrack("sim", "--scenario", "paper", "--duration", "2", "--log", str(log), cwd=d)
    assert proc.returncode == 0, proc.stderr
    return log


def test_window_csv_and_html_of_a_sim_run(sim_log: Path, tmp_path: Path) -> None:
    csv_dir, html_path = tmp_path / "csv", tmp_path / "report.html"
    proc = hytrack("review", str(sim_log), "--from", "0.5", "--to", "1.5", "--json", "--csv",
                   str(csv_dir), "--html", str(html_path), cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["selection_s"]["from"] == 0.5 and s["selection_s"]["to"] == 1.5
    assert s["t_start_s"] == pytest.approx(0.5) and s["t_end_s"] == pytest.approx(1.5)
    assert s["jump_count"] == 0  # the paper's jump is at t = 0
    stats = s["topic_stats"]["/tracker"]
    assert stats["count"] == 251 and stats["gaps"] == 0  # 250 Hz, 0.5 .. 1.5 s, lockstep
    assert stats["rate_hz"] == pytest.approx(250.0)

    log = read_log(sim_log)
    t, e = log.series("/tracker", "position_error_m")
    inside = (t >= 0.5 - 1e-9) & (t <= 1.5 + 1e-9)
    with open(csv_dir / "tracker.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == int(inside.sum())
    got = np.array([float(r["position_error_m"]) for r in rows])
    assert np.array_equal(got, e[inside])  # exact: shortest round-trip decimals
    assert sorted(p.name for p in csv_dir.iterdir()) == [
        "command.csv", "reference.csv", "tracker.csv", "vehicle_state.csv",
    ]  # fmt: skip

    text = html_path.read_text(encoding="utf-8")
    assert re.search(r"<script[^>]*\bsrc\s*=", text, re.IGNORECASE) is None
    assert "Plotly.newPlot" in text and json.dumps(float(e[inside][-1])) in text


def test_topics_table_and_bad_range(sim_log: Path, tmp_path: Path) -> None:
    proc = hytrack("review", str(sim_log), "--topics", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    row = next(line for line in proc.stdout.splitlines() if line.split()[:1] == ["/tracker"])
    assert row.split()[1:3] == ["501", "250.00"]
    bad = hytrack("review", str(sim_log), "--to", "3", cwd=tmp_path)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.strip() == (
        "hytrack review: error: --to must be a time in [0, 2] s (the span of paper.mcap), got 3"
    )


def test_compare_a_run_with_itself(sim_log: Path, tmp_path: Path) -> None:
    proc = hytrack("review", str(sim_log), str(sim_log), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    c = json.loads(proc.stdout)
    assert c["config_differences"] == []
    assert all(r["diff"] in (0, 0.0, None) for r in c["quantities"])
    text = hytrack("review", str(sim_log), str(sim_log), cwd=tmp_path).stdout
    assert "config       identical" in text and "|p - pd| final" in text
