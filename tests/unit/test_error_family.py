"""The errors a user can cause are one family (``base.errors.HytrackError``): the command line
reports any of them as one line. Those that callers also catch by a builtin type keep it."""

from __future__ import annotations

import pytest

from base.errors import HytrackError
from ground.monitor import UsageError
from link.rejections import WireError
from logs.live import LiveServerError
from logs.logfile import LogInfoError
from logs.reader import LogReadError
from logs.review import ReviewError
from logs.scan import ScanError
from logs.select import TimeRangeError


@pytest.mark.parametrize(
    ("error", "builtin"),
    [
        (LogReadError, Exception),
        (ReviewError, Exception),
        (ScanError, Exception),
        (LogInfoError, Exception),
        (TimeRangeError, ValueError),
        (LiveServerError, RuntimeError),
        (UsageError, ValueError),
        (WireError, ValueError),
    ],
)
def test_every_user_error_is_a_hytrack_error(error: type, builtin: type) -> None:
    assert issubclass(error, HytrackError) and issubclass(error, builtin)
