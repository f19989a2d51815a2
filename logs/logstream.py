"""The file an MCAP log is written to: whole writes, and a cut back to the last whole record.

A disk that fills (or any write that fails) in the middle of a chunk would leave a record cut
short at the end of the file. :class:`LogStream` writes straight to the OS (no buffer that a
later close could still try to flush), remembers where its last complete unit ends (the
header and first records, each chunk with its message indexes: :meth:`LogStream.keep`), and
when a write fails it truncates the file back there and raises :class:`LogWriteError` (every
later write raises it again). What the file holds then is a valid MCAP file without a
summary: every chunk that fit, which any streaming reader (``hytrack review``, ``@mcap/core``)
reads, and which ``hytrack review`` reports as truncated.

``space_bytes`` injects the fault for tests: the file behaves as if the disk had room for that
many bytes of it (a write past it writes what fits, then fails with ``ENOSPC``).
"""

from __future__ import annotations

import contextlib
import errno
import os
from pathlib import Path

from base.errors import HytrackError

__all__ = ["LogStream", "LogWriteError"]


class LogWriteError(HytrackError):
    """A log file could not be written; the file was cut back to its last whole chunk.

    ``reason``: the OS's words (``No space left on device``); ``kept_until_ns``: the log time
    of the last message in the file [ns], None when no message was kept."""

    def __init__(self, path: Path, reason: str, kept_until_ns: int | None) -> None:
        self.path = path
        self.reason = reason
        self.kept_until_ns = kept_until_ns
        super().__init__(f"{path}: {reason}")


class LogStream:
    """A binary file for :class:`logs.writer.TelemetryWriter` and mcap's ``Writer`` (the
    ``write``/``tell``/``flush``/``close`` they use; module docstring)."""

    def __init__(self, path: str | os.PathLike[str], *, space_bytes: int | None = None) -> None:
        self.path = Path(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0
        self._kept = 0
        self._space = space_bytes
        self.kept_until_ns: int | None = None
        """Log time of the last message in the kept part of the file [ns]."""
        self.error: LogWriteError | None = None

    def write(self, data: bytes | bytearray | memoryview) -> int:
        """Write all of ``data`` or raise :class:`LogWriteError` (the file cut back)."""
        if self.error is not None:
            raise self.error
        view = memoryview(data).cast("B")
        n = len(view)
        done = 0
        try:
            while done < n:
                part = view[done:]
                if self._space is not None and self._pos + len(part) > self._space:
                    room = max(0, self._space - self._pos)
                    if room:
                        self._pos += os.write(self._fd, part[:room])
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                written = os.write(self._fd, part)
                done += written
                self._pos += written
        except OSError as exc:
            self._fail(exc)
        return n

    def _fail(self, exc: OSError) -> None:
        with contextlib.suppress(OSError):
            os.ftruncate(self._fd, self._kept)  # frees the space the cut record took
        self._pos = self._kept
        reason = exc.strerror or str(exc)
        self.error = LogWriteError(self.path, reason, self.kept_until_ns)
        raise self.error from None

    def keep(self, until_ns: int | None = None) -> None:
        """Everything written so far is whole; ``until_ns``: the log time of its last
        message [ns] (None: no message in what was just written)."""
        if self.error is not None:
            return
        self._kept = self._pos
        if until_ns is not None:
            self.kept_until_ns = (
                until_ns if self.kept_until_ns is None else max(self.kept_until_ns, until_ns)
            )

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing is buffered here; raises the write error, if any."""
        if self.error is not None:
            raise self.error

    def fileno(self) -> int:
        return self._fd

    def close(self) -> None:
        if self._fd >= 0:
            fd, self._fd = self._fd, -1
            os.close(fd)

    @property
    def closed(self) -> bool:
        return self._fd < 0
