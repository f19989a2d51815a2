"""``python -m flightctl.runlog --recover RUN_DIR``: the command a killed ``hytrack fly`` names.

Kept at this path for that command; the run's log writer is :mod:`runtime.runlog`.
"""

from __future__ import annotations

import sys

from runtime.runlog import main

if __name__ == "__main__":
    sys.exit(main())
