"""Unit tests of :mod:`ground.web_model`: the web view's history and status, from MAVLink in."""

from __future__ import annotations

import json

import pytest
from pymavlink.dialects.v20 import common as ml

from ground.telemetry import GroundState
from ground.web_model import RESTART_BACK_S, SERIES, History, columns, status
from link import ids, messages


class Sender:
    """The controller's MAVLink endpoint: packs with its ids, the ground state parses."""

    def __init__(self) -> None:
        self.mav = ml.MAVLink(None, srcSystem=1, srcComponent=1)
        self.rx = ml.MAVLink(None)

    def to(self, ground: GroundState, now_s: float, *msgs: object) -> None:
        for msg in msgs:
            for parsed in self.rx.parse_buffer(msg.pack(self.mav)) or []:  # type: ignore[attr-defined]
                ground.update(parsed, now_s)


def named(
    t_s: float, pos_err_m: float, h: int = -1, jumps: int = 1, w_err_max: float = 0.75
) -> list[object]:
    """What the controller sends of one tracker step at ``t_s``: the step in one message
    (position NED x ``pos_err_m`` off the reference) and the named values (``t`` is the
    state's time: the same here)."""
    step = {
        "p_n_m": 1.0 + pos_err_m, "p_e_m": 2.0, "p_d_m": -3.0,
        "pd_n_m": 1.0, "pd_e_m": 2.0, "pd_d_m": -3.0,
        "pos_err_m": pos_err_m, "w_err_rad_s": 0.5, "pos_peak_m": pos_err_m,
        "w_peak_rad_s": w_err_max, "h": float(h), "V2": 2.0 * pos_err_m, "thrust": 0.4,
    }  # fmt: skip
    return [
        messages.step_array(round(t_s * 1e6), step),
        messages.named_value_float(0, "t", t_s),
        messages.named_value_float(0, "jumps", float(jumps)),
    ]


def test_samples_only_when_sim_time_advances_and_numbers_them() -> None:
    ground, ctl, hist = GroundState(), Sender(), History()
    assert hist.observe(ground, 0.0) is None and hist.flight == 0
    ctl.to(ground, 1.0, *named(0.5, 0.25))
    first = hist.observe(ground, 0.0)
    assert first is not None and first.t_s == 0.5 and first.pos_err_m == 0.25
    assert first.h == -1 and first.V2 == 0.5 and first.w_err_rad_s == 0.5
    assert hist.observe(ground, 0.0) is None  # same time: nothing new
    ctl.to(ground, 1.1, *named(0.6, 0.125))
    assert hist.observe(ground, 0.0) is not None
    assert hist.flight == 1 and hist.next_number == 2
    start, samples = hist.since(1)
    assert start == 1 and [s.t_s for s in samples] == pytest.approx([0.6])
    cols = columns(hist.since(0)[1])
    assert list(cols) == list(SERIES) and cols["pos_err_m"] == [0.25, 0.125]


