"""What the processes run on, above the libraries and below the processes (docs/architecture.md).

* :mod:`runtime.config` (with :mod:`~runtime.scenarios`, :mod:`~runtime.tomlwrite`): the run
  configuration, loaded and checked once, the same for every process of a run;
* :mod:`runtime.sim`: the loop closed in one process (no link), and :func:`~runtime.sim.warm_up`,
  which compiles every kernel a process uses before its flight;
* :mod:`runtime.failsafe`: when a link counts as lost and what is commanded then;
* :mod:`runtime.process`: signals, scheduling and the end-of-run report of a process;
* the telemetry of a run into its MCAP log: :mod:`~runtime.telemetry` (messages),
  :mod:`~runtime.steplog` (one step), :mod:`~runtime.logsink` (the producer's side),
  :mod:`~runtime.logspool` (the log process), :mod:`~runtime.runlog` (spools to MCAP).
"""
