"""MAVLink 2 signing of the ground-station link, over loopback, with a pymavlink client.

The controller and the vehicle run as processes; ``signing_client.py`` (mavutil with
``setup_signing``, in its own process) talks to the controller's ground-station port with
the right key, a wrong key and no key.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, free_base_port, hytrack_command, run_hytrack

HERE = Path(__file__).parent


def _start(command: str, base: int, tmp: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        hytrack_command(
            command,
            "--duration",
            "2",
            "--base-port",
            str(base),
            "--gcs-out-port",
            str(free_base_port()),
            *extra,
        ),
        cwd=tmp,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


def _stop(proc: subprocess.Popen[str]) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


@pytest.fixture(scope="module")
def signed_session(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, dict]:
    tmp = tmp_path_factory.mktemp("signing")
    key, wrong = tmp / "key.bin", tmp / "wrong.hex"
    key.write_bytes(secrets.token_bytes(32))
    wrong.write_text(secrets.token_hex(32) + "\n")  # the hex form of a key file
    base = free_base_port()
    ctl = _start("ctl", base, tmp, "--signing-key", str(key))
    sitl = _start("sitl", base, tmp)
    try:
        client = subprocess.run(
            [sys.executable, str(HERE / "signing_client.py"), str(base + 2), str(key), str(wrong)],
            capture_output=True,
            text=True,
            timeout=120,
            env={**os.environ, "PYTHONPATH": str(ROOT), "MAVLINK20": "1"},
            check=False,
        )
    finally:
        ctl_out = _stop(ctl)
        _stop(sitl)
    assert client.returncode == 0, client.stderr + ctl_out
    m = re.search(r"^controller report (\{.*\})$", ctl_out, re.MULTILINE)
    assert m is not None, ctl_out
    return json.loads(client.stdout), json.loads(m.group(1))


def test_unsigned_and_wrongly_signed_commands_are_refused(signed_session) -> None:
    seen, _ = signed_session
    assert seen["unsigned_arm_ack"] is False
    assert seen["wrong_key_arm_ack"] is False
    assert seen["armed_after_refused"] is False
    assert seen["unsigned_param_set_reply"] is False
    assert seen["kp_after_unsigned_set"] == 1.0


def test_signed_commands_and_parameter_sets_are_accepted(signed_session) -> None:
    seen, _ = signed_session
    assert seen["signed_param_set_reply"] == 1.25
    assert seen["signed_disarm_ack"] == 0  # MAV_RESULT_ACCEPTED
    assert seen["signed_arm_ack"] == 0
    assert seen["armed_after_signed_arm"] is True


def test_a_replayed_signed_command_is_refused(signed_session) -> None:
    seen, _ = signed_session
    assert seen["replayed_disarm_ack"] is False
    assert seen["armed_after_replay"] is True


def test_telemetry_is_signed_and_reads_work_without_the_key(signed_session) -> None:
    seen, _ = signed_session
    assert seen["telemetry_signed"] is True and seen["telemetry_link_id"] == 0
    assert seen["kp_read_unsigned"] == 1.0


def test_refusals_are_counted_by_reason(signed_session) -> None:
    _, report = signed_session
    refused = report["gcs_rejections"]
    assert refused["unsigned"] == 2  # the arm and the parameter set
    assert refused["bad_signature"] >= 1  # the arm (and the wrong-key client's heartbeats)
    assert refused["replay"] == 1
    signing = report["gcs_signing"]
    assert signing["signed"] >= 6  # heartbeats, a read, sets, arm, disarm
    assert signing["unsigned_accepted"] >= 1  # the unkeyed client's read (and heartbeats)
    assert {k: signing[k] for k in ("unsigned", "bad_signature", "replay")} == {
        k: refused[k] for k in ("unsigned", "bad_signature", "replay")
    }


def test_a_bad_key_file_ends_with_one_line_before_anything_starts(tmp_path: Path) -> None:
    key = tmp_path / "k"
    key.write_bytes(b"short")
    fly = run_hytrack("fly", "--signing-key", str(key), "--run-dir", str(tmp_path / "r"),
                      cwd=tmp_path)  # fmt: skip
    ctl = run_hytrack("ctl", "--signing-key", str(tmp_path / "missing"), cwd=tmp_path)
    assert (fly.returncode, ctl.returncode) == (2, 2)
    assert fly.stderr == (
        f"hytrack: error: --signing-key: {key} must hold a 32-byte key (32 raw bytes or 64 hex"
        " digits), got 5 bytes\n"
    )
    assert ctl.stderr == (
        f"hytrack: error: --signing-key: cannot read {tmp_path / 'missing'}: No such file or"
        " directory\n"
    )
    assert not (tmp_path / "r").exists()