def test_position_in_enu_and_jumps_from_status_texts() -> None:
    ground, ctl, hist = GroundState(), Sender(), History()
    ned = ml.MAVLink_local_position_ned_message(0, 1.0, 2.0, -3.0, 0.0, 0.0, 0.0)
    target = ml.MAVLink_position_target_local_ned_message(
        0, 1, 0, 0.5, 2.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    ctl.to(ground, 1.0, ned, target, *messages.statustext(6, "jump at t=0.000s: h +1 -> -1"))
    assert hist.observe(ground, 0.0) is None and hist.jumps_t_s == [0.0]  # before any time value
    ctl.to(ground, 1.0, *named(0.1, 0.5))
    sample = hist.observe(ground, 0.0)
    assert sample is not None
    assert sample.p_enu_m == pytest.approx((2.0, 1.5, 3.0))  # ENU = (NED y, NED x, -NED z)
    assert sample.pd_enu_m == pytest.approx((2.0, 1.0, 3.0))
    assert hist.jumps_t_s == [0.0]
    ctl.to(ground, 1.2, *messages.statustext(6, "jump at t=1.250s: h -1 -> 1"))
    ctl.to(ground, 1.2, *messages.statustext(6, "armed"))
    ctl.to(ground, 1.2, *named(1.3, 0.5))
    hist.observe(ground, 0.0)
    hist.observe(ground, 0.0)  # the same texts are not counted twice
    assert hist.jumps_t_s == pytest.approx([0.0, 1.25])


def test_a_new_flight_starts_the_history_over() -> None:
    ground, ctl, hist = GroundState(), Sender(), History()
    for i in range(5):
        ctl.to(ground, 1.0 + i, *named(10.0 + i, 0.1))
        hist.observe(ground, 0.0)
    assert len(hist.samples) == 5 and hist.flight == 1
    ctl.to(ground, 7.0, *named(14.0 - RESTART_BACK_S / 2, 0.1))  # small step back: not new
    assert hist.observe(ground, 0.0) is None and hist.flight == 1
    ctl.to(ground, 8.0, *messages.statustext(6, "jump at t=0.000s: h +1 -> -1"))
    ctl.to(ground, 8.0, *named(0.2, 1.4))
    assert hist.observe(ground, 0.0) is not None
    assert hist.flight == 2 and len(hist.samples) == 1 and hist.jumps_t_s == [0.0]
    assert hist.first == 5 and hist.next_number == 6  # numbers keep counting


def test_a_jump_text_of_a_new_flight_before_its_time_restarts_too() -> None:
    ground, ctl, hist = GroundState(), Sender(), History()
    ctl.to(ground, 1.0, *named(19.0, 0.01))
    hist.observe(ground, 0.0)
    ctl.to(ground, 2.0, *messages.statustext(6, "jump at t=0.000s: h +1 -> -1"))
    hist.observe(ground, 0.0)  # t still says 19 s: the text says a new flight began
    assert hist.flight == 2 and hist.jumps_t_s == [0.0] and not hist.samples


def test_the_history_is_bounded() -> None:
    ground, ctl, hist = GroundState(), Sender(), History(max_samples=3)
    for i in range(10):
        ctl.to(ground, float(i), *named(float(i), 0.1))
        hist.observe(ground, 0.0)
    assert [s.t_s for s in hist.samples] == [7.0, 8.0, 9.0]
    assert hist.since(0)[0] == 7


def test_status_is_json_and_says_what_the_terminal_says() -> None:
    ground, ctl = GroundState(), Sender()
    empty = status(ground, 0.0, 0.0, listen=("127.0.0.1", 1), controller=("h", 2), bad_frames=0)
    assert empty["link"] == "WAITING" and empty["t_s"] is None and empty["command"] is None
    json.dumps(empty, allow_nan=False)
    ctl.to(ground, 1.0, messages.heartbeat(True, ids.MAV_STATE_ACTIVE, 0), *named(2.5, 0.25))
    ctl.to(ground, 1.0, *messages.statustext(4, "vehicle link lost"))
    ground.command_sent(ids.MAV_CMD_COMPONENT_ARM_DISARM, "disarm", 1.0)
    s = status(ground, 1.5, 1000.0, listen=("127.0.0.1", 1), controller=("h", 2), bad_frames=3)
    json.dumps(s, allow_nan=False)
    assert s["link"] == "UP" and s["armed"] is True and s["system_status"] == "ACTIVE"
    assert (s["t_s"], s["pos_err_m"], s["h"], s["jumps"]) == (2.5, 0.25, -1, 1)
    assert s["texts"][-1]["severity"] == "WARNING" and s["texts"][-1]["text"] == "vehicle link lost"
    assert s["command"]["text"] == "disarm: waiting" and s["bad_frames"] == 3
    assert s["rates_hz"]["NAMED_VALUE_FLOAT"] > 0


def test_the_model_is_pure_and_only_the_server_imports_websockets() -> None:
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]

    def imports(path: Path) -> set[str]:
        names: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split(".")[0])
        return names

    assert not imports(root / "ground/web_model.py") & {"socket", "asyncio", "signal", "websockets"}
    for path in root.glob("*/**/*.py"):
        if {".venv", "tests"} & set(path.parts):
            continue
        if "websockets" in imports(path):
            assert path.relative_to(root).as_posix() == "ground/web.py", path


