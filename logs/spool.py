"""The spool of a pair process's log: its record format and the copying of records to it
(standard library only: the log process, :mod:`logs.logspool`, imports nothing else
while the run lasts).

A spool ``<log path>.spool`` holds the records a producer (:class:`logs.logsink.OffloadedWriter`)
sent, each behind a :data:`HEADER`, the first an open record (:data:`OPEN`), the last the log
process's end record (:data:`END`); :mod:`logs.runlog` writes MCAP from spools.
"""

from __future__ import annotations

import contextlib
import errno
import os
import pickle
import struct
from pathlib import Path
from typing import IO

SPOOL_SUFFIX = ".spool"
"""The records of a run in progress sit in ``<log path>.spool`` until the log is written."""
HEADER = struct.Struct("<IB")
"""Record header: payload length [bytes], kind (the kinds: logs.logsink)."""
OPEN = ord("O")
CUT = ord("X")
"""The log process's record when it stopped keeping records with room left on the disk
(:data:`NEARLY_FULL`): its payload is the reason, UTF-8; the records after it were dropped."""
END = ord("E")
"""The log process's last record in a spool: its input ended (the producer's close record
before it, or the producer's death)."""
_END_RECORD = HEADER.pack(0, END)


def spool_path(log_path: str | os.PathLike[str]) -> Path:
    return Path(str(log_path) + SPOOL_SUFFIX)


def read_exact(stream: IO[bytes], n: int) -> bytes | None:
    data = stream.read(n)
    return data if data is not None and len(data) == n else None


ROOM_RATIO = 1.2
"""A log process stops spooling while the disk still has room for the log written from the
spools of its folder: when the free space would fall below this many times what the folder's
spools hold, less what its MCAP files already hold, plus :data:`ROOM_MARGIN_BYTES`
(``run.mcap`` takes about 0.85 times the spools it is written from). A disk that fills thus
ends with a finished log of the flight up to there, not with spools that cannot become one."""
ROOM_RATIO_HARD = 0.95
"""Past :data:`ROOM_RATIO` a log process still keeps what its producer had sent by then, but
never past this ratio (what the log needs, with little to spare)."""
ROOM_MARGIN_BYTES = 1 << 18
"""Room kept beyond that for the log's summary and the processes' last words [bytes]."""
NEARLY_FULL = "the disk is nearly full: the rest of its room is kept for the log"
"""The reason a log process gives when it stopped spooling to keep that room."""
WRITE_FAILED = 3
"""Exit code of a log process whose spool could not be written (a full disk): it kept
reading its input to the end, so its producer never waited, and kept nothing after the
failed write."""


def spool(stream: IO[bytes]) -> tuple[Path, str | None] | None:
    """Copy the records on ``stream`` to the spool its open record names, until it ends.

    Returns the spool's path and, when a write failed, the OS's reason, or
    :data:`NEARLY_FULL` when the spool stopped to keep the disk's room for the log
    (:func:`room_left`: it then ends with its last whole record and a :data:`CUT` record).
    Nothing is written after that; after a failed write the last record may be cut short,
    which readers leave out. The input is read to its end either way. None when the input
    does not start with an open record."""
    header = read_exact(stream, HEADER.size)
    if header is None or header[4] != OPEN:
        return None
    payload = read_exact(stream, HEADER.unpack(header)[0])
    if payload is None:
        return None
    opening = pickle.loads(payload)
    path = spool_path(opening[0])
    space = opening[5] if len(opening) > 5 else None
    error: str | None = None
    with path.open("r+b" if path.exists() else "wb", buffering=0) as out:
        out.truncate()
        sink = _Sink(out.fileno(), space)
        whole = _WholeRecords(len(header) + len(payload))
        try:
            sink.write(header + payload)
        except OSError as exc:
            error = exc.strerror or str(exc)
        read = getattr(stream, "read1", stream.read)
        backlog: int | None = None  # once the disk is nearly full: what was sent before, to keep
        while chunk := read(1 << 16):
            if error is None and backlog is None and not room_left(path.parent, len(chunk)):
                # keep what the producer had sent by then (this process may lag behind it,
                # the other spools' processes too): the spools then end near one moment
                backlog = len(chunk) + _waiting(stream)
            if (
                error is None
                and backlog is not None
                and (backlog <= 0 or not room_left(path.parent, len(chunk), ROOM_RATIO_HARD))
            ):
                error = NEARLY_FULL  # the spool ends with its last whole record, then says so
                _cut(out.fileno(), whole.end)
            if error is None:
                try:
                    sink.write(chunk)  # in the OS's hands: a crash here loses nothing received
                except OSError as exc:
                    error = exc.strerror or str(exc)
                whole.feed(chunk)
                if backlog is not None:
                    backlog -= len(chunk)
            # after a failed write the records are read and dropped: the producer never waits
        if error is None:
            try:
                sink.write(_END_RECORD)
            except OSError as exc:
                error = exc.strerror or str(exc)
    return path, error


