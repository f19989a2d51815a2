"""``logs.summary``, ``logs.review`` and ``logs.plots`` on synthetic logs whose answers are known
in closed form."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from hytrack import cli
from logs import schemas
from logs.reader import read_log
from logs.summary import format_summary, settle_time, summarize
from logs.writer import TelemetryWriter, run_metadata

W = math.sqrt(2.0) * 0.9  # Section V ellipse rate [rad/s]
CONFIG = {"tracker": {"K": 1.0, "delta": 0.5, "k": 2.0, "kp": 1.0, "kv": 2.0}, "rate_hz": 100}


def main(argv: list[str]) -> int:
    """``hytrack review ARGV`` through the command line; its exit status."""
    return cli.main(["review", *argv])


def reference(t: float) -> dict[str, list[float]]:
    """Section V ellipse x = cos wt, y = sqrt(2) sin wt, z = 0 and its derivatives."""
    c, s, r2 = math.cos(W * t), math.sin(W * t), math.sqrt(2.0)
    return {
        "p_w_m": [c, r2 * s, 0.0],
        "v_w_m_s": [-W * s, r2 * W * c, 0.0],
        "a_w_m_s2": [-(W**2) * c, -r2 * W**2 * s, 0.0],
        "jerk_w_m_s3": [W**3 * s, -r2 * W**3 * c, 0.0],
        "snap_w_m_s4": [W**4 * c, r2 * W**4 * s, 0.0],
    }


def realistic_error(t: float) -> np.ndarray:
    """p - pd: starts at [1, 0, 1], dips below the reference, converges slowly [m]."""
    return np.array(
        [
            math.exp(-0.6 * t) * math.cos(1.1 * t) + 0.03 * math.exp(-0.12 * t) * math.sin(W * t),
            0.9 * math.exp(-0.5 * t) * math.sin(1.1 * t)
            + 0.03 * math.exp(-0.12 * t) * math.cos(W * t),
            math.exp(-0.5 * t) * (1.0 - 1.5 * t),
        ]
    )


def realistic_omega_error(t: float) -> float:
    """|omega - omega0|: a fast transient after the jump at t = 0 [rad/s]."""
    return 1.2 * math.exp(-3.0 * t) + 14.0 * t * math.exp(-7.0 * t) + 2e-3 * math.exp(-0.3 * t)


def write_run(
    path: Path,
    *,
    duration_s: float = 20.0,
    dt_s: float = 0.01,
    error: Callable[[float], np.ndarray] = realistic_error,
    omega_error: Callable[[float], float] = realistic_omega_error,
    jump_times_s: tuple[float, ...] = (0.0,),
    close: bool = True,
    config: dict | None = None,
    drop: Callable[[float], bool] | None = None,
    thrust_scale: float = 1.0,
) -> TelemetryWriter:
    """Write a synthetic but self-consistent run on every topic (validated against schemas).

    ``config`` replaces ``CONFIG`` in the metadata; steps where ``drop(t)`` is true are left out
    (a run of lost messages); ``thrust_scale`` scales the commanded thrust.
    """
    w = TelemetryWriter(
        path,
        metadata=run_metadata(
            CONFIG if config is None else config, ["hytrack", "sim", "--synthetic"]
        ),
        config_toml="rate_hz = 100\n[tracker]\nK = 1.0\ndelta = 0.5\n",
        validate=True,
    )
    n = round(duration_s / dt_s)
    h = 1
    jumps_left = list(jump_times_s)
    for i in range(n + 1):
        t = i * dt_s
        t_ns = round(t * 1e9)
        ref = reference(t)
        e = error(t)
        p = [ref["p_w_m"][j] + float(e[j]) for j in range(3)]
        v = [ref["v_w_m_s"][j] for j in range(3)]
        ang = 0.3 * t
        q = [math.cos(ang / 2), 0.0, 0.0, math.sin(ang / 2)]
        omega0 = [0.2 * math.cos(t), 0.2 * math.sin(t), 0.0]
        we = omega_error(t)
        omega = [omega0[0] + we, omega0[1], omega0[2]]
        if drop is not None and drop(t):
            continue
        jump = bool(jumps_left) and t >= jumps_left[0] - 1e-12
        if jump:
            jumps_left.pop(0)
            w.write(
                schemas.JUMP_EVENT,
                t_ns,
                {
                    "t_s": t,
                    "h_before": h,
                    "h_after": -h,
                    "V2_before": 10.0,
                    "V2_after": 2.0,
                    "eta1": -1.0 * h,
                    "rule": "B",
                },
            )
            w.write_log(t_ns, schemas.LogLevel.INFO, f"jump h {h} -> {-h}", name="tracker")
            h = -h
        w.write(
            schemas.VEHICLE_STATE,
            t_ns,
            {"t_s": t, "p_w_m": p, "v_w_m_s": v, "q_wb": q, "omega_b_rad_s": omega},
        )
        w.write(schemas.REFERENCE, t_ns, {"t_s": t, **ref})
        thrust = thrust_scale * 9.81 * 0.5 * (1.0 + 0.5 * math.exp(-t))
        w.write(
            schemas.COMMAND,
            t_ns,
            {
                "t_s": t,
                "thrust_n": thrust,
                "torque_b_nm": [0.01, -0.02, 0.0],
                "thrust_applied_n": min(thrust, 7.0),
                "torque_applied_b_nm": [0.01, -0.02, 0.0],
                "saturated": thrust > 7.0,
            },
        )
        w.write(
            schemas.TRACKER,
            t_ns,
            {
                "t_s": t,
                "h": h,
                "jump": jump,
                "V0": 1.0,
                "V1": 2.0,
                "V2": 3.0,
                "jump_gap": 0.0,
                "p0_w_m": [float(x) for x in e],
                "v0_w_m_s": [0.0, 0.0, 0.0],
                "position_error_m": float(np.linalg.norm(e)),
                "q0_wb": [1.0, 0.0, 0.0, 0.0],
                "q1": q,
                "omega0_b_rad_s": omega0,
                "omega0_dot_b_rad_s2": [0.0, 0.0, 0.0],
                "omega1_star_rad_s": [0.0, 0.0, 0.0],
                "omega1_rad_s": [we, 0.0, 0.0],
                "omega_error_rad_s": we,
                "T0_n": thrust,
                "thrust_dir_w": [0.0, 0.0, 1.0],
                "horizon_s": 0.005,
                "latency_s": 0.0,
                "compensation_level": 0,
                "correction_rad_s": 0.0,
                "accel_estimate_w_m_s2": [0.0, 0.0, 0.0],
                "alpha_estimate_b_rad_s2": [0.0, 0.0, 0.0],
                "mass_estimate_kg": 1.5,
                "inertia_factor_b": [1.0, 1.0, 1.0],
            },
        )
        w.write(schemas.VEHICLE_POSE, t_ns, schemas.pose_in_frame(t_ns, p, q))
        w.write(schemas.REFERENCE_POSE, t_ns, schemas.pose_in_frame(t_ns, ref["p_w_m"], q))
    if close:
        w.close()
    return w


def exp_decay_up(t: float) -> np.ndarray:
    """|p - pd| = exp(-t), straight above the reference (no height loss)."""
    return np.array([0.0, 0.0, math.exp(-t)])


def exp_decay_down(t: float) -> np.ndarray:
    """|p - pd| = exp(-t), straight below the reference (height loss exp(0) = 1 m at t = 0)."""
    return np.array([0.0, 0.0, -math.exp(-t)])


@pytest.fixture(scope="module")
def exp_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("review") / "exp.mcap"
    write_run(
        path,
        duration_s=20.0,
        dt_s=0.02,
        error=exp_decay_up,
        omega_error=lambda t: 2.0 * math.exp(-5.0 * t),
        jump_times_s=(0.0, 3.0),
    )
    return path


def test_settle_time_is_when_the_error_stays_below() -> None:
    t = np.arange(6.0)
    e = np.array([1.0, 0.05, 0.5, 0.05, 0.04, 0.03])  # dips below, rises, then settles
    assert settle_time(t, e, 0.1) == 3.0
    assert settle_time(t, e, 2.0) == 0.0  # always below
    assert settle_time(t, e, 0.035) == 5.0  # only the last sample
    assert settle_time(t, e, 0.01) is None  # never
    assert settle_time(t, np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.2]), 0.1) is None
    assert settle_time(np.empty(0), np.empty(0), 0.1) is None


def test_summary_known_answers(exp_run: Path) -> None:
    s = summarize(read_log(exp_run))
    dt = 0.02
    assert s["truncated"] is False
    assert s["duration_s"] == pytest.approx(20.0)
    assert s["params"] == CONFIG
    assert s["params"]["tracker"]["K"] == 1.0 and s["params"]["tracker"]["delta"] == 0.5
    assert s["versions"]["command"] == "hytrack sim --synthetic"
    assert [(j["t_s"], j["h_before"], j["h_after"]) for j in s["jumps"]] == [
        (0.0, 1, -1),
        (pytest.approx(3.0), -1, 1),
    ]
    assert s["jump_count"] == 2 and s["tracker_jump_flags"] == 2

    pe = s["position_error_m"]
    assert pe["initial"] == pytest.approx(1.0)
    assert pe["max"] == pytest.approx(1.0)
    assert pe["final"] == pytest.approx(math.exp(-20.0))
    # exp(-t) < 0.1 for t > ln 10 = 2.3026: the first step after that
    assert math.log(10.0) < pe["t_below_0.1"] <= math.log(10.0) + dt
    assert math.log(100.0) < pe["t_below_0.01"] <= math.log(100.0) + dt

    we = s["omega_error_rad_s"]
    assert we["initial"] == pytest.approx(2.0) and we["max"] == pytest.approx(2.0)
    assert we["final"] == pytest.approx(2.0 * math.exp(-100.0))
    assert math.log(200.0) / 5 < we["t_below_0.01"] <= math.log(200.0) / 5 + dt
    assert s["max_abs_e3_omega0"] == 0.0

    th = s["thrust_n"]
    assert th["max"] == pytest.approx(9.81 * 0.75)
    assert th["min"] == pytest.approx(9.81 * 0.5 * (1 + 0.5 * math.exp(-20.0)))
    assert th["applied_max"] == pytest.approx(7.0)
    assert th["saturated_steps"] > 0
    assert s["height_loss_m"] == 0.0  # always above the reference: floored at 0
    assert s["height_loss_t_s"] is None

    assert [r["t_s"] for r in s["series"]] == [0.0, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0]
    for row in s["series"]:
        assert row["t_logged_s"] == pytest.approx(row["t_s"])
        assert row["position_error_m"] == pytest.approx(math.exp(-row["t_s"]))
        assert row["omega_error_rad_s"] == pytest.approx(2.0 * math.exp(-5.0 * row["t_s"]))

    per_step = round(20.0 / dt) + 1
    assert s["messages"][schemas.TRACKER] == per_step
    assert s["messages"][schemas.VEHICLE_POSE] == per_step
    assert s["messages"][schemas.JUMP_EVENT] == 2
    assert s["messages"][schemas.LOG] == 2
    json.dumps(s, allow_nan=False)  # serialisable as strict JSON


def test_height_loss_and_series_end(tmp_path: Path) -> None:
    path = tmp_path / "down.mcap"
    write_run(path, duration_s=3.3, dt_s=0.05, error=exp_decay_down, jump_times_s=())
    s = summarize(read_log(path))
    assert s["height_loss_m"] == pytest.approx(1.0)  # exp(-0) below the reference at t = 0
    assert s["height_loss_t_s"] == 0.0
    assert s["jumps"] == [] and s["jump_count"] == 0
    # the run ends at 3.3 s: samples at 0, 1, 2 and the end, nothing beyond
    assert [r["t_s"] for r in s["series"]] == [0.0, 1.0, 2.0, pytest.approx(3.3)]


def test_realistic_height_loss(tmp_path: Path) -> None:
    path = tmp_path / "real.mcap"
    write_run(path, duration_s=6.0, dt_s=0.01)
    s = summarize(read_log(path))
    t = np.arange(0, 601) * 0.01
    dip = np.array([-realistic_error(x)[2] for x in t])
    assert s["height_loss_m"] == pytest.approx(dip.max())
    assert s["height_loss_t_s"] == pytest.approx(t[np.argmax(dip)])
    assert 0.7 < s["height_loss_m"] < 0.9  # (1 - 1.5 t) exp(-t/2) has its minimum -0.79 at 2.67 s


def test_format_summary_is_readable(exp_run: Path) -> None:
    text = format_summary(summarize(read_log(exp_run)))
    assert "hytrack review:" in text
    assert "jumps        2" in text
    assert "K 1.0" in text and "delta" in text
    assert "< 0.1 m after 2.3" in text
    assert "height loss  0 m" in text
    assert "complete" in text


def test_main_json(exp_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(exp_run), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        "params",
        "duration_s",
        "truncated",
        "jumps",
        "position_error_m",
        "omega_error_rad_s",
        "max_abs_e3_omega0",
        "thrust_n",
        "height_loss_m",
        "series",
        "messages",
    ):
        assert key in out
    assert set(out["position_error_m"]) >= {
        "initial",
        "final",
        "max",
        "t_below_0.1",
        "t_below_0.01",
    }
    assert set(out["omega_error_rad_s"]) >= {"final", "max", "t_below_0.01"}
    assert set(out["thrust_n"]) >= {"min", "max"}
    assert out["jumps"][0] == {**out["jumps"][0], "t_s": 0.0, "h_before": 1, "h_after": -1}


def test_main_text_and_plots(
    exp_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_dir = tmp_path / "plots"
    assert main([str(exp_run), "--plot", str(out_dir)]) == 0
    text = capsys.readouterr().out
    assert "hytrack review:" in text
    names = ["fig1_omega_error.png", "fig2_position_error.png", "fig3_trajectory_3d.png"]
    for name in names:
        data = (out_dir / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name
        assert name in text


def test_main_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "nope.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such file" in err and "Traceback" not in err


def test_main_not_mcap(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_text("this is not an mcap file\n")
    assert main([str(bad), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and "not an MCAP file" in captured.err


def test_main_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run.mcap", "--frobnicate"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hytrack review: error: ")
    assert "--frobnicate" in err and "--help" in err
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "LOG.mcap" in err


def test_review_of_truncated_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "open.mcap"
    w = write_run(path, duration_s=2.0, dt_s=0.01, close=False)
    w.flush()  # what the periodic flush would have done before a crash; no summary/footer
    assert main([str(path), "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["truncated"] is True
    assert out["messages"][schemas.TRACKER] == 201
    assert "truncated" in captured.err
    w.close()


def test_review_of_a_log_whose_process_was_killed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A complete file whose log process says its producer died: the run ended early."""
    path = tmp_path / "killed.mcap"
    w = write_run(path, duration_s=1.0, dt_s=0.01, close=False)
    w.write_log(
        1_000_000_000,
        schemas.LogLevel.ERROR,
        "the controller process ended without closing its log (killed?): the log ends with"
        " the last records it sent",
        name="logsink",
    )
    w.close()
    assert main([str(path)]) == 0
    captured = capsys.readouterr()
    assert "ENDED EARLY (truncated run, complete file): the controller process" in captured.out
    assert "is truncated at the run's end: the controller process ended" in captured.err
    assert summarize(read_log(path))["truncated"] is False
    clean = tmp_path / "clean.mcap"
    write_run(clean, duration_s=1.0, dt_s=0.01)
    assert summarize(read_log(clean))["ended_early"] is None


