"""MAVLink 2 message signing on the ground-station link: the key file and the incoming check.

With a key (``hytrack ctl/fly --signing-key FILE``) the controller signs everything it sends
to ground stations (pymavlink's signing, set up by :meth:`link.codec.Codec.sign_outgoing`)
and checks what it receives with :class:`SignatureGate`:

* a message whose signature does not verify with the key is refused (``bad_signature``);
* a signed message whose timestamp is not newer than the last one accepted on its stream
  ``(link id, system id, component id)``, or a new stream more than a minute behind our
  clock, is refused (``replay``), as the MAVLink signing specification prescribes;
* an unsigned message that changes something (:data:`SIGNED_REQUIRED`: commands, including
  arm/disarm, parameter sets, mission uploads, mode and signing setup) is refused
  (``unsigned``); unsigned read-only requests (heartbeats, parameter reads, TIMESYNC,
  mission download) are accepted, so a ground station without the key can still watch.

Refusals are counted (:attr:`SignatureGate.counters`) and never answered.

Why not pymavlink's own check: ``MAVLink.check_signature`` stores a frame's timestamp for its
stream *before* it verifies the signature, so one forged frame with a far-future timestamp
makes every later genuine frame of that stream look like a replay. Here a timestamp counts
only once its signature has verified.

The signature (MAVLink 2): the last 13 bytes of a signed frame are ``link_id`` (1 byte), a
48-bit little-endian timestamp in units of 10 us since 2015-01-01 00:00 UTC, and the first
6 bytes of ``SHA-256(key + frame up to and including the timestamp)``.
"""

from __future__ import annotations

import hashlib
import hmac
from pathlib import Path

from pymavlink.dialects.v20 import common as ml

from base.errors import ConfigError

OPTION = "--signing-key"
KEY_LEN = 32
"""Bytes in a MAVLink 2 signing key."""
EPOCH_2015_UNIX_S = 1420070400
"""2015-01-01 00:00:00 UTC, the origin of signing timestamps [s since the Unix epoch]."""
NEW_STREAM_MAX_LAG = 60 * 100_000
"""A new stream may start at most one minute behind our timestamp [10 us]."""
SIGNATURE_BLOCK_LEN = 13
_MIN_SIGNED = SIGNATURE_BLOCK_LEN + 12
"""The shortest signed frame: a 10-byte header, 2 CRC bytes and the signature block."""

SIGNED_REQUIRED: frozenset[int] = frozenset(
    {
        ml.MAVLINK_MSG_ID_COMMAND_LONG,
        ml.MAVLINK_MSG_ID_COMMAND_INT,
        ml.MAVLINK_MSG_ID_PARAM_SET,
        ml.MAVLINK_MSG_ID_PARAM_EXT_SET,
        ml.MAVLINK_MSG_ID_MISSION_COUNT,
        ml.MAVLINK_MSG_ID_MISSION_ITEM,
        ml.MAVLINK_MSG_ID_MISSION_ITEM_INT,
        ml.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
        ml.MAVLINK_MSG_ID_MISSION_SET_CURRENT,
        ml.MAVLINK_MSG_ID_SET_MODE,
        ml.MAVLINK_MSG_ID_SETUP_SIGNING,
        ml.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
        ml.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
    }
)
"""Message ids refused unless signed with the key: everything that changes the vehicle."""

REASONS = ("unsigned", "bad_signature", "replay")
"""Why :class:`SignatureGate` refuses a message (keys of its counters)."""

UNSIGNED, SIGNED, VERIFIED, OTHER_KEY = "unsigned", "signed", "verified", "other key"
"""What a receiver knows of a frame's signature (:func:`frame_signing`): none; one it has no
key to check; one that verifies with its key; one that does not (another key)."""