class _WholeRecords:
    """Where the last whole record of the copied stream ends (:attr:`end`, a file offset),
    followed chunk by chunk: a spool stopped with room left ends there, not inside a record."""

    def __init__(self, at: int) -> None:
        self.end = at
        self._rest = b""  # the stream from ``end`` on: a record not yet whole

    def feed(self, chunk: bytes) -> None:
        data = self._rest + chunk if self._rest else chunk
        pos, n, size_h = 0, len(data), HEADER.size
        unpack = HEADER.unpack_from
        while n - pos >= size_h:
            after = pos + size_h + unpack(data, pos)[0]
            if after > n:
                break
            pos = after
        self.end += pos
        self._rest = data[pos:]


def _waiting(stream: IO[bytes]) -> int:
    """Bytes waiting in the pipe ``stream`` reads from (0 where the OS cannot tell)."""
    try:
        import fcntl
        import termios

        return struct.unpack("i", fcntl.ioctl(stream.fileno(), termios.FIONREAD, b"\0" * 4))[0]
    except (ImportError, OSError, ValueError, AttributeError):
        return 0


def _cut(fd: int, at: int) -> None:
    """End the spool at ``at`` (the end of its last whole record) with a :data:`CUT` record."""
    reason = NEARLY_FULL.encode()
    with contextlib.suppress(OSError):
        os.ftruncate(fd, at)
        os.lseek(fd, at, os.SEEK_SET)
        os.write(fd, HEADER.pack(len(reason), CUT) + reason)


def room_left(folder: Path, more: int, ratio: float = ROOM_RATIO) -> bool:
    """Whether ``more`` bytes more of spool in ``folder`` leave the disk room for the log
    written from its spools (``ratio`` times them, :data:`ROOM_RATIO`); True where the free
    space is unknown."""
    try:
        st = os.statvfs(folder)
        spooled = mcap = 0
        with os.scandir(folder) as entries:
            for entry in entries:
                if entry.name.endswith(SPOOL_SUFFIX):
                    spooled += entry.stat().st_size
                elif entry.name.endswith(".mcap"):
                    mcap += entry.stat().st_size
    except OSError:
        return True
    free = st.f_bavail * st.f_frsize - more
    return free >= ratio * (spooled + more) - mcap + ROOM_MARGIN_BYTES


class _Sink:
    """Whole writes to a file descriptor; ``space``: the room the disk has for the file
    [bytes] (fault injection for tests: past it a write fails with ``ENOSPC`` after writing
    what fits, as on a disk that fills), None for the disk's own."""

    def __init__(self, fd: int, space: int | None) -> None:
        self.fd = fd
        self.space = space
        self.written = 0

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            if self.space is not None and self.written + len(view) > self.space:
                room = max(0, self.space - self.written)
                if room:
                    self.written += os.write(self.fd, view[:room])
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            n = os.write(self.fd, view)
            self.written += n
            view = view[n:]


def keeps_spool(path: Path) -> bool:
    """The spool's open record asks for the spool to be kept (another process writes the
    log from it: ``OffloadedWriter(spool_only=True)``)."""
    with path.open("rb") as stream:
        header = read_exact(stream, HEADER.size)
        payload = None if header is None else read_exact(stream, HEADER.unpack(header)[0])
    opening = pickle.loads(payload) if payload is not None else ()
    return len(opening) > 4 and bool(opening[4])


def stay_out_of_the_way() -> None:
    """Run only on CPU time the control loop does not want.

    Pinned to one CPU (inherited from a producer started with ``--pin-cpu``), move to the
    others; and take the idle scheduling class (nice 19 where there is none). A full pipe
    makes the producer wait, which frees a CPU for this process.
    """
    if hasattr(os, "sched_getaffinity"):
        inherited = os.sched_getaffinity(0)
        others = set(range(os.cpu_count() or 1)) - inherited
        if len(inherited) == 1 and others:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(0, others)
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))  # type: ignore[attr-defined]
    except (AttributeError, OSError):
        with contextlib.suppress(OSError):
            os.nice(19)
