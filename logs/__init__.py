"""hytrack telemetry: the MCAP log contract, its writer, reader and `hytrack review`.

``logs.schemas`` is the single source of the topics and their JSON Schemas (docs/telemetry.md
documents them). ``logs.chunks``, ``logs.writer`` and ``logs.logfile`` are the only modules
of hytrack that import ``mcap``; every log is read through ``logs.scan`` (its statistics through
``logs.runstats``). Importing this package imports nothing heavy; import the submodules.

The telemetry of a run on its way into the log: :mod:`logs.telemetry` (the messages of one
step), :mod:`logs.steplog` (one step), :mod:`logs.logsink` (the producer's side),
:mod:`logs.spool` and :mod:`logs.logspool` (the log process, ``python -m logs.logspool``),
:mod:`logs.runlog` (spools to MCAP; ``python -m logs.runlog --recover RUN_DIR``).
"""
