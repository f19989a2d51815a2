"""What every process shell does around its loop, written once for the controller and the
vehicle (:mod:`flightctl.app`, :mod:`sitl.app`).

* :func:`serve`: SIGINT and SIGTERM stop the loop, real time gets fine timer slack, every kernel
  is loaded before the flight (:func:`runtime.sim.warm_up`), the report is printed at the end;
* :func:`process_log`: the process's MCAP log, written by its log process
  (:class:`logs.logsink.OffloadedWriter`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol, TypeVar

from logs.logsink import OffloadedWriter
from logs.writer import run_metadata
from runtime.config import RunConfig
from runtime.process import StopFlag, fine_timer_slack, print_report
from runtime.sim import warm_up

R = TypeVar("R", covariant=True)


class Loop(Protocol[R]):
    """A process's loop: runs until its flight ends or ``stop`` is requested; its report."""

    def run(self, stop: StopFlag) -> R: ...


def serve(
    name: str,
    config: RunConfig,
    loop: Callable[[], Loop[R]],
    *,
    lockstep: bool,
    omit: tuple[str, ...] = (),
) -> R:
    """Build the loop (after the warm-up), run it until its end or a signal, print its report
    as ``name`` (the fields in ``omit`` left out) and return it."""
    stop = StopFlag.installed()
    if not lockstep:
        fine_timer_slack()
    warm_up(config)  # kernels loaded (or compiled) now, never in the middle of a flight
    process = loop()
    start = time.perf_counter()
    report = process.run(stop)
    print_report(name, report, time.perf_counter() - start, omit=omit)
    return report


def process_log(
    path: str | os.PathLike[str],
    config: RunConfig,
    *,
    command: str,
    name: str,
    spool_only: bool,
    space_bytes: int | None = None,
) -> OffloadedWriter:
    """The MCAP log of the process ``hytrack COMMAND`` (``ctl``, ``sitl``), named ``name`` in
    its log process's messages; ``spool_only``: its spool kept for ``hytrack fly``'s run.mcap;
    ``space_bytes``: the room its spool has, for tests (:class:`OffloadedWriter`)."""
    return OffloadedWriter(
        Path(path),
        metadata=run_metadata(config.to_dict(), ["hytrack", command]),
        config_toml=config.to_toml(),
        name=name,
        spool_only=spool_only,
        space_bytes=space_bytes,
    )
