"""What the processes run on, above the libraries and below the processes (docs/architecture.md).

* :mod:`runtime.config` (with :mod:`~runtime.scenarios`, :mod:`~runtime.tomlwrite`): the run
  configuration, loaded and checked once, the same for every process of a run;
* :mod:`runtime.sim`: the loop closed in one process (no link), and :func:`~runtime.sim.warm_up`,
  which compiles every kernel a process uses before its flight;
* :mod:`runtime.failsafe`: when a link counts as lost and what is commanded then;
* :mod:`runtime.process`, :mod:`runtime.shell`: signals, scheduling and the end-of-run report
  of a process, and what both pair processes do around their loop.

The telemetry of a run into its MCAP log is the library below: :mod:`logs`.
"""
