"""``hytrack sweep``: global-convergence studies of the tracker and its baselines.

:mod:`~hytrack.sweep.starts` draws seeded initial conditions, :mod:`~hytrack.sweep.spec` lays
out the grid of controllers x noise levels and cuts it in tasks, :mod:`~hytrack.sweep.run`
flies the tasks through the batch kernels (here or on a Dask cluster) into Parquet, and
:mod:`~hytrack.sweep.report` turns the file into ``summary.json``, ``claims.md``, figures and
``report.html``; :mod:`~hytrack.sweep.command` is the command itself.
"""