def test_every_figure_of_a_sample_and_the_status_comes_from_one_step() -> None:
    """p arrives at 30 Hz, the reference and the errors at 10 Hz: p, pd and |p - pd| shown
    together must all be of the one step whose time stamps they share."""
    ground, ctl, hist = GroundState(), Sender(), History()
    ctl.to(ground, 1.0, *named(1.0, 0.1))
    later = ml.MAVLink_local_position_ned_message(1004, 9.0, 9.0, -9.0, 0.0, 0.0, 0.0)
    ctl.to(ground, 1.01, later)  # a newer position (30 Hz), not of the step
    sample = hist.observe(ground, 1.02)
    assert sample is not None and sample.t_s == 1.0
    p, pd = sample.p_enu_m, sample.pd_enu_m
    assert p is not None and pd is not None and sample.pos_err_m is not None
    norm = sum((a - b) ** 2 for a, b in zip(p, pd, strict=True)) ** 0.5
    assert norm == pytest.approx(sample.pos_err_m, abs=1e-6)
    s = status(ground, 1.02, 0.0, listen=("127.0.0.1", 1), controller=("h", 2), bad_frames=0)
    assert s["tracker_t_s"] == 1.0 and s["p_enu_m"] == p and s["pd_enu_m"] == pd
    assert s["p_now_enu_m"] == pytest.approx((9.0, 9.0, 9.0)) and not s["tracker_stale"]


def test_peaks_between_samples_are_kept_and_gaps_stay_gaps() -> None:
    ground, ctl, hist = GroundState(), Sender(), History()
    ctl.to(ground, 1.0, messages.heartbeat(True, ids.MAV_STATE_ACTIVE, 0))
    ctl.to(ground, 1.0, *named(1.0, 0.1, w_err_max=40.0))  # a peak between two batches
    ctl.to(ground, 1.1, *named(1.1, 0.1, w_err_max=0.5))
    for now in (1.0, 1.1):
        hist.observe(ground, now)
    assert [s.w_err_max_rad_s for s in hist.samples] == [40.0, 0.5]
    assert ground.w_err_peak_rad_s == 40.0
    # disarmed: the controller repeats its last step; the state's time goes on (real time)
    ctl.to(ground, 1.2, messages.heartbeat(False, ids.MAV_STATE_STANDBY, 0))
    for k in range(1, 10):
        repeat = named(1.1, 0.1)[0]  # the same step again: the tracker does not run
        ctl.to(ground, 1.1 + 0.1 * k, repeat, messages.named_value_float(0, "t", 1.1 + k))
        hist.observe(ground, 1.1 + 0.1 * k)
    assert ground.tracker_stale(2.0)
    gaps = [s for s in hist.samples if s.t_s > 1.1]
    assert gaps and all(s.pos_err_m is None and s.w_err_max_rad_s is None for s in gaps)
    assert all(s.armed is False and s.thrust is None for s in gaps)
    s = status(ground, 2.0, 0.0, listen=("127.0.0.1", 1), controller=("h", 2), bad_frames=0)
    assert s["tracker_stale"] and s["t_s"] == pytest.approx(10.1) and s["tracker_t_s"] == 1.1
    # armed again: a step is armed whatever the last heartbeat (1 Hz) said
    ctl.to(ground, 2.1, *named(10.2, 0.2))
    sample = hist.observe(ground, 2.1)
    assert sample is not None and sample.armed is True
    assert sample.pos_err_m == pytest.approx(0.2, rel=1e-7)


def test_a_goodbye_heartbeat_ends_the_flight_instead_of_losing_the_link() -> None:
    ground, ctl = GroundState(), Sender()
    ctl.to(ground, 1.0, messages.heartbeat(True, ids.MAV_STATE_ACTIVE, 0))
    ctl.to(ground, 2.0, messages.heartbeat(False, ids.MAV_STATE_POWEROFF, 0))
    s = status(ground, 60.0, 0.0, listen=("127.0.0.1", 1), controller=("h", 2), bad_frames=0)
    assert s["link"] == "ENDED" and s["link_losses"] == 0