# ---------------------------------------------------------------------------------------------
# Runs of the two-process pair: /sitl/timing, /ctl/timing, /link
# ---------------------------------------------------------------------------------------------
def write_pair_extras(
    w: TelemetryWriter, *, latency: bool = True, jitter: bool = True, events: bool = True
) -> None:
    """Latencies 1, 2, ..., 100 ms; jitters +-0.01, +-0.02, ..., +-1 ms; a few link events."""
    for k in range(1, 101):
        t_ns = k * 10_000_000
        t = t_ns * 1e-9
        if latency:
            w.write(
                schemas.VEHICLE_TIMING,
                t_ns,
                {"t_s": t, "latency_s": k * 1e-3, "wall_time_s": 1.7e9 + t},
            )
        if jitter:
            w.write(
                schemas.CONTROLLER_TIMING,
                t_ns,
                {"t_s": t, "jitter_s": (-1) ** k * k * 1e-5, "wall_time_s": 1.7e9 + t},
            )
    if events:
        for t_ns, source, event in [
            (0, "controller", "armed"),
            (20_000_000, "vehicle", "resend"),
            (30_000_000, "vehicle", "stale_command"),
            (40_000_000, "vehicle", "resend"),
            (50_000_000, "vehicle", "resend"),
            (60_000_000, "vehicle", "stale_command"),
        ]:
            msg = {"t_s": t_ns * 1e-9, "source": source, "event": event, "detail": "x"}
            w.write(schemas.LINK_EVENT, t_ns, msg)


