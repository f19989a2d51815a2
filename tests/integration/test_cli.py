"""The command line as a user runs it: a real process, its output, its files."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from conftest import run_hytrack as hytrack


@pytest.fixture(scope="module")
def paper_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess]:
    d = tmp_path_factory.mktemp("sim")
    log = d / "paper.mcap"
    proc = hytrack("sim", "--scenario", "paper", "--duration", "6", "--log", str(log), cwd=d)
    return log, proc


def test_sim_runs_the_paper_scenario_and_prints_a_summary(paper_log) -> None:
    log, proc = paper_log
    assert proc.returncode == 0, proc.stderr
    assert log.exists() and log.stat().st_size > 10_000
    out = proc.stdout
    assert "jumps        1" in out
    assert "t = 0.0000 s  h 1 -> -1" in out
    assert f"log: {log}" in out
    assert "Traceback" not in proc.stderr


def test_review_json_has_the_promised_figures(paper_log, tmp_path: Path) -> None:
    log, _ = paper_log
    proc = hytrack("review", str(log), "--json", "--plot", str(tmp_path / "plots"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["params"]["tracker"]["K"] == 5.0 and s["params"]["tracker"]["delta"] == 1.0
    assert s["params"]["tracker"]["rate_hz"] == 250.0
    assert s["params"]["vehicle"]["physics_rate_hz"] == 1000.0
    assert s["duration_s"] == pytest.approx(6.0)
    assert [(j["t_s"], j["h_before"], j["h_after"]) for j in s["jumps"]] == [(0.0, 1, -1)]
    pe = s["position_error_m"]
    assert pe["initial"] == pytest.approx(2**0.5) and pe["final"] < 0.1
    assert pe["t_below_0.1"] is not None and pe["t_below_0.1"] < 6.0
    assert s["omega_error_rad_s"]["max"] > 10.0  # the Section V transient
    assert s["max_abs_e3_omega0"] < 1e-12
    assert 0.05 < s["height_loss_m"] < 0.5
    assert s["thrust_n"]["min"] > 0
    assert [row["t_s"] for row in s["series"]][:4] == [0.0, 1.0, 2.0, 5.0]
    assert s["messages"]["/tracker"] == 1501
    pngs = sorted(p.name for p in (tmp_path / "plots").glob("*.png"))
    assert pngs == [
        "fig1_omega_error.png",
        "fig2_position_error.png",
        "fig3_trajectory_3d.png",
        "fig4_thrust_torque.png",
        "fig5_h_V2.png",
    ]  # no fig6_timing.png: a single-process run has no real-time timing


def test_config_prints_toml_that_sim_accepts(tmp_path: Path) -> None:
    proc = hytrack("config", "--scenario", "hover", cwd=tmp_path)
    assert proc.returncode == 0 and "[tracker]" in proc.stdout
    cfg = tmp_path / "hover.toml"
    cfg.write_text(proc.stdout.replace("duration_s = 20.0", "duration_s = 0.5"))
    run = hytrack("sim", "--config", str(cfg), "--log", str(tmp_path / "h.mcap"), cwd=tmp_path)
    assert run.returncode == 0, run.stderr


@pytest.mark.parametrize(
    ("toml", "needle"),
    [
        ("[tracker]\ndelta = 100.0\n", "tracker.delta"),
        ("[tracker]\nK = 12.0\n", "tracker.K"),
        ("[initial]\nq = [2.0, 0.0, 0.0, 0.0]\n", "initial.q"),
        ("[tracker\n", "not valid TOML"),
    ],
)
def test_bad_config_is_one_clear_line(tmp_path: Path, toml: str, needle: str) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text(toml)
    proc = hytrack("sim", "--config", str(cfg), "--duration", "1", cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hytrack: error: ") and needle in lines[0]
    assert not list(tmp_path.glob("runs/*.mcap"))  # refused before anything is written


def test_review_of_a_missing_file_is_one_clear_line(tmp_path: Path) -> None:
    proc = hytrack("review", str(tmp_path / "none.mcap"), cwd=tmp_path)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "args",
    [
        ("sim", "--duration", "abc"),
        ("flyy",),
        ("fly", "--base-port", "x"),
        (),
        ("sim", "--disturbance", "force=1,2"),
        ("fly", "--disturbance", "period=0"),
    ],
)
def test_bad_arguments_are_one_clear_line(tmp_path: Path, args: tuple[str, ...]) -> None:
    proc = hytrack(*args, cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hytrack: error: ")
    assert "Traceback" not in proc.stderr
