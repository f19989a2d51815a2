"""The log process of a pair process: ``python -m logs.logspool`` (standard library only).

Started by :class:`logs.logsink.OffloadedWriter`. While the run lasts it only copies the
records arriving on stdin to ``<log path>.spool``, next to the log (ending it with an end
record when its input ends): no imports beyond the
standard library and next to no CPU, so it neither slows the control loop nor delays its
start (measured: a log process that wrote MCAP during a lockstep flight slowed the pair down
2-3x on these 2-CPU machines, even from the other CPU). When the input ends (the producer's
close record, or its death) it writes the MCAP file from the spool
(:func:`logs.runlog.write_log_from_spool`, one streaming pass) and removes the spool;
unless the spool is to be kept (``hytrack fly``: the launcher writes ``run.mcap`` from both
processes' spools as the flight goes on, :mod:`logs.runlog`).

``python -m logs.logspool --recover SPOOL...`` writes the logs of spools left by a log
process that was itself killed.
"""

from __future__ import annotations

import signal
import sys

from logs.spool import WRITE_FAILED, keeps_spool, spool, stay_out_of_the_way


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["--recover"]:
        from logs.logsink import LogSinkError
        from logs.runlog import write_log_from_spool

        code = 0
        for leftover in args[1:]:
            try:
                print(write_log_from_spool(leftover, recovered=True))
            except (OSError, LogSinkError) as exc:
                print(f"hytrack logspool: {leftover}: {exc}", file=sys.stderr)
                code = 1
        return code
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the producer decides when the log ends
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    stay_out_of_the_way()
    spooled = spool(sys.stdin.buffer)
    if spooled is None:
        print("hytrack logspool: no open record on input", file=sys.stderr)
        return 2
    path, error = spooled
    if error is not None:
        print(f"{path.name}: {error}", flush=True)  # for the producer (its report)
        print(
            f"hytrack logspool: {path}: {error}: nothing was kept after the failed write",
            file=sys.stderr,
        )
        return WRITE_FAILED
    if keeps_spool(path):
        return 0
    from base.errors import HytrackError  # the heavy imports, after the run
    from logs.runlog import write_log_from_spool

    try:
        write_log_from_spool(path)
    except (OSError, HytrackError) as exc:
        print(exc, flush=True)  # for the producer (its report)
        print(f"hytrack logspool: {exc} (the spool {path} is kept)", file=sys.stderr)
        return WRITE_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main())
