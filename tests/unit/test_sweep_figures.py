"""The sweep's figures: drawn by the forked drawing process (on two cores) the same as here, a
failure there is an error here, and no process is left behind when the command is killed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np

from hytrack.sweep import figures

CONTROLLERS = ["hybrid", "continuous", "geometric"]
LEVELS = [0.0, 0.01]


def _columns(n: int = 60) -> figures.Columns:
    rng = np.random.default_rng(4)
    t = rng.uniform(0.5, 8.0, n)
    t[::7] = np.nan  # never settled
    return {
        "controller": np.array([CONTROLLERS[i % 3] for i in range(n)], dtype=object),
        "attitude_noise_rad": np.array([LEVELS[(i // 3) % 2] for i in range(n)]),
        "success": rng.uniform(size=n) < 0.9,
        "t_to_0_1_m_s": t,
        "t_to_0_01_m_s": t + 1.0,
        "switches": rng.integers(0, 4, n),
        "start_kind": np.array([("uniform", "antipodal", "inverted")[i % 3] for i in range(n)]),
        "initial_error_angle_rad": rng.uniform(0.0, np.pi, n),
        "net_turn_rad": rng.uniform(0.0, 2.0 * np.pi, n),
    }


_FORKED = """
import sys
from pathlib import Path
import numpy as np
sys.path.insert(0, {tests!r})
from test_sweep_figures import CONTROLLERS, LEVELS, _columns
from hytrack.sweep.figures import Painters
with Painters() as painters:
    assert painters.forked
    paths = painters.draw(_columns(), CONTROLLERS, LEVELS, Path({out!r}))
print(",".join(p.name for p in paths))
"""


def test_the_drawing_process_draws_the_same_files_as_this_process(tmp_path: Path) -> None:
    here = figures.draw_here(_columns(), CONTROLLERS, LEVELS, tmp_path / "here")
    script = _FORKED.format(tests=str(Path(__file__).parent), out=str(tmp_path / "forked"))
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True
    )
    names = done.stdout.strip().split(",")
    assert (
        names
        == [p.name for p in here]
        == [f"{f.__name__}.png" for f in figures.figures_for(_columns())]
    )
    for p in here:
        assert (tmp_path / "forked" / p.name).read_bytes() == p.read_bytes()


def test_with_a_thread_running_nothing_is_forked_and_the_figures_are_drawn_here(
    tmp_path: Path,
) -> None:
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        with figures.Painters() as painters:
            assert not painters.forked
            paths = painters.draw(_columns(), CONTROLLERS, LEVELS, tmp_path)
    finally:
        stop.set()
        other.join()
    assert [p.name for p in paths] == [f"{f.__name__}.png" for f in figures.figures_for(_columns())]
    assert "failure_boundary.png" not in {p.name for p in paths}  # one model: nothing to draw
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)


def test_a_sweep_over_model_errors_draws_its_failure_boundary_the_same_in_both_processes(
    tmp_path: Path,
) -> None:
    cols = _columns(90)
    cols["model_mass_factor"] = np.array([(0.7, 1.0, 1.3)[(i // 6) % 3] for i in range(90)])
    cols["escaped"] = ~cols["success"] & (cols["model_mass_factor"] < 1.0)
    here = figures.draw_here(cols, CONTROLLERS, LEVELS, tmp_path / "here")
    assert [p.name for p in here] == [f"{f.__name__}.png" for f in figures.FIGURES]
    np.save(tmp_path / "factors.npy", cols["model_mass_factor"])
    script = _FORKED_MODEL.format(tests=str(Path(__file__).parent), out=str(tmp_path))
    subprocess.run([sys.executable, "-c", script], timeout=120, check=True)
    for p in here:
        assert (tmp_path / "forked" / p.name).read_bytes() == p.read_bytes()


_FORKED_MODEL = """
import sys
from pathlib import Path
import numpy as np
sys.path.insert(0, {tests!r})
from test_sweep_figures import CONTROLLERS, LEVELS, _columns
from hytrack.sweep.figures import Painters
cols = _columns(90)
cols["model_mass_factor"] = np.load(Path({out!r}) / "factors.npy", allow_pickle=True)
cols["escaped"] = ~cols["success"] & (cols["model_mass_factor"] < 1.0)
with Painters() as painters:
    assert painters.forked
    painters.draw(cols, CONTROLLERS, LEVELS, Path({out!r}) / "forked")
"""


_FAILING = """
import sys
from pathlib import Path
import numpy as np
sys.path.insert(0, {tests!r})
from test_sweep_figures import CONTROLLERS, LEVELS, _columns
from hytrack.sweep.figures import Painters
cols = _columns()
cols["switches"] = np.array(["many"] * len(cols["switches"]))  # drawn by the forked copy
with Painters() as painters:
    try:
        painters.draw(cols, CONTROLLERS, LEVELS, Path({out!r}))
    except RuntimeError as error:
        print(error)
"""


def test_a_figure_that_fails_in_the_forked_copy_is_an_error_here(tmp_path: Path) -> None:
    script = _FAILING.format(tests=str(Path(__file__).parent), out=str(tmp_path))
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True
    )
    assert done.stdout.strip() == "drawing settling, switches failed"
    assert "Traceback" in done.stderr  # the copy's own, for whoever must mend it


_KILLED = """
import multiprocessing, time
from hytrack.sweep.figures import Painters
painters = Painters()
time.sleep(1.0)
print(" ".join(str(c.pid) for c in multiprocessing.active_children()), flush=True)
time.sleep(60)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:  # a zombie has exited: only its entry is left
        return stat.read().split(") ")[1][0] != "Z"


def test_the_drawing_process_ends_when_the_command_is_killed() -> None:
    parent = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(_KILLED)], stdout=subprocess.PIPE, text=True
    )
    assert parent.stdout is not None
    children = [int(pid) for pid in parent.stdout.readline().split()]
    assert len(children) == 1 and _alive(children[0])
    parent.send_signal(signal.SIGKILL)
    parent.wait(timeout=10)
    deadline = time.monotonic() + 10.0
    while any(_alive(pid) for pid in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in children)
