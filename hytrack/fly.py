"""``hytrack fly``: the vehicle and the controller as two OS processes over loopback UDP.

1. resolve the configuration once and write it into the run folder, so both processes fly
   exactly the same numbers;
2. compile the kernels in this process (or load them from the cache);
3. fork ``hytrack ctl`` and ``hytrack sitl`` from it (they start with all of it loaded);
   talk to the controller as a ground station would (its GCS port): wait for its heartbeat
   saying the vehicle link is up, arm it, watch the flight;
4. while they fly, write ``run.mcap`` from both processes' log spools in a process at idle
   priority (:class:`logs.runlog.RunLogWriter`: one pass, log-time order, constant memory, the
   review summary kept as it goes); when the vehicle has flown the scenario, stop the
   controller (SIGTERM: it closes its log), finish ``run.mcap`` and remove the spools.

Ctrl-C or SIGTERM stop both children cleanly (SIGTERM, then SIGKILL after a grace period);
``run.mcap`` is finished with what the spools hold. The exit code is non-zero when a
process failed, and :data:`hytrack.logloss.LOG_INCOMPLETE` when the flight flew to its end
but its log could not be written whole (a full disk, a killed writer: nothing of the log
stops the flight; :mod:`hytrack.logloss` says what was kept in one line). A run folder that
cannot be written is refused before anything starts (:class:`RunDirError`). The children's
output goes through pipes (:mod:`hytrack.childout`), so a full disk never fails their prints.
A child that dies mid-flight ends the flight: the other is stopped the same way (the
vehicle's failsafe covers the moments in between; ``fly`` does not restart a controller).
On Linux each child also gets SIGTERM if the launcher itself dies (``PR_SET_PDEATHSIG``), so
not even a ``kill -9`` of ``fly`` leaves a process behind.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import json
import math
import os
import select
import signal
import subprocess
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

from base.errors import HytrackError
from hytrack.childout import ChildOutput, ChildOutputs
from hytrack.progress import LiveFigures, PairProgress
from link import ids, messages, signing
from link.codec import Codec
from link.impair import Impairment
from link.pair import GeodeticOrigin, PairPorts
from link.udp import UdpEndpoint
from runtime.config import RunConfig
from runtime.process import RT_PRIORITY_RANGE, stop_process

START_TIMEOUT_S = 120.0
"""How long the children may take to come up (a first run compiles the kernels)."""
STOP_GRACE_S = 5.0
STALL_TIMEOUT_S = 30.0
"""A flight whose simulated time has not moved for this long (wall) is stuck: stop it."""


class FlightError(HytrackError):
    """A process of the pair failed or never came up."""


class RunDirError(HytrackError):
    """The run folder cannot be written: refused before the flight."""


@dataclass(frozen=True)
class FlyOptions:
    ports: PairPorts
    lockstep: bool = True
    run_dir: Path = Path("runs")
    pin_cpu: int | None = None
    rt_priority: int | None = None
    """``--rt-priority``: the children run under SCHED_FIFO, the controller at this priority,
    the vehicle one above it."""
    show_progress: bool = True
    say_compiling: bool = False
    """Say on stderr when a cold cache makes the start-up compile (``fly`` without ``--quiet``)."""
    impairment: Impairment | None = None
    """``--impair``: each child gets it with its own seed derived from its seed and name."""
    origin: GeodeticOrigin = field(default_factory=GeodeticOrigin)
    signing_key_file: Path | None = None
    """``--signing-key``: the controller signs its ground-station link with this key file, and
    this process (the ground station that arms it) signs what it sends."""
    keep_process_logs: bool = False
    """``--keep-process-logs``: also write ``controller.mcap`` and ``vehicle.mcap`` (each
    process's own log) from the spools, after ``run.mcap``."""
    run_log_space_bytes: int | None = None
    """Fault injection for tests: the room ``run.mcap`` has [bytes], as on a disk that fills."""
    spool_space_bytes: int | None = None
    """Fault injection for tests: the room each process's spool has [bytes]."""
    foxglove: tuple[str, int] | None = None
    """``--foxglove``: where the run's log writer also serves what it writes, live
    (:class:`logs.live.LiveServer`: out of the pair's processes, off the control step)."""


@dataclass
class FlyResult:
    """What ``fly`` did: the exit code, the run's log, and the wall times of its phases
    (``time.perf_counter`` [s], None for a phase not reached)."""

    code: int
    log: Path
    launched: float
    armed: float | None = None
    flight_ended: float | None = None
    log_finished: float | None = None
    log_error: str | None = None
    log_loss: str | None = None
    """The one line that says what the log lost (:mod:`hytrack.logloss`), None when whole."""
    reports: dict[str, dict[str, Any]] = field(default_factory=dict)
    """The children's end-of-run reports (``ctl``, ``sitl``), those that printed one."""


_VEHICLE_EXIT_CODES = {
    3: "no answer from the controller: gave up",
    4: "the simulation diverged: the state left what the wire can carry",
}


class _Interrupt:
    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.signal = signum


def _child(command: str, config_path: Path, options: FlyOptions, log_path: Path) -> list[str]:
    p = options.ports
    argv = [
        sys.executable, "-m", "hytrack.cli", command,
        "--config", str(config_path),
        "--base-port", str(p.vehicle),
        "--gcs-out-port", str(p.gcs_out),
        "--log", str(log_path), "--log-spool-only",
        "--lockstep" if options.lockstep else "--realtime",
    ]  # fmt: skip
    if options.pin_cpu is not None:
        argv += ["--pin-cpu", str(options.pin_cpu)]
    if options.rt_priority is not None:
        # the vehicle one above the controller: the simulated world is never kept waiting
        # by the controller's turn, and it takes each command the moment it arrives
        bump = 1 if command == "sitl" and options.rt_priority < RT_PRIORITY_RANGE[1] else 0
        argv += ["--rt-priority", str(options.rt_priority + bump)]
    if options.impairment is not None:
        argv += ["--impair", options.impairment.with_derived_seed(command).to_spec()]
    if options.spool_space_bytes is not None:
        argv += ["--spool-space-bytes", str(options.spool_space_bytes)]
    if command == "ctl":
        o = options.origin
        argv += ["--origin", f"{o.lat_deg!r},{o.lon_deg!r},{o.alt_m!r}"]
        if options.signing_key_file is not None:
            argv += ["--signing-key", str(options.signing_key_file.resolve())]
    return argv


_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """Run in the child before exec: SIGTERM when the parent dies (Linux; elsewhere nothing)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


class ForkedChild:
    """A pair process forked from the launcher: the part of ``subprocess.Popen``'s interface
    that ``fly`` and :func:`runtime.process.stop_process` use."""

    def __init__(self, pid: int, argv: list[str]) -> None:
        self.pid = pid
        self.args = argv
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(self.args, timeout or 0.0)
            time.sleep(0.005)
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, signum: int) -> None:
        if self.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signum)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


_PR_SET_NAME = 15


def _fork_child(
    argv: list[str], output: int, close: list[int], main: Callable[[list[str]], int]
) -> ForkedChild:
    """Run ``hytrack ctl`` or ``hytrack sitl`` (``argv`` as for a new interpreter) in a process
    forked from this one: it starts with every module imported and every compiled step loaded
    (this process warmed them up), instead of a second interpreter importing them all again
    (about a second on these machines: most of the pair's start-up). Its output goes to
    ``output``; the launcher's own descriptors in ``close`` (its ground-station socket, the
    other child's output) are closed in it; its process name (``/proc/PID/comm``) is
    ``hytrack-ctl`` or ``hytrack-sitl`` (its command line is the launcher's); it gets SIGTERM
    when the launcher dies. ``output`` is the write end of its output pipe."""
    sys.stdout.flush()
    sys.stderr.flush()
    command = argv[3:]  # after "python -m hytrack.cli"
    # Everything loaded so far lives as long as the processes: out of the collector's sight,
    # a child's first collection (its loop starts with one) takes 0.2 ms instead of 75 ms,
    # and does not write to, and so copy, every page of the objects it inherited.
    gc.freeze()
    pid = os.fork()
    if pid == 0:  # the child
        code = 1
        try:
            os.dup2(output, 1)
            os.dup2(output, 2)
            for fd in close:
                with contextlib.suppress(OSError):
                    os.close(fd)
            for s in (signal.SIGINT, signal.SIGTERM):
                signal.signal(s, signal.SIG_DFL)
            _die_with_parent()
            if sys.platform.startswith("linux"):
                name = f"hytrack-{command[0]}".encode()
                ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_NAME, ctypes.c_char_p(name))
            code = main(command)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:
            traceback.print_exc()
        finally:
            with contextlib.suppress(Exception):
                sys.stdout.flush()
                sys.stderr.flush()
            os._exit(code)
    return ForkedChild(pid, argv)


class GroundLink:
    """This process as a ground station on the controller's GCS port."""

    def __init__(self, ports: PairPorts, signing_key: bytes | None = None) -> None:
        busy = (ports.vehicle, ports.controller, ports.gcs, ports.gcs_out)
        self.endpoint = UdpEndpoint.ephemeral(ports.host, avoid=busy)
        self.controller = (ports.host, ports.gcs)
        self.codec = Codec(255, 190)  # a ground station's ids
        if signing_key is not None:
            self.codec.sign_outgoing(
                signing_key, link_id=1, timestamp=signing.timestamp_now(time.time())
            )
        self.last_heartbeat: object | None = None
        self.figures = LiveFigures()
        self.acks: list[object] = []
        self._sent_heartbeat = -math.inf

    def poll(self, timeout_s: float, *, wake_on_data: bool = True) -> None:
        """Read what the controller sent, waiting up to ``timeout_s`` [s] for it.

        ``wake_on_data=False`` sleeps the whole ``timeout_s`` and then reads what queued up:
        a process waiting on the socket is woken by each datagram, and on a busy machine each
        wake-up costs the sender (the controller, in the middle of its lockstep turn) tens to
        hundreds of microseconds of its CPU. The flight's progress needs no more than 10 Hz."""
        now = time.monotonic()
        if now - self._sent_heartbeat >= 1.0:
            self.endpoint.send(self.codec.pack(messages.gcs_heartbeat()), self.controller)
            self._sent_heartbeat = now
        if wake_on_data:
            ready, _, _ = select.select([self.endpoint], [], [], timeout_s)
            if not ready:
                return
        else:
            time.sleep(timeout_s)
        for data, _ in self.endpoint.receive(limit=4096):  # 0.1 s of telemetry: about 30
            for msg in self.codec.parse(data):
                kind = msg.get_type()
                if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                    self.last_heartbeat = msg
                elif kind == "COMMAND_ACK":
                    self.acks.append(msg)
                elif kind == "NAMED_VALUE_FLOAT":
                    self.figures.update(msg.name, msg.value)

    def request_heartbeat(self) -> None:
        """Ask the controller for a HEARTBEAT now (REQUEST_MESSAGE), not at its 1 Hz turn:
        the launcher learns that the vehicle link is up within a poll, not up to a second
        later."""
        self.endpoint.send(
            self.codec.pack(messages.request_message_command(ids.HEARTBEAT_ID)), self.controller
        )

    def vehicle_link_up(self) -> bool:
        hb = self.last_heartbeat
        return hb is not None and hb.system_status in (  # type: ignore[attr-defined]
            ids.MAV_STATE_STANDBY,
            ids.MAV_STATE_ACTIVE,
        )

    def arm(self) -> bool:
        self.acks.clear()
        self.endpoint.send(self.codec.pack(messages.arm_command(True)), self.controller)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            self.poll(0.05)
            for ack in self.acks:
                if ack.command == ids.MAV_CMD_COMPONENT_ARM_DISARM:  # type: ignore[attr-defined]
                    return ack.result == ids.MAV_RESULT_ACCEPTED  # type: ignore[attr-defined]
        return False

    def close(self) -> None:
        self.endpoint.close()


def process_reports(run_dir: Path) -> dict[str, dict[str, Any]]:
    """The ``<name> report {json}`` lines the children printed (``ctl``, ``sitl``), if any."""
    out: dict[str, dict[str, Any]] = {}
    for name, label in (("ctl", "controller"), ("sitl", "vehicle")):
        try:
            lines = (run_dir / f"{name}.out").read_text(errors="replace").splitlines()
        except OSError:
            continue
        for line in lines:
            if line.startswith(f"{label} report "):
                with contextlib.suppress(ValueError):
                    out[name] = json.loads(line.split(" report ", 1)[1])
    return out


def flight_speed(config: RunConfig, reports: dict[str, dict[str, Any]]) -> dict[str, float] | None:
    """The flight's own pace from the vehicle's report: simulated and wall seconds from the
    first armed command to the end (start-up and the log's writing excluded), the real-time
    factor and the wall time per control step; None without a finished report."""
    sitl = reports.get("sitl")
    if not sitl or not sitl.get("steps") or not sitl.get("flight_wall_s"):
        return None
    steps, wall = int(sitl["steps"]), float(sitl["flight_wall_s"])
    simulated = steps * config.control_dt_s
    return {
        "simulated_s": simulated,
        "flight_wall_s": wall,
        "real_time_factor": simulated / wall,
        "step_wall_us": wall / steps * 1e6,
    }


def _prepare_run_dir(run_dir: Path, config_toml: str) -> Path:
    """Create the run folder and write its ``config.toml``; :class:`RunDirError` with the
    OS's reason when it cannot be written (read-only, not a folder, full)."""
    config_path = run_dir / "config.toml"
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        with config_path.open("w") as f:
            f.write(config_toml)
            f.flush()
            os.fsync(f.fileno())  # a full disk says so now, not at the first chunk
    except OSError as exc:
        raise RunDirError(
            f"cannot write the run folder {run_dir}: {exc.strerror or exc}"
            " (choose another with --run-dir)"
        ) from None
    return config_path


def fly(
    config: RunConfig, options: FlyOptions, child_main: Callable[[list[str]], int]
) -> FlyResult:
    """Fly the pair, writing ``run.mcap`` as the flight goes on (:mod:`logs.runlog`).

    ``child_main`` is the command line's entry (:func:`hytrack.cli.main`): each forked child
    runs it with its ``ctl`` or ``sitl`` arguments."""
    from hytrack.logloss import LOG_INCOMPLETE, log_loss
    from logs.runlog import RunLogWriter
    from logs.spool import spool_path
    from logs.writer import run_metadata
    from runtime.sim import warm_up

    launched = time.perf_counter()
    run_dir = options.run_dir
    config_path = _prepare_run_dir(run_dir, config.to_toml())
    if options.say_compiling:
        _say_if_compiling()
    warm_up(config)  # compile once here on a cold cache; the children then only load it

    interrupt = _Interrupt()
    previous = {s: signal.signal(s, interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    ctl_log, veh_log, merged = (
        run_dir / "controller.mcap",
        run_dir / "vehicle.mcap",
        run_dir / "run.mcap",
    )
    spools = [spool_path(ctl_log), spool_path(veh_log)]
    for stale in [*spools, merged, ctl_log, veh_log]:  # a run folder used again: no leftovers
        stale.unlink(missing_ok=True)
    result = FlyResult(code=0, log=merged, launched=launched)
    run_log = RunLogWriter(
        spools,
        merged,
        metadata=run_metadata(config.to_dict(), ["hytrack", *sys.argv[1:]]),
        config_toml=config.to_toml(),
        space_bytes=options.run_log_space_bytes,
        live=options.foxglove,
    )
    key = None if options.signing_key_file is None else signing.load_key(options.signing_key_file)
    try:
        outputs = ChildOutputs(
            {name: ChildOutput(name, run_dir / f"{name}.out") for name in ("ctl", "sitl")}
        )
    except OSError as exc:
        raise RunDirError(f"cannot write the run folder {run_dir}: {exc.strerror}") from None
    ground = GroundLink(options.ports, key)
    procs: dict[str, ForkedChild] = {}
    failure: str | None = None
    try:
        for name, log in (("ctl", ctl_log), ("sitl", veh_log)):
            pipes = [o.read_fd for o in outputs.outputs.values()]
            pipes += [o.write_fd for o in outputs.outputs.values()]  # its own: after dup2
            procs[name] = _fork_child(
                _child(name, config_path, options, log),
                outputs[name].write_fd,
                close=[ground.endpoint.fileno(), *(fd for fd in pipes if fd >= 0)],
                main=child_main,
            )
            outputs[name].close_write_end()
        run_log.start(
            close=[ground.endpoint.fileno(), *(o.read_fd for o in outputs.outputs.values())]
        )
        outputs.start()  # a thread: after the last fork
        _wait_for_the_vehicle_link(ground, procs, outputs, interrupt)
        _arm(ground)
        result.armed = time.perf_counter()
        _watch_the_flight(ground, procs, interrupt, config.duration_s, options.show_progress)
        if procs["sitl"].returncode != 0:
            code = procs["sitl"].returncode
            why = _VEHICLE_EXIT_CODES.get(code, "see sitl.out")
            failure = f"sitl exited with code {code} ({why})"
    except KeyboardInterrupt:
        failure = "interrupted"
    except FlightError as exc:
        failure = str(exc)
    finally:
        codes = {name: stop_process(proc, STOP_GRACE_S) for name, proc in procs.items()}
        result.flight_ended = time.perf_counter()
        ground.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
        run_log.join()  # the processes are gone: what is in the spools is all there is
        outputs.join(STOP_GRACE_S)
    result.log_finished = run_log.finished_at
    result.log_error = run_log.error
    result.reports = outputs.reports()
    loss = None
    if result.armed is not None and any(p.exists() for p in spools):  # else nothing was logged
        loss = log_loss(
            run_dir,
            merged,
            spools,
            writer_error=run_log.error,
            writer_kept_ns=run_log.kept_until_ns,
            reports=result.reports,
            flight_end_ns=_flight_end_ns(config, result.reports),
        )
    if loss is not None:
        result.log_loss = f"hytrack: error: {loss.line}"
    if run_log.error is None:
        if options.keep_process_logs:
            for spool, log in zip(spools, (ctl_log, veh_log), strict=True):
                if spool.exists():
                    _write_process_log(spool, log, result)
        for spool in spools:
            spool.unlink(missing_ok=True)  # run.mcap is final: the spools were its recovery
    if failure is not None:
        print(f"hytrack: error: {failure}; exit codes {json.dumps(codes)}", file=sys.stderr)
        result.code = 130 if failure == "interrupted" else 1
        return result
    bad = {n: c for n, c in codes.items() if c not in (0, -signal.SIGTERM)}
    if bad:
        print(f"hytrack: error: process failed: {bad}", file=sys.stderr)
        result.code = 1
    elif result.log_loss is not None:
        result.code = LOG_INCOMPLETE
    return result


def _wait_for_the_vehicle_link(
    ground: GroundLink,
    procs: dict[str, ForkedChild],
    outputs: ChildOutputs,
    interrupt: _Interrupt,
) -> None:
    """Until the controller's heartbeat says the vehicle link is up; a child that exits
    first, or :data:`START_TIMEOUT_S` without it, is a :class:`FlightError`."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while not ground.vehicle_link_up():
        ground.request_heartbeat()
        ground.poll(0.02)
        if interrupt.signal is not None:
            raise KeyboardInterrupt
        for name, proc in procs.items():
            if proc.poll() is not None:
                outputs[name].ended.wait(1.0)  # its last words, copied
                raise FlightError(
                    f"{name} exited with code {proc.returncode} at start-up:"
                    f" {outputs[name].last_line()} (see {outputs[name].path})"
                )
        if time.monotonic() > deadline:
            raise FlightError(f"no heartbeat with the vehicle link up within {START_TIMEOUT_S:g} s")


def _arm(ground: GroundLink) -> None:
    """Arm the controller (five tries), or a :class:`FlightError`."""
    for _ in range(5):
        if ground.arm():
            return
    raise FlightError("the controller did not accept arming")


def _say_if_compiling() -> None:
    """One line on stderr when the pair's kernels are not in the cache yet (a first run)."""
    from base._jit import COMPILING_NOTICE, cached
    from runtime.controller_turn import controller_turn
    from runtime.vehicle_turn import vehicle_turn

    if cached(controller_turn) is False or cached(vehicle_turn) is False:
        print(COMPILING_NOTICE, file=sys.stderr, flush=True)


def _watch_the_flight(
    ground: GroundLink,
    procs: dict[str, ForkedChild],
    interrupt: _Interrupt,
    duration_s: float,
    show_progress: bool,
) -> None:
    """Follow the flight from the ground link until the vehicle exits, with the progress
    bar; no progress for :data:`STALL_TIMEOUT_S` or a controller that exits is a
    :class:`FlightError`."""
    with PairProgress(duration_s, enabled=show_progress) as progress:
        last_t, last_move = math.nan, time.monotonic()
        while procs["sitl"].poll() is None:
            ground.poll(0.1, wake_on_data=False)
            progress.update(ground.figures)
            t_sim = ground.figures.get("t")
            if t_sim != last_t:
                last_t, last_move = t_sim, time.monotonic()
            elif time.monotonic() - last_move > STALL_TIMEOUT_S:
                raise FlightError(
                    f"no progress for {STALL_TIMEOUT_S:g} s at t = {last_t:.3f} s"
                    " (is another pair using these ports?)"
                )
            if interrupt.signal is not None:
                raise KeyboardInterrupt
            if procs["ctl"].poll() is not None:
                raise FlightError(f"ctl exited with code {procs['ctl'].returncode} mid-flight")
        progress.update(ground.figures, done=True)


def _flight_end_ns(config: RunConfig, reports: dict[str, dict[str, Any]]) -> int | None:
    """The simulated time the vehicle flew to [ns], from its report (None without one)."""
    steps = reports.get("sitl", {}).get("steps")
    return None if not steps else round(int(steps) * config.control_dt_s * 1e9)


def _write_process_log(spool: Path, log: Path, result: FlyResult) -> None:
    """``--keep-process-logs``: a process's own log from its spool; a failure is the log's
    loss, not the command's end."""
    from logs.runlog import write_log

    try:
        write_log([spool], log)
    except (OSError, HytrackError) as exc:
        line = f"hytrack: error: {log.name}: {exc}"
        result.log_loss = line if result.log_loss is None else f"{result.log_loss}; {line}"
