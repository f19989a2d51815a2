"""MAVLink 2 signing of the ground-station link: key files and the incoming check."""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as ml

from base.errors import ConfigError
from link import actuator_controls, ids, messages, rejections, signing
from link.codec import Codec

KEY = bytes(range(1, 33))
NOW_UNIX_S = 1_765_000_000.0


def client(key: bytes, link_id: int = 3, at_unix_s: float = NOW_UNIX_S) -> Codec:
    codec = Codec(255, 190)
    codec.sign_outgoing(key, link_id=link_id, timestamp=signing.timestamp_now(at_unix_s))
    return codec


def received(frame: bytes) -> ml.MAVLink_message:
    (msg,) = Codec(1, 1).parse(frame)
    return msg


def test_key_files_raw_or_hex(tmp_path: Path) -> None:
    (tmp_path / "raw").write_bytes(KEY)
    (tmp_path / "hex").write_text(KEY.hex().upper() + "\n")
    assert signing.load_key(tmp_path / "raw") == KEY
    assert signing.load_key(tmp_path / "hex") == KEY


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"short", "must hold a 32-byte key (32 raw bytes or 64 hex digits), got 5 bytes"),
        (b"\x00" * 32, "holds the all-zero key, which means no signing"),
        (b"z" * 64, "must hold a 32-byte key"),
        (b"", "got 0 bytes"),
    ],
)
def test_bad_key_files_are_refused(tmp_path: Path, content: bytes, message: str) -> None:
    (tmp_path / "k").write_bytes(content)
    with pytest.raises(ConfigError, match="--signing-key") as err:
        signing.load_key(tmp_path / "k")
    assert message in str(err.value)
    with pytest.raises(ConfigError, match="cannot read"):
        signing.load_key(tmp_path)  # a directory


def test_signed_commands_pass_unsigned_and_wrong_key_ones_do_not() -> None:
    gate = signing.SignatureGate(KEY)
    arm = messages.arm_command(True)
    assert gate.check(received(client(KEY).pack(arm)), NOW_UNIX_S) is None
    assert gate.check(received(Codec(255, 190).pack(arm)), NOW_UNIX_S) == "unsigned"
    other = bytes(reversed(KEY))
    assert gate.check(received(client(other, link_id=4).pack(arm)), NOW_UNIX_S) == ("bad_signature")
    param_set = ml.MAVLink_param_set_message(1, 1, b"HT_KP", 2.0, 9)
    assert gate.check(received(Codec(255, 190).pack(param_set)), NOW_UNIX_S) == "unsigned"
    heartbeat = received(Codec(255, 190).pack(messages.gcs_heartbeat()))
    assert gate.check(heartbeat, NOW_UNIX_S) is None  # read-only: accepted unsigned
    assert gate.counters == {
        "signed": 1, "unsigned_accepted": 1, "unsigned": 2, "bad_signature": 1, "replay": 0,
    }  # fmt: skip


def test_a_replay_and_an_old_new_stream_are_refused() -> None:
    gate = signing.SignatureGate(KEY)
    sender = client(KEY)
    first, second = (
        sender.pack(messages.arm_command(False)),
        sender.pack(messages.arm_command(True)),
    )
    assert gate.check(received(first), NOW_UNIX_S) is None
    assert gate.check(received(second), NOW_UNIX_S) is None
    assert gate.check(received(first), NOW_UNIX_S) == "replay"  # older than the last
    assert gate.check(received(second), NOW_UNIX_S) == "replay"  # the same timestamp
    stale = client(KEY, link_id=9, at_unix_s=NOW_UNIX_S - 120.0).pack(messages.arm_command(True))
    assert gate.check(received(stale), NOW_UNIX_S) == "replay"  # a new stream 2 min behind
    recent = client(KEY, link_id=10, at_unix_s=NOW_UNIX_S - 30.0).pack(messages.arm_command(True))
    assert gate.check(received(recent), NOW_UNIX_S) is None


def test_a_forged_future_timestamp_does_not_lock_out_the_real_stream() -> None:
    """A frame with a bad signature and a far-future timestamp must not poison the stream."""
    genuine = client(KEY, link_id=5)
    forger = client(bytes(32 * [7]), link_id=5, at_unix_s=NOW_UNIX_S + 1e6)
    forged = forger.pack(messages.arm_command(False))
    gate = signing.SignatureGate(KEY)
    assert gate.check(received(genuine.pack(messages.gcs_heartbeat())), NOW_UNIX_S) is None
    assert gate.check(received(forged), NOW_UNIX_S) == "bad_signature"
    assert gate.check(received(genuine.pack(messages.arm_command(True))), NOW_UNIX_S) is None
    # pymavlink's own check stores the forged timestamp before it verifies the signature.
    plain = ml.MAVLink(None)
    plain.signing.secret_key = KEY
    plain.signing.timestamp = signing.timestamp_now(NOW_UNIX_S)
    assert plain.check_signature(bytearray(genuine.pack(messages.gcs_heartbeat())), 255, 190)
    assert not plain.check_signature(bytearray(forged), 255, 190)
    assert not plain.check_signature(bytearray(genuine.pack(messages.gcs_heartbeat())), 255, 190)


def test_signed_telemetry_verifies_with_pymavlink_and_the_key() -> None:
    controller = Codec(1, 1)
    controller.sign_outgoing(KEY, link_id=0, timestamp=signing.timestamp_now(NOW_UNIX_S))
    frames = [
        controller.pack(messages.heartbeat(False, ids.MAV_STATE_STANDBY, 0)) for _ in range(3)
    ]
    ground = ml.MAVLink(None)
    ground.signing.secret_key = KEY
    ground.signing.timestamp = signing.timestamp_now(NOW_UNIX_S)
    for frame in frames:
        (msg,) = ground.parse_buffer(frame)
        assert msg.get_type() == "HEARTBEAT" and msg._signed and msg._link_id == 0
    assert [received(f).get_seq() for f in frames] == [0, 1, 2]
    with pytest.raises(rejections.WireError, match="signing"):
        Codec(1, 1).sign_outgoing(b"short", link_id=0, timestamp=0)


def test_hot_frames_of_a_signing_codec_are_signed_too() -> None:
    from base.loop import Command, VehicleState

    codec = Codec(1, 191)
    codec.sign_outgoing(KEY, link_id=2, timestamp=signing.timestamp_now(NOW_UNIX_S))
    state = VehicleState((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    scale = actuator_controls.ActuatorScale(30.0, (1.0, 1.0, 1.0))
    frames = [
        codec.pack_odometry(5, state),
        codec.pack_actuator_controls(5, Command(1.0, (0.0, 0.0, 0.0)), True, True, scale),
    ]
    gate = signing.SignatureGate(KEY)
    for frame in frames:
        assert frame[2] & ml.MAVLINK_IFLAG_SIGNED
        assert gate.check(received(frame), NOW_UNIX_S) is None
