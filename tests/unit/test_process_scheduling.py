"""``--rt-priority``: SCHED_FIFO taken where the system allows it, refused with a message."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from base.errors import HytrackError
from runtime.process import check_rt_priority, scheduling, take_rt_priority


@pytest.mark.parametrize("priority", [0, 100, -5])
def test_priorities_outside_1_99_are_refused(priority: int) -> None:
    with pytest.raises(HytrackError, match=r"--rt-priority must be in \[1, 99\]"):
        check_rt_priority(priority)


def test_none_leaves_the_policy_alone() -> None:
    assert take_rt_priority(None) == scheduling()


CHILD = """
import os, sys
from base.errors import HytrackError
from runtime.process import scheduling, take_rt_priority
try:
    print(take_rt_priority(7))
except HytrackError as exc:
    print("refused", exc)
    sys.exit(0)
pid = os.fork()
if pid == 0:
    print("child", scheduling(), flush=True)
    os._exit(0)
os.waitpid(pid, 0)
"""


@pytest.mark.skipif(not hasattr(os, "SCHED_FIFO"), reason="no SCHED_FIFO on this system")
def test_sched_fifo_is_taken_or_refused_clearly_and_not_inherited() -> None:
    """In a throwaway process: either SCHED_FIFO 7 (and a forked child back to SCHED_OTHER)
    or a refusal naming what it needs."""
    out = subprocess.run(
        [sys.executable, "-c", CHILD], capture_output=True, text=True, check=True, timeout=60
    ).stdout.splitlines()
    if out[0].startswith("refused"):
        assert "CAP_SYS_NICE" in out[0]
    else:
        assert out == ["SCHED_FIFO 7", "child SCHED_OTHER"]
