"""hytrack telemetry: the MCAP log contract, its writer, reader and `hytrack review`.

``logs.schemas`` is the single source of the topics and their JSON Schemas (docs/telemetry.md
documents them). ``logs.writer`` and ``logs.reader`` are the only modules of hytrack that
import ``mcap``. Importing this package imports nothing heavy; import the submodules.
"""
