"""``hytrack fly`` with a log that cannot be written: the flight flies to its end, the command
ends with one line (which file, how far each goes, the recovery) and exit code 5, no traceback,
and what was written reads back. The full disk is injected (``--run-log-space-bytes``,
``--spool-space-bytes``) and, where this machine lets us mount one, real (a small tmpfs: the
spools then stop with room left for a finished run.mcap)."""

from __future__ import annotations

import contextlib
import json
import re
import shlex
import subprocess
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import free_base_port, hytrack_command, run_hytrack

from logs import schemas
from logs.logfile import log_info
from logs.reader import read_log

LOG_INCOMPLETE = 5


def fly_args(run_dir: Path, *args: str) -> list[str]:
    return [
        "fly", "--quiet", "--run-dir", str(run_dir), "--base-port", str(free_base_port()),
        "--gcs-out-port", str(free_base_port()), *args,
    ]  # fmt: skip


def the_line(done: subprocess.CompletedProcess[str]) -> str:
    """The command's last line on stderr, after checking that it is the only one and that no
    traceback was printed anywhere."""
    assert "Traceback" not in done.stderr + done.stdout
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("hytrack: error: the run's log is incomplete: ")
    return lines[0]


def recover(line: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """Run the recovery command the line prints."""
    command = shlex.split(line.rsplit(": ", 1)[1])
    assert command[:3] == ["python", "-m", "logs.runlog"]
    return run_hytrack_module(command[2:], cwd)


def run_hytrack_module(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    command = [*hytrack_command()[:1], "-m", *args]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=300)


def held_to_s(line: str) -> float:
    """The simulated time the line says run.mcap holds the flight to [s]."""
    found = re.search(r"run\.mcap holds the flight to t = ([0-9.]+) s", line)
    assert found, line
    return float(found.group(1))


def check_cut_run_log(run_dir: Path, line: str, duration_s: float) -> None:
    """run.mcap holds whole chunks up to the time the line says, reviews, and the printed
    recovery writes it whole from the spools."""
    run_log = run_dir / "run.mcap"
    info = log_info(run_log)
    assert info.truncated and info.stop_reason.startswith("no footer")  # type: ignore[union-attr]
    assert info.span_s is not None and info.span_s[1] == pytest.approx(held_to_s(line), abs=1e-3)
    assert 0 < info.span_s[1] < duration_s
    review = run_hytrack("review", str(run_log), cwd=run_dir)
    assert review.returncode == 0 and "TRUNCATED" in review.stdout, review.stderr
    assert sorted(p.name for p in run_dir.glob("*.spool")) == [
        "controller.mcap.spool",
        "vehicle.mcap.spool",
    ]
    done = recover(line, run_dir)
    assert done.returncode == 0, done.stderr
    log = read_log(run_log)
    assert not log.truncated
    assert log.messages(schemas.TRACKER)[-1]["t_s"] == pytest.approx(duration_s, abs=0.005)
    assert not list(run_dir.glob("*.spool"))


def test_lockstep_flies_on_when_run_mcap_fills_its_disk(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    done = run_hytrack(*fly_args(run_dir, "--duration", "20", "--run-log-space-bytes", "1500000"),
                       cwd=tmp_path)  # fmt: skip
    assert done.returncode == LOG_INCOMPLETE, done.stderr
    line = the_line(done)
    assert "run.mcap: No space left on device" in line and "all of it" in line
    assert "(once there is room): python -m logs.runlog --recover" in line
    assert '"ctl": 0' not in line  # the processes ended as in any flight: no failure line
    assert "flight       20.000 s simulated" in done.stdout  # flown to its end
    check_cut_run_log(run_dir, line, 20.0)


def test_real_time_flies_on_when_run_mcap_fills_its_disk(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    args = fly_args(run_dir, "--realtime", "--duration", "3", "--run-log-space-bytes", "450000")
    done = run_hytrack(*args, "--json", cwd=tmp_path)
    assert done.returncode == LOG_INCOMPLETE, done.stderr
    line = the_line(done)
    assert "run.mcap: No space left on device" in line
    assert json.loads(done.stdout)["flight_speed"]["simulated_s"] == pytest.approx(3.0)
    check_cut_run_log(run_dir, line, 3.0)


@pytest.mark.parametrize(("mode", "duration"), [("--lockstep", 20.0), ("--realtime", 3.0)])
def test_full_spools_end_the_log_not_the_flight(tmp_path: Path, mode: str, duration: float) -> None:
    run_dir = tmp_path / "run"
    args = fly_args(run_dir, mode, "--duration", f"{duration:g}", "--spool-space-bytes", "300000")
    done = run_hytrack(*args, cwd=tmp_path)
    assert done.returncode == LOG_INCOMPLETE, done.stderr
    line = the_line(done)
    assert "controller.mcap.spool" in line and "No space left on device" in line
    found = re.search(
        rf"holds all that was kept: nothing of the controller's telemetry after t = ([0-9.]+) s"
        rf".* \(of the {duration:.3f} s flown\)$",
        line,
    )
    assert found, line
    log = read_log(run_dir / "run.mcap")  # finished from what the spools kept
    assert not log.truncated
    last = log.messages(schemas.TRACKER)[-1]["t_s"]
    assert 0 <= float(found.group(1)) - last < 0.05  # its last step (a timing record may follow)
    assert not list(run_dir.glob("*.spool"))  # run.mcap holds all they held


def test_a_run_folder_that_cannot_be_written_is_refused_before_the_flight(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("not a folder")
    started = time.monotonic()
    done = run_hytrack(*fly_args(tmp_path / "file" / "run", "--duration", "1"), cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"hytrack: error: cannot write the run folder {tmp_path / 'file' / 'run'}: Not a"
        " directory (choose another with --run-dir)"
    ]
    assert done.stdout == "" and time.monotonic() - started < 30  # no kernel warm-up, no flight


# --- a real full disk: a small tmpfs (needs root, and a kernel that lets us mount) ----------


@contextlib.contextmanager
def small_tmpfs(parent: Path, size: str, *, read_only: bool = False) -> Iterator[Path]:
    mount = parent / f"tmpfs-{uuid.uuid4().hex[:8]}"
    mount.mkdir()
    options = f"size={size}" + (",ro" if read_only else "")
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(mount)],
                              capture_output=True, text=True, check=False)  # fmt: skip
    except OSError as exc:
        pytest.skip(f"cannot mount a tmpfs here: {exc}")
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True, check=False)


@pytest.mark.parametrize(("mode", "size", "duration"),
                         [("--lockstep", "2m", 20.0), ("--realtime", "1m", 4.0)])  # fmt: skip
def test_a_flight_on_a_small_tmpfs_flies_to_its_end(
    tmp_path: Path, mode: str, size: str, duration: float
) -> None:
    with small_tmpfs(tmp_path, size) as disk:
        run_dir = disk / "run"
        done = run_hytrack(*fly_args(run_dir, mode, "--duration", f"{duration:g}"), cwd=tmp_path)
        assert done.returncode == LOG_INCOMPLETE, done.stderr
        line = the_line(done)
        assert f"flight       {duration:.3f} s simulated" in done.stdout
        # the spools stopped with room left for the log: run.mcap finished, spools gone
        assert "the disk is nearly full: the rest of its room is kept for the log" in line
        found = re.findall(r"of the (?:controller|vehicle)'s telemetry after t = ([0-9.]+) s", line)
        assert len(found) == 2, line
        review = run_hytrack("review", str(run_dir / "run.mcap"), "--json", cwd=tmp_path)
        assert review.returncode == 0, review.stderr
        summary = json.loads(review.stdout)
        assert not summary["truncated"] and "stopped keeping" in summary["ended_early"]
        assert summary["duration_s"] == pytest.approx(max(map(float, found)), abs=0.01)
        assert 0.5 < summary["duration_s"] < duration
        assert not list(run_dir.glob("*.spool"))


def test_a_read_only_run_folder_is_refused(tmp_path: Path) -> None:
    with small_tmpfs(tmp_path, "1m", read_only=True) as disk:
        done = run_hytrack(*fly_args(disk / "run", "--duration", "1"), cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().endswith("Read-only file system (choose another with --run-dir)")