def load_key(path: Path) -> bytes:
    """The 32-byte key in ``path``: 32 raw bytes, or 64 hex digits (whitespace ignored).

    Raises :class:`~base.errors.ConfigError` (``--signing-key``) for a file that cannot
    be read, has another size, or holds the all-zero key (MAVLink's "signing off").
    """
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(OPTION, f"cannot read {path}: {exc.strerror}") from None
    key = raw if len(raw) == KEY_LEN else _hex_key(raw)
    if key is None:
        raise ConfigError(
            OPTION,
            f"{path} must hold a {KEY_LEN}-byte key ({KEY_LEN} raw bytes or"
            f" {2 * KEY_LEN} hex digits), got {len(raw)} bytes",
        )
    if not any(key):
        raise ConfigError(OPTION, f"{path} holds the all-zero key, which means no signing")
    return key


def _hex_key(raw: bytes) -> bytes | None:
    text = b"".join(raw.split())
    if len(text) != 2 * KEY_LEN:
        return None
    try:
        return bytes.fromhex(text.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        return None


def timestamp_now(unix_s: float) -> int:
    """A signing timestamp [10 us since 2015-01-01 UTC] for the wall time ``unix_s``."""
    return max(0, int((unix_s - EPOCH_2015_UNIX_S) * 100_000))


def signature(key: bytes, frame_without_signature: bytes) -> bytes:
    """The 6 signature bytes for a frame up to and including link id and timestamp."""
    return hashlib.sha256(key + frame_without_signature).digest()[:6]


def frame_signing(msg: ml.MAVLink_message, key: bytes | None) -> str:
    """:data:`UNSIGNED`, :data:`SIGNED`, :data:`VERIFIED` or :data:`OTHER_KEY`: the signature
    of a decoded message's frame as a receiver holding ``key`` (or none) sees it."""
    frame = bytes(msg.get_msgbuf())
    if not msg._header.incompat_flags & ml.MAVLINK_IFLAG_SIGNED or len(frame) < _MIN_SIGNED:
        return UNSIGNED
    if key is None:
        return SIGNED
    ok = hmac.compare_digest(signature(key, frame[:-6]), frame[-6:])
    return VERIFIED if ok else OTHER_KEY


class SignatureGate:
    """Which messages from ground stations to act on when signing is on (module docstring).

    Pure logic: the frame bytes and the wall time are arguments.
    """

    def __init__(self, key: bytes) -> None:
        if len(key) != KEY_LEN:
            raise ValueError(f"a signing key has {KEY_LEN} bytes, got {len(key)}")
        self._key = bytes(key)
        self._streams: dict[tuple[int, int, int], int] = {}
        self._timestamp = 0
        self.counters: dict[str, int] = dict.fromkeys(("signed", "unsigned_accepted", *REASONS), 0)

    def check(self, msg: ml.MAVLink_message, unix_s: float) -> str | None:
        """None to accept ``msg`` (a decoded message with its frame bytes), else the reason
        (one of :data:`REASONS`) it is refused; counts either way."""
        frame = bytes(msg.get_msgbuf())
        signed = msg._header.incompat_flags & ml.MAVLINK_IFLAG_SIGNED
        if not signed or len(frame) < _MIN_SIGNED:
            if msg.get_msgId() in SIGNED_REQUIRED:
                return self._refuse("unsigned")
            self.counters["unsigned_accepted"] += 1
            return None
        if not hmac.compare_digest(signature(self._key, frame[:-6]), frame[-6:]):
            return self._refuse("bad_signature")
        link_id = frame[-13]
        timestamp = int.from_bytes(frame[-12:-6], "little")
        stream = (link_id, msg.get_srcSystem(), msg.get_srcComponent())
        now = max(self._timestamp, timestamp_now(unix_s))
        last = self._streams.get(stream)
        if (last is not None and timestamp <= last) or (
            last is None and timestamp + NEW_STREAM_MAX_LAG < now
        ):
            return self._refuse("replay")
        self._streams[stream] = timestamp
        self._timestamp = max(self._timestamp, timestamp)
        self.counters["signed"] += 1
        return None

    def _refuse(self, reason: str) -> str:
        self.counters[reason] += 1
        return reason
