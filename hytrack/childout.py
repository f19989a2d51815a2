"""The output of ``fly``'s children: a pipe each, copied into ``<name>.out`` by a thread.

A child writing its output (a warning, its end-of-run report) straight into a file on a full
disk would get ``ENOSPC`` where it prints, in the middle of its flight. Through a pipe it never
does: :class:`ChildOutputs` reads the pipes in a thread of the launcher and copies them into
``ctl.out`` and ``sitl.out``; a file that can no longer be written is left as it is and the
copying goes on in memory. The launcher reads the children's reports and last lines from
memory (:meth:`ChildOutput.reports`, :meth:`ChildOutput.last_line`), so nothing it prints
depends on the disk.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import threading
from collections import deque
from pathlib import Path
from typing import IO, Any

__all__ = ["ChildOutput", "ChildOutputs"]

_TAIL_LINES = 200
"""Lines of each child's output kept in memory (its report is kept apart, whatever its size)."""
_REPORT_LABELS = {"ctl": "controller", "sitl": "vehicle"}


class ChildOutput:
    """One child's output: the pipe it writes to (:attr:`write_fd`, for the child), the file
    it is copied into, and what it said (its report line, its last lines)."""

    def __init__(self, name: str, path: Path) -> None:
        self.name = name
        self.path = path
        self._file: IO[bytes] | None = path.open("wb")
        self.read_fd, self.write_fd = os.pipe()
        self.file_error: str | None = None
        """Why ``path`` stopped being written (the copy goes on in memory), None if it was not."""
        self._partial = b""
        self._tail: deque[str] = deque(maxlen=_TAIL_LINES)
        self._report: str | None = None
        self.ended = threading.Event()
        """The pipe ended: every writer (the child and its log process) has closed it."""

    def close_write_end(self) -> None:
        """The launcher's copy of the child's end, closed once the child is forked."""
        if self.write_fd >= 0:
            with contextlib.suppress(OSError):
                os.close(self.write_fd)
            self.write_fd = -1

    def _take(self, data: bytes) -> None:
        if self._file is not None:
            try:
                self._file.write(data)
                self._file.flush()
            except OSError as exc:
                self.file_error = exc.strerror or str(exc)
                with contextlib.suppress(OSError):
                    self._file.close()
                self._file = None
        lines = (self._partial + data).split(b"\n")
        self._partial = lines.pop()
        label = f"{_REPORT_LABELS.get(self.name, self.name)} report "
        for raw in lines:
            line = raw.decode(errors="replace")
            if line.startswith(label):
                self._report = line
            self._tail.append(line)

    def _end(self) -> None:
        if self._partial:
            self._take(b"\n")
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._file.close()
            self._file = None
        with contextlib.suppress(OSError):
            os.close(self.read_fd)
        self.ended.set()

    def report(self) -> dict[str, Any] | None:
        """The child's ``<label> report {json}`` line, parsed; None if it printed none."""
        if self._report is None:
            return None
        try:
            value = json.loads(self._report.split(" report ", 1)[1])
        except ValueError:
            return None
        return value if isinstance(value, dict) else None

    def last_line(self) -> str:
        """The child's last non-empty line so far ("" if none)."""
        return next((line for line in reversed(self._tail) if line.strip()), "")


class ChildOutputs:
    """The children's outputs, copied by one daemon thread (:meth:`start`, after the last fork
    of the launcher: a thread does not survive a fork) until every pipe ends."""

    def __init__(self, outputs: dict[str, ChildOutput]) -> None:
        self.outputs = outputs
        self._thread = threading.Thread(target=self._copy, name="child-output", daemon=True)

    def __getitem__(self, name: str) -> ChildOutput:
        return self.outputs[name]

    def start(self) -> None:
        self._thread.start()

    def _copy(self) -> None:
        live = {o.read_fd: o for o in self.outputs.values()}
        while live:
            ready, _, _ = select.select(list(live), [], [], 1.0)
            for fd in ready:
                try:
                    data = os.read(fd, 1 << 16)
                except OSError:
                    data = b""
                if data:
                    live[fd]._take(data)
                else:
                    live.pop(fd)._end()

    def join(self, timeout_s: float) -> None:
        """Wait until every pipe has ended, at most ``timeout_s`` [s]."""
        if self._thread.is_alive():
            self._thread.join(timeout_s)

    def reports(self) -> dict[str, dict[str, Any]]:
        """The children's reports by name (``ctl``, ``sitl``), those that printed one."""
        found = {name: o.report() for name, o in self.outputs.items()}
        return {name: r for name, r in found.items() if r is not None}
