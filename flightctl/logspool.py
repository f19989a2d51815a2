"""``python -m flightctl.logspool --recover SPOOL...``: the documented recovery of a spool.

Kept at this path for that command; the log process is :mod:`runtime.logspool`.
"""

from __future__ import annotations

import sys

from runtime.logspool import main

if __name__ == "__main__":
    sys.exit(main())