def test_pair_run_summary_has_timing_and_link_events(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "pair.mcap"
    w = write_run(path, duration_s=1.0, dt_s=0.01, close=False)
    write_pair_extras(w)
    w.close()
    s = summarize(read_log(path))
    # numpy's default (linear) percentiles of 1..100 ms: p50 = 50.5, p99 = 99.01, each order
    # statistic read from its histogram bucket (logs.runstats.LogHistogram: within 2^-17)
    ppm8 = 2.0**-17
    assert s["timing"]["latency_ms"] == {
        "p50": pytest.approx(50.5, rel=ppm8),
        "p99": pytest.approx(99.01, rel=ppm8),
        "max": pytest.approx(100.0),
        "count": 100,
    }
    # |jitter| = 0.01, 0.02, ..., 1 ms whatever the sign
    assert s["timing"]["jitter_ms"] == {
        "p50": pytest.approx(0.505, rel=ppm8),
        "p99": pytest.approx(0.9901, rel=ppm8),
        "max": pytest.approx(1.0),
        "count": 100,
    }
    assert s["link_events"] == {"armed": 1, "resend": 3, "stale_command": 2}
    # everything else is as for a single-process run
    assert s["jump_count"] == 1 and s["messages"][schemas.TRACKER] == 101
    assert s["messages"][schemas.VEHICLE_TIMING] == s["messages"][schemas.CONTROLLER_TIMING] == 100
    json.dumps(s, allow_nan=False)

    text = format_summary(s)
    assert "latency      p50 50.500 ms, p99 99.010 ms, max 100.000 ms (100 commands" in text
    assert "|jitter|     p50 0.505 ms, p99 0.990 ms, max 1.000 ms (100 controller ticks)" in text
    assert "link events  armed 1, resend 3, stale_command 2" in text

    assert main([str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["timing"]["latency_ms"]["count"] == 100
    assert out["link_events"]["resend"] == 3


def test_pair_run_with_one_timing_topic(tmp_path: Path) -> None:
    path = tmp_path / "ctl_only.mcap"
    w = write_run(path, duration_s=0.5, dt_s=0.05, close=False)
    write_pair_extras(w, latency=False, events=False)
    w.close()
    s = summarize(read_log(path))
    assert s["timing"]["latency_ms"] == {"p50": None, "p99": None, "max": None, "count": 0}
    assert s["timing"]["jitter_ms"]["count"] == 100
    assert s["link_events"] == {}
    text = format_summary(s)
    assert "latency      p50 -, p99 -, max - (0 commands" in text
    assert "link events" not in text


def test_single_process_run_has_no_timing(exp_run: Path) -> None:
    s = summarize(read_log(exp_run))
    assert "timing" not in s
    assert s["link_events"] == {}
    text = format_summary(s)
    assert "latency" not in text and "jitter" not in text and "link events" not in text


def test_the_summary_names_what_sets_a_run_apart_from_the_papers() -> None:
    from logs.summary import _unusual_setup
    from runtime.config import build

    paper = build({}).to_dict()
    assert _unusual_setup(paper["tracker"], paper["vehicle"], paper.get("noise")) == []
    run = build(
        {"vehicle": {"preset": "iris"}, "tracker": {"kind": "geometric"},
         "noise": {"rate_rad_s": 0.02, "seed": 7}}
    ).to_dict()  # fmt: skip
    assert _unusual_setup(run["tracker"], run["vehicle"], run.get("noise")) == [
        "controller geometric (a baseline, tracker.kind)",
        "tuning envelope",  # a vehicle with limits flies it unless told otherwise
        "quad-X vehicle, 30 ms motors",
        "noise rate 0.02 rad/s (seed 7)",
    ]
    pushed = build(
        {"disturbance": {"force_w_n": [0.0, 0.5, 0.0], "gust_force_n": 0.3,
                         "gust_torque_nm": 0.005, "seed": 3}}
    ).to_dict()  # fmt: skip
    assert _unusual_setup(
        pushed["tracker"], pushed["vehicle"], pushed.get("noise"), pushed.get("disturbance")
    ) == ["disturbance force [0, 0.5, 0] N (world), gust 0.3 N, 0.005 N m over 2 s (seed 3)"]


def test_the_late_rms_says_the_window_it_had() -> None:
    """A log shorter than the late window says over how long its late rms was taken."""
    from logs.summary import _truth_lines

    truth = {"torque_rms_nm": 0.1, "rate_rms_true_rad_s": 1.0, "rate_rms_measured_rad_s": 1.0}
    (short,) = _truth_lines(truth, {}, 3.96)
    (whole,) = _truth_lines(truth, {}, 40.0)
    assert "over the last 3.96 s:" in short and "over the last 5 s:" in whole
