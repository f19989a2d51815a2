"""Ground-station monitoring: :mod:`ground.telemetry` (MAVLink -> what a station knows) and
:mod:`ground.monitor` (``hytrack ground``, a live terminal dashboard)."""
