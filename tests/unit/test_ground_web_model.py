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


def named(t_s: float, pos_err_m: float, h: int = -1, jumps: int = 1) -> list[object]:
    return [
        messages.named_value_float(0, "t", t_s),
        messages.named_value_float(0, "h", float(h)),
        messages.named_value_float(0, "V2", 2.0 * pos_err_m),
        messages.named_value_float(0, "jumps", float(jumps)),
        messages.named_value_float(0, "pos_err", pos_err_m),
        messages.named_value_float(0, "w_err", 0.5),
    ]


def test_samples_only_when_sim_time_advances_and_numbers_them() -> None:
    ground, ctl, hist = GroundState(), Sender(), History()
    assert hist.observe(ground) is None and hist.flight == 0
    ctl.to(ground, 1.0, *named(0.5, 0.25))
    first = hist.observe(ground)
    assert first is not None and first.t_s == 0.5 and first.pos_err_m == 0.25
    assert first.h == -1 and first.V2 == 0.5 and first.w_err_rad_s == 0.5
    assert hist.observe(ground) is None  # same time: nothing new
    ctl.to(ground, 1.1, *named(0.6, 0.125))
    assert hist.observe(ground) is not None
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
    assert hist.observe(ground) is None and hist.jumps_t_s == [0.0]  # before any time value
    ctl.to(ground, 1.0, *named(0.1, 0.5))
    sample = hist.observe(ground)
    assert sample is not None
    assert sample.p_enu_m == pytest.approx((2.0, 1.0, 3.0))  # ENU = (NED y, NED x, -NED z)
    assert sample.pd_enu_m == pytest.approx((2.0, 0.5, 3.0))
    assert hist.jumps_t_s == [0.0]
    ctl.to(ground, 1.2, *messages.statustext(6, "jump at t=1.250s: h -1 -> 1"))
    ctl.to(ground, 1.2, *messages.statustext(6, "armed"))
    ctl.to(ground, 1.2, *named(1.3, 0.5))
    hist.observe(ground)
    hist.observe(ground)  # the same texts are not counted twice
    assert hist.jumps_t_s == pytest.approx([0.0, 1.25])


def test_a_new_flight_starts_the_history_over() -> None:
    ground, ctl, hist = GroundState(), Sender(), History()
    for i in range(5):
        ctl.to(ground, 1.0 + i, *named(10.0 + i, 0.1))
        hist.observe(ground)
    assert len(hist.samples) == 5 and hist.flight == 1
    ctl.to(ground, 7.0, *named(14.0 - RESTART_BACK_S / 2, 0.1))  # small step back: not new
    assert hist.observe(ground) is None and hist.flight == 1
    ctl.to(ground, 8.0, *messages.statustext(6, "jump at t=0.000s: h +1 -> -1"))
    ctl.to(ground, 8.0, *named(0.2, 1.4))
    assert hist.observe(ground) is not None
    assert hist.flight == 2 and len(hist.samples) == 1 and hist.jumps_t_s == [0.0]
    assert hist.first == 5 and hist.next_number == 6  # numbers keep counting


def test_a_jump_text_of_a_new_flight_before_its_time_restarts_too() -> None:
    ground, ctl, hist = GroundState(), Sender(), History()
    ctl.to(ground, 1.0, *named(19.0, 0.01))
    hist.observe(ground)
    ctl.to(ground, 2.0, *messages.statustext(6, "jump at t=0.000s: h +1 -> -1"))
    hist.observe(ground)  # t still says 19 s: the text says a new flight began
    assert hist.flight == 2 and hist.jumps_t_s == [0.0] and not hist.samples


def test_the_history_is_bounded() -> None:
    ground, ctl, hist = GroundState(), Sender(), History(max_samples=3)
    for i in range(10):
        ctl.to(ground, float(i), *named(float(i), 0.1))
        hist.observe(ground)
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
