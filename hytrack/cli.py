"""``hytrack``: the command line. Each subcommand parses its arguments and calls a library.

hytrack fly      fly the vehicle and controller as two processes over MAVLink/UDP
hytrack sim      fly a scenario in one process (no network), log to MCAP, print a summary
hytrack sitl     the vehicle process alone; hytrack ctl: the controller process alone
hytrack ground   watch a flight live in the terminal (or --web: in a browser), arm and disarm it
hytrack review   summarize a log, as text or JSON, and plot it
hytrack sweep    fly many seeded starts per controller and noise level: Parquet, summary, report
hytrack config   print the resolved configuration of a scenario as TOML
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from base.errors import ConfigError, HytrackError
from hytrack import __version__
from runtime.scenarios import SCENARIOS

if TYPE_CHECKING:
    from hytrack.sweep.figures import Painters
    from link.impair import Impairment
    from link.pair import GeodeticOrigin, PairPorts
    from runtime.config import RunConfig


COMPENSATION_CHOICES = ("none", "predictive")
"""``tracking.params.COMPENSATIONS`` spelt out: that module loads the compiler
(tested equal)."""
VEHICLE_CHOICES = ("iris",)
"""``plant.params.PRESETS``, spelt out likewise (tested equal)."""
TUNING_CHOICES = ("envelope", "paper")
"""``tracking.params.TUNINGS``, spelt out likewise (tested equal)."""
CONTROLLER_CHOICES = ("hybrid", "continuous", "discontinuous", "geometric")
"""``tracking.params.CONTROLLERS``, spelt out likewise (tested equal)."""
ESTIMATOR_CHOICES = ("none", "observer")
STATE_FILTER_CHOICES = ("none", "kalman")
"""``tracking.params.CONTROLLERS``, spelt out likewise (tested equal)."""


def _error(message: str, prefix: str = "hytrack: error: ") -> int:
    print(f"{prefix}{message}", file=sys.stderr)
    return 2


def _add_run_arguments(p: argparse.ArgumentParser, *, controller: bool = True) -> None:
    """The options that shape a flight; ``controller=False`` leaves ``--controller`` out (the
    sweep names its controllers in a list)."""
    p.add_argument(
        "--scenario", choices=sorted(SCENARIOS), help="named scenario (default: paper, Section V)"
    )
    p.add_argument("--config", type=Path, help="TOML file with [tracker], [vehicle], ... tables")
    p.add_argument("--duration", type=float, metavar="S", help="simulated seconds (default 20)")
    p.add_argument("--rate-hz", type=float, help="controller rate [Hz] (default 250)")
    p.add_argument("--physics-rate-hz", type=float, help="physics rate [Hz] (default 1000)")
    p.add_argument(
        "--compensation",
        choices=COMPENSATION_CHOICES,
        help="sampled-data compensation (tracker.compensation): 'predictive' (default) "
        "evaluates the law at the state predicted over the latency and half the hold; "
        "'none' flies the paper's law at the measured state",
    )
    p.add_argument(
        "--vehicle",
        choices=VEHICLE_CHOICES,
        help="named vehicle (vehicle.preset): 'iris', a quad-X with rotors, motor lag and an"
        " Iris-class torque envelope (default: ideal actuators, as in the paper)",
    )
    p.add_argument(
        "--noise",
        metavar="SPEC",
        help="measurement noise on the state the vehicle sends ([noise]), standard deviations:"
        " position=M,velocity=M/S,attitude=RAD,rate=RAD/S,seed=N (e.g. attitude=0.01)",
    )
    p.add_argument(
        "--disturbance",
        metavar="SPEC",
        help="an external wrench on the vehicle ([disturbance]; the controller is not told),"
        " KEY=VALUE items separated by commas, a vector's three numbers too:"
        " force=FX,FY,FZ (N, world frame, z up), torque=TX,TY,TZ (N m, body axes),"
        " gust_force=N, gust_torque=NM (standard deviations of the gust per axis),"
        " period=S (the gust's characteristic period, default 2), seed=N"
        " (e.g. force=0,0.5,0,gust_force=0.3,seed=3)",
    )
    if controller:
        p.add_argument(
            "--controller",
            choices=CONTROLLER_CHOICES,
            help="tracker.kind: 'hybrid' (default, the paper's law), or a baseline on the same"
            " backstepping: 'continuous' (h fixed: unwinds) or 'discontinuous' (h = sign(eta1)"
            " each step: chatters under noise); or 'geometric', Lee, Leok and McClamroch's"
            " SE(3) tracker",
        )
    p.add_argument(
        "--tuning",
        choices=TUNING_CHOICES,
        help="named tracker tuning (tracker.tuning): 'paper' (Section V; the default on ideal"
        " actuators) or 'envelope' (the default on a vehicle with limits: --vehicle iris or"
        " [vehicle] max_torque_nm)",
    )
    p.add_argument(
        "--estimator",
        choices=ESTIMATOR_CHOICES,
        help="tracker.estimator: 'observer' (default) estimates what the model misses (a wrong"
        " mass or inertia, wind) and the law uses it; 'none' flies the law with its model as"
        " it is",
    )
    p.add_argument(
        "--state-filter",
        choices=STATE_FILTER_CHOICES,
        help="tracker.state_filter: 'kalman' feeds the law the estimator's filtered state (the"
        " default when the vehicle measures with --noise: its gains from that noise); 'none'"
        " the state as measured (docs/noise.md)",
    )
    p.add_argument(
        "--model-error",
        metavar="SPEC",
        help="the tracker's model apart from the vehicle, as factors of the vehicle's values:"
        " mass=F,inertia=F or inertia=FX,FY,FZ (per body axis), e.g. mass=1.25 (the tracker"
        " believes a vehicle 25 %% heavier); sets tracker.model_mass_kg and"
        " model_inertia_kg_m2",
    )


RUN_OPTIONS = {
    "scenario": "scenario",
    "duration": "duration_s",
    "rate_hz": "rate_hz",
    "physics_rate_hz": "physics_rate_hz",
    "compensation": "compensation",
    "vehicle": "vehicle_preset",
    "tuning": "tuning",
    "noise": "noise",
    "disturbance": "disturbance",
    "estimator": "estimator",
    "state_filter": "state_filter",
    "model_error": "model_error",
}
"""The options of :func:`_add_run_arguments` (``--controller`` aside) by their ``argparse``
names, and the keyword of :func:`runtime.config.build` each sets."""


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The :func:`runtime.config.build` keywords the run options given set (``--noise`` and
    ``--disturbance`` parsed)."""
    from plant.disturbance import parse_disturbance
    from plant.noise import parse_noise
    from runtime.config import parse_model_error

    parse = {
        "noise": parse_noise,
        "disturbance": parse_disturbance,
        "model_error": parse_model_error,
    }
    return {
        keyword: parse[option](value) if option in parse else value
        for option, keyword in RUN_OPTIONS.items()
        if (value := getattr(args, option)) is not None
    }


def _load(args: argparse.Namespace) -> RunConfig:
    from runtime.config import load

    return load(args.config, controller=args.controller, **_overrides(args))


_MAIN_STARTED = time.perf_counter()


def process_age_s() -> float:
    """Wall time since this process started [s]: from the kernel's start time of the process
    (``/proc/self/stat``, Linux), so the interpreter's own start and imports count; elsewhere
    from when this module was imported."""
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        started = int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22: starttime [ticks]
        return time.clock_gettime(time.CLOCK_BOOTTIME) - started
    except (OSError, ValueError, IndexError, AttributeError):
        return time.perf_counter() - _MAIN_STARTED


def _default_log_path(scenario: str) -> Path:
    return Path("runs") / f"sim-{scenario}-{_stamp()}.mcap"


def _stamp() -> str:
    """UTC date and time for the names of runs: ``YYYYmmdd-HHMMSS``."""
    return datetime.now(UTC).strftime("%Y%m%d-%H%M%S")


def sim_main(args: argparse.Namespace) -> int:
    from hytrack.progress import RunProgress
    from logs.summary import format_summary, summarize_file
    from logs.writer import TelemetryWriter, run_metadata
    from runtime.sim import simulate, warm_up

    config = _load(args)
    log_path: Path = args.log or _default_log_path(config.scenario)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    show = not args.quiet and sys.stderr.isatty()
    if not args.quiet:
        from base._jit import COMPILING_NOTICE, cached
        from runtime.simsteps import fly_steps

        if cached(fly_steps) is False:
            print(COMPILING_NOTICE, file=sys.stderr, flush=True)
    # compiles the kernels on a first run (cached afterwards); only those this run flies
    warm_up(config, pair=False, quantize_wire=args.quantize_wire)
    startup = process_age_s()
    start = time.perf_counter()
    with (
        TelemetryWriter(
            log_path,
            metadata=run_metadata(config.to_dict(), ["hytrack", *sys.argv[1:]]),
            config_toml=config.to_toml(),
        ) as writer,
        RunProgress(config.duration_s, config.n_steps, enabled=show) as progress,
    ):
        simulate(config, writer=writer, on_block=progress.block, quantize_wire=args.quantize_wire)
    wall = time.perf_counter() - start
    summary = summarize_file(log_path)  # the statistics the writer kept: no second read
    summary["wall_time_s"] = wall
    summary["startup_s"] = startup
    summary["real_time_factor"] = config.duration_s / wall if wall > 0 else None
    summary["log"] = str(log_path)
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    else:
        print(format_summary(summary))
        whole = process_age_s()
        print(
            f"\nflight       {config.duration_s:g} s simulated in {wall:.2f} s of wall time"
            f" ({config.duration_s / wall:.0f}x real time, the log written as it flies)"
        )
        print(
            f"command      {whole:.2f} s in all ({config.duration_s / whole:.0f}x real time"
            f" for the whole process): start-up {startup:.2f} s (the interpreter, imports and"
            " compiled kernels)"
        )
        print(f"log: {log_path}")
        print(f"review it: hytrack review {log_path} --plot {log_path.with_suffix('')}-plots")
    return 0


def _pair_options(args: argparse.Namespace) -> PairPorts:
    from link.pair import PairPorts

    return PairPorts.from_base(args.base_port, gcs_out=args.gcs_out_port)


def _impairment(args: argparse.Namespace) -> Impairment | None:
    from link.impair import parse_impairment

    return None if args.impair is None else parse_impairment(args.impair)


def _pin(args: argparse.Namespace) -> None:
    """The process's CPU and real-time priority, as ``--pin-cpu`` and ``--rt-priority`` ask."""
    from runtime.process import pin_to_cpu, take_rt_priority

    pin_to_cpu(args.pin_cpu)
    take_rt_priority(args.rt_priority)


def _process_options(args: argparse.Namespace) -> dict[str, Any]:
    """The options the vehicle and the controller process share (``VehicleOptions``,
    ``ControllerOptions``), from the pair's arguments."""
    return {
        "ports": _pair_options(args),
        "lockstep": args.lockstep,
        "log_path": args.log,
        "log_spool_only": args.log_spool_only,
        "log_space_bytes": args.spool_space_bytes,
        "impairment": _impairment(args),
    }


def sitl_main(args: argparse.Namespace) -> int:
    from sitl.app import VehicleOptions, run

    config = _load(args)
    _pin(args)
    return run(config, VehicleOptions(**_process_options(args)))


def _origin(args: argparse.Namespace) -> GeodeticOrigin:
    from link.pair import GeodeticOrigin

    return GeodeticOrigin() if args.origin is None else GeodeticOrigin.parse(args.origin)


def _signing_key(args: argparse.Namespace) -> bytes | None:
    from link.signing import load_key

    return None if args.signing_key is None else load_key(args.signing_key)


def ctl_main(args: argparse.Namespace) -> int:
    from flightctl.app import ControllerOptions, run

    config = _load(args)
    signing_key = _signing_key(args)
    _pin(args)
    options = ControllerOptions(
        **_process_options(args), origin=_origin(args), signing_key=signing_key
    )
    return run(config, options)


def fly_main(args: argparse.Namespace) -> int:
    from hytrack.fly import FlyOptions, flight_speed, fly
    from runtime.process import check_rt_priority

    start = time.perf_counter() - process_age_s()  # the process's start, on perf_counter
    config = _load(args)
    impairment = _impairment(args)  # a bad spec fails here, before anything starts
    _signing_key(args)  # so does a bad key file
    live = _foxglove_address(args.foxglove)  # and a bad or busy --foxglove address
    check_rt_priority(args.rt_priority)
    run_dir: Path = args.run_dir or Path("runs") / f"fly-{config.scenario}-{_stamp()}"
    options = FlyOptions(
        ports=_pair_options(args),
        lockstep=args.lockstep,
        run_dir=run_dir,
        pin_cpu=args.pin_cpu,
        rt_priority=args.rt_priority,
        show_progress=not args.quiet and sys.stderr.isatty(),
        say_compiling=not args.quiet,
        impairment=impairment,
        origin=_origin(args),
        signing_key_file=args.signing_key,
        keep_process_logs=args.keep_process_logs,
        run_log_space_bytes=args.run_log_space_bytes,
        spool_space_bytes=args.spool_space_bytes,
        foxglove=live,
    )
    result = fly(config, options, main)
    # imported once the flight is over: the summary's modules are no part of the start-up
    from logs.reader import LogReadError
    from logs.summary import format_summary, summarize_file

    merged = result.log
    summary = None
    if merged.exists():
        try:
            summary = summarize_file(merged)  # the statistics the log's writer kept: no re-read
        except LogReadError as exc:  # a log cut back to nothing (a disk full from the start)
            if result.log_loss is None:
                raise HytrackError(str(exc)) from None
    speed = flight_speed(config, result.reports)
    if summary is not None:
        summary["log"] = str(merged)
        summary["flight_speed"] = speed
        summary["command_time"] = command_time(result, start, time.perf_counter())
        if args.json:
            print(json.dumps(summary, indent=2, allow_nan=False))
        else:
            print(format_summary(summary))
            print()
            for line in format_times(summary["command_time"], speed):
                print(line)
            print(f"log: {merged} ({_size_text(merged)})")
    elif result.log_loss is not None:  # no log to summarize: how the flight went, all the same
        times = command_time(result, start, time.perf_counter())
        if args.json:
            report = {"log": None, "flight_speed": speed, "command_time": times}
            print(json.dumps(report, indent=2, allow_nan=False))
        else:
            for line in format_times(times, speed):
                print(line)
    if result.log_loss is not None:
        sys.stdout.flush()
        print(result.log_loss, file=sys.stderr)  # the command's last line
    return result.code


def _foxglove_address(text: str | None) -> tuple[str, int] | None:
    """``--foxglove [HOST:]PORT`` checked: a well-formed address whose TCP port is free now."""
    if text is None:
        return None
    import socket

    from logs.live import parse_address

    try:
        host, port = parse_address(text)
    except ValueError as exc:
        raise ConfigError("--foxglove", str(exc)) from None
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as exc:
            raise ConfigError(
                "--foxglove", f"cannot listen on {host}:{port}: {exc.strerror}"
            ) from None
    return host, port


def command_time(result: Any, start: float, end: float) -> dict[str, float | None]:
    """Wall times of ``hytrack fly``'s phases [s] from the process's start (``start``, on
    ``time.perf_counter``): ``startup_s`` (launch to armed), ``flight_s``
    (armed to the processes' end, as the launcher saw it), ``log_after_flight_s`` (until
    ``run.mcap`` was finished), ``whole_s`` (the whole command, summary printed)."""

    def span(a: float | None, b: float | None) -> float | None:
        return None if a is None or b is None else max(0.0, b - a)

    return {
        "startup_s": span(start, result.armed),
        "flight_s": span(result.armed, result.flight_ended),
        "log_after_flight_s": span(result.flight_ended, result.log_finished),
        "whole_s": end - start,
    }


def format_times(times: dict[str, float | None], speed: dict[str, float] | None) -> list[str]:
    """The ``flight`` and ``command`` lines: the flight's own pace, and what the user waited."""
    lines = []
    if speed is not None:
        lines.append(
            f"flight       {speed['simulated_s']:.3f} s simulated in"
            f" {speed['flight_wall_s']:.3f} s of wall time ({speed['real_time_factor']:.1f}x"
            f" real time, {speed['step_wall_us']:.0f} us per control step; the vehicle's count"
            " from its first armed command)"
        )

    def s(key: str) -> str:
        value = times.get(key)
        return "-" if value is None else f"{value:.2f} s"

    whole = times.get("whole_s")
    factor = ""
    if speed is not None and whole:
        factor = f" ({speed['simulated_s'] / whole:.1f}x real time for the whole command)"
    lines.append(
        f"command      {s('whole_s')} in all{factor}: start-up {s('startup_s')} (launch to"
        f" armed), flight {s('flight_s')}, log finished {s('log_after_flight_s')} after it"
    )
    return lines


def _size_text(path: Path) -> str:
    size = path.stat().st_size
    return f"{size / 1e6:.1f} MB" if size >= 1e5 else f"{size / 1e3:.0f} kB"


def _add_pair_arguments(p: argparse.ArgumentParser) -> None:
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep",
        dest="lockstep",
        action="store_true",
        default=True,
        help="advance only when the command for the last state arrived (default)",
    )
    mode.add_argument(
        "--realtime",
        dest="lockstep",
        action="store_false",
        help="pace the vehicle by the wall clock",
    )
    p.add_argument(
        "--base-port",
        type=int,
        default=14600,
        help="vehicle port; controller +1, ground-station socket +2 (default 14600)",
    )
    p.add_argument(
        "--gcs-out-port",
        type=int,
        default=14550,
        help="where ground-station telemetry goes (default 14550: QGroundControl, MAVProxy)",
    )
    p.add_argument(
        "--pin-cpu",
        type=int,
        help="pin the process(es) to this CPU (fly: both on it; pinned, a lockstep process"
        " sleeps rather than polls for its peer's answer; the log processes stay unpinned)",
    )
    p.add_argument(
        "--rt-priority",
        type=int,
        metavar="N",
        help="run the pair's processes under SCHED_FIFO at priority N (1-99; needs root or"
        " CAP_SYS_NICE): ordinary processes no longer delay a real-time flight",
    )
    p.add_argument(
        "--origin",
        metavar="LAT,LON,ALT_M",
        help="geodetic origin of the paper frame for GLOBAL_POSITION_INT and HOME_POSITION"
        " (default: 38.736946,-9.142685,100, Lisbon)",
    )
    p.add_argument(
        "--impair",
        metavar="SPEC",
        help="impair what the vehicle link sends, seeded: loss=P,delay=T,jitter=T,dup=P,"
        "reorder=P,corrupt=P,seed=N (P in [0, 1], T in s, ms or us, e.g. loss=0.1,delay=5ms;"
        " fly gives each process its own seed derived from N; ground stations stay clean)",
    )


def _add_fault_arguments(p: argparse.ArgumentParser, *, run_log: bool) -> None:
    """Fault injection for the tests of a disk that fills (docs/telemetry.md), left out of
    ``--help``: the room [bytes] the process spools (and ``fly``'s run.mcap) have."""
    p.add_argument("--spool-space-bytes", type=_positive_int, help=argparse.SUPPRESS)
    if run_log:
        p.add_argument("--run-log-space-bytes", type=_positive_int, help=argparse.SUPPRESS)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _add_signing_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--signing-key",
        type=Path,
        metavar="FILE",
        help="sign the ground-station link with MAVLink 2 signing: FILE holds a 32-byte key"
        " (32 raw bytes or 64 hex digits); unsigned or badly signed commands and parameter"
        " sets are then refused (default: no signing)",
    )


def _add_sweep_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--controllers",
        default="hybrid",
        metavar="LIST",
        help=f"comma-separated tracker.kind values to compare (of {', '.join(CONTROLLER_CHOICES)};"
        " default: hybrid)",
    )
    p.add_argument("--trials", type=int, default=1000, help="starts per controller (default 1000)")
    p.add_argument(
        "--noise-levels",
        default="0",
        metavar="LIST",
        help="comma-separated attitude-noise standard deviations [rad] to fly each controller"
        " at (default: 0)",
    )
    p.add_argument(
        "--model-error-levels",
        default="1",
        metavar="LIST",
        help="comma-separated model masses to fly each controller with, as factors of the"
        " vehicle's (the tracker believes factor x its mass; default: 1, the exact model);"
        " the report then draws the failure boundary: success against model error",
    )
    p.add_argument(
        "--starts",
        metavar="SPEC",
        help="where trials start: position=M,velocity=M/S,rate=RAD/S (uniform +- spreads),"
        " antipodal=SHARE (on the reference, near q = -q_ref), inverted=SHARE (on the"
        " reference, upside down),"
        " spread=RAD, h0=-1|0|1 (0: random; defaults 5, 3, 6, 0.1, 0.1, 0.05, 0)",
    )
    p.add_argument("--seed", type=int, default=1, help="seed of the starts and the noise")
    p.add_argument("--chunk", type=int, default=100, help="trials per task (default 100)")
    p.add_argument(
        "--dask",
        metavar="local|ADDRESS",
        help="fly the tasks on Dask: 'local' starts a LocalCluster of a process per core; an"
        " address (tcp://HOST:8786) uses a running scheduler and its workers",
    )
    p.add_argument("--out", type=Path, help="output folder (default: runs/sweep-...)")
    p.add_argument(
        "--no-wire",
        action="store_true",
        help="fly without the wire's float32 (default: state and command pass it, as in a pair)",
    )
    p.add_argument(
        "--success-position",
        type=float,
        default=0.1,
        metavar="M",
        help="success: final |p - pd| below this [m] (default 0.1)",
    )
    p.add_argument(
        "--success-omega",
        type=float,
        metavar="RAD/S",
        help="success also needs the final |omega - omega0| below this [rad/s] (default: not"
        " required; its settling time is reported either way)",
    )
    p.add_argument("--json", action="store_true", help="print summary.json instead of the table")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _float_list(text: str, parameter: str) -> tuple[float, ...]:
    from base.errors import ConfigError

    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ConfigError(
            parameter, f"expected numbers separated by commas, got {text!r}"
        ) from None


def sweep_main(args: argparse.Namespace) -> int:
    from hytrack.sweep.figures import Painters

    # First, before this process imports the kernels: the figures' processes import
    # matplotlib meanwhile, on the other core (hytrack.sweep.figures).
    with Painters() as painters:
        return _sweep(args, painters)


def _sweep(args: argparse.Namespace, painters: Painters) -> int:
    from base.errors import ConfigError
    from hytrack.sweep.command import format_summary, sweep
    from hytrack.sweep.spec import SweepSpec
    from hytrack.sweep.starts import StartDistribution, parse_starts
    from runtime.config import read

    controllers = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    for c in controllers:
        if c not in CONTROLLER_CHOICES:
            raise ConfigError(
                "--controllers", f"{c!r} is not one of {', '.join(CONTROLLER_CHOICES)}"
            )
    spec = SweepSpec(
        controllers=controllers,
        trials=args.trials,
        noise_levels_rad=_float_list(args.noise_levels, "--noise-levels"),
        model_mass_factors=_float_list(args.model_error_levels, "--model-error-levels"),
        seed=args.seed,
        starts=StartDistribution.from_dict(parse_starts(args.starts) if args.starts else {}),
        chunk=args.chunk,
        quantize_wire=not args.no_wire,
        success_position_m=args.success_position,
        success_omega_rad_s=args.success_omega,
        config=read(args.config),
        overrides=_overrides(args),
    )
    out = args.out if args.out is not None else Path("runs") / f"sweep-{_stamp()}"
    summary = sweep(spec, out, dask=args.dask, progress=not args.quiet, painters=painters)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary, out))
    return 0


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be a time in seconds of simulated time (a number), got {text!r}"
        ) from None
    return value


REVIEW_ERROR_PREFIX = "hytrack review: error: "
"""How ``hytrack review``'s one-line errors start: its own name first, as they always have."""


def _add_review_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "logs",
        metavar="LOG.mcap",
        type=Path,
        nargs="+",
        help="the run's MCAP log; give two (A B) to compare them",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument(
        "--from", dest="t_from_s", metavar="S", type=_seconds,
        help="start of the time range to review [s of simulated time] (default: the log's start)",
    )  # fmt: skip
    parser.add_argument(
        "--to", dest="t_to_s", metavar="S", type=_seconds,
        help="end of the time range to review [s] (default: the log's end)",
    )  # fmt: skip
    parser.add_argument(
        "--topics", action="store_true",
        help="print per-topic statistics: count, rate, first/last time, gaps",
    )  # fmt: skip
    parser.add_argument(
        "--plot", metavar="DIR", type=Path, help="write the figures as PNG files into DIR"
    )
    parser.add_argument(
        "--html", metavar="FILE", type=Path,
        help="write one self-contained interactive HTML report (opens offline)",
    )  # fmt: skip
    parser.add_argument(
        "--csv", metavar="DIR", type=Path,
        help="write one CSV per topic into DIR (default: every numeric topic)",
    )  # fmt: skip
    parser.add_argument(
        "--topic", metavar="T", action="append", dest="csv_topics",
        help="with --csv: export this topic (repeatable), e.g. --topic /tracker",
    )  # fmt: skip


def review_main(args: argparse.Namespace) -> int:
    from logs.review import run

    return run(args)


def config_main(args: argparse.Namespace) -> int:
    if args.sweep is None:
        if args.trial is not None or args.noise_level is not None or args.model_error_level:
            return _error("--trial and --noise-level need --sweep DIR")
        print(_load(args).to_toml(), end="")
        return 0
    from hytrack.sweep.replay import trial_config

    fixed = [n for n in ("config", *RUN_OPTIONS) if getattr(args, n) is not None]
    if fixed:
        given = ", ".join("--" + n.replace("_", "-") for n in fixed)
        return _error(f"--sweep: the sweep fixes the configuration; {given} cannot change it")
    trial = 0 if args.trial is None else args.trial
    config = trial_config(
        args.sweep, trial, args.controller, args.noise_level, args.model_error_level
    )
    print(config.to_toml(), end="")
    return 0


class _Parser(argparse.ArgumentParser):
    """Argument errors end with one line (and ``--help`` for the rest), not a usage dump.

    ``error_prefix``: how the line starts (default ``hytrack: error: PROG: ``; ``hytrack
    review`` keeps its own, ``hytrack review: error: ``)."""

    def __init__(self, *args: Any, error_prefix: str | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.error_prefix = error_prefix
        self.subcommands: dict[str, argparse.ArgumentParser] = {}
        """The parsers of the subcommands, by name (of the top-level parser)."""

    def error(self, message: str) -> NoReturn:
        prefix = self.error_prefix or f"hytrack: error: {self.prog}: "
        self.exit(2, f"{prefix}{message} (see {self.prog} --help)\n")


def ground_main(argv: Sequence[str]) -> int:
    """``hytrack ground``: the terminal dashboard, or with ``--web`` the web view."""
    from ground import monitor, web

    parser = _Parser(
        prog="hytrack ground",
        description="Live view of a flying hytrack controller (MAVLink over UDP): a terminal"
        " dashboard, or with --web a page in the browser.",
        parents=[monitor.build_parser()],
        add_help=False,
    )
    web.add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        if args.port is not None:
            listen = monitor.parse_endpoint(f"127.0.0.1:{args.port}")
        else:
            listen = monitor.parse_endpoint(args.connect or monitor.DEFAULT_CONNECT, scheme="udpin")
        controller = monitor.parse_endpoint(args.controller)
        web.check_arguments(args)
        key = monitor.load_signing_key(args.signing_key)
        live = monitor.parse_foxglove(args.foxglove)
    except monitor.UsageError as exc:
        parser.error(str(exc))
    if args.web:
        return web.run(listen, controller, args.web_host, args.web_port, key, args.web_token, live)
    return monitor.run(listen, controller, signing_key=key, foxglove=live)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hytrack",
        description="SITL flight controller around the hybrid global trajectory tracker"
        " of Casau et al.",
    )
    parser.add_argument("--version", action="version", version=f"hytrack {__version__}")
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=_Parser
    )
    parser.subcommands = sub.choices

    _add_sim_parser(sub)
    _add_fly_parser(sub)
    _add_process_parsers(sub)
    sub.add_parser(
        "ground", help="live dashboard of a flight, in the terminal or (--web) a browser"
    )
    review = sub.add_parser(
        "review",
        help="summarize and plot an MCAP log",
        description="Summarise a hytrack MCAP log (errors, jumps, height loss, thrust, topics),"
        " plot it, export it as CSV or as one interactive HTML file; with two logs, compare them.",
        error_prefix=REVIEW_ERROR_PREFIX,
    )
    _add_review_arguments(review)
    review.set_defaults(func=review_main, error_prefix=REVIEW_ERROR_PREFIX)

    sw = sub.add_parser(
        "sweep",
        help="global-convergence study: seeded starts x controllers x noise levels",
        description="Fly every controller of --controllers at every attitude-noise level of"
        " --noise-levels from the same --trials seeded starts, through the batch kernels (in"
        " this process, or on Dask with --dask), and write OUT/trials.parquet (a row per"
        " flight), summary.json, claims.md, figures/*.png and report.html (docs/sweep.md).",
    )
    _add_run_arguments(sw, controller=False)  # --noise: its attitude part is each level's
    _add_sweep_arguments(sw)
    sw.set_defaults(func=sweep_main)

    _add_config_parser(sub)
    return parser


def _add_sim_parser(sub: Any) -> None:
    """``hytrack sim``: one process, logged."""
    sim = sub.add_parser("sim", help="fly a scenario in one process and log it to MCAP")
    _add_run_arguments(sim)
    sim.add_argument("--log", type=Path, help="MCAP log path (default: runs/sim-...mcap)")
    sim.add_argument("--json", action="store_true", help="print the summary as JSON")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.add_argument(
        "--quantize-wire",
        action="store_true",
        help="pass state and command through the wire's float32 (what a lockstep pair flies)",
    )
    sim.set_defaults(func=sim_main)


def _add_fly_parser(sub: Any) -> None:
    """``hytrack fly``: the process pair, its run folder, its live server."""
    fly = sub.add_parser("fly", help="fly the vehicle and controller processes over MAVLink/UDP")
    _add_run_arguments(fly)
    _add_pair_arguments(fly)
    fly.add_argument("--run-dir", type=Path, help="folder of the run (default: runs/fly-...)")
    fly.add_argument("--json", action="store_true", help="print the summary as JSON")
    fly.add_argument("--quiet", action="store_true", help="no progress bar")
    fly.add_argument(
        "--keep-process-logs",
        action="store_true",
        help="also write each process's own log (controller.mcap, vehicle.mcap) into the run"
        " folder (default: run.mcap only)",
    )
    _add_signing_argument(fly)
    _add_fault_arguments(fly, run_log=True)
    fly.add_argument(
        "--foxglove",
        metavar="[HOST:]PORT",
        help="serve the run live on the Foxglove WebSocket protocol (the topics and schemas of"
        " run.mcap, as they are written; HOST default 127.0.0.1): open it in Foxglove or"
        " Lichtblick as a Foxglove WebSocket connection (docs/ground-stations.md)",
    )
    fly.set_defaults(func=fly_main)


def _add_process_parsers(sub: Any) -> None:
    """``hytrack sitl`` and ``hytrack ctl``: the pair's two processes, as the launcher starts
    them."""
    for name, func, helptext in (
        ("sitl", sitl_main, "the vehicle process (eq. 2 over MAVLink/UDP)"),
        ("ctl", ctl_main, "the controller process (the tracker over MAVLink/UDP)"),
    ):
        p = sub.add_parser(name, help=helptext)
        _add_run_arguments(p)
        _add_pair_arguments(p)
        p.add_argument("--log", type=Path, help="MCAP log of this process")
        p.add_argument(
            "--log-spool-only",
            action="store_true",
            help="keep the log's records in LOG.spool and write no MCAP file (hytrack fly"
            " writes the run's run.mcap from both processes' spools)",
        )
        if name == "ctl":
            _add_signing_argument(p)
        _add_fault_arguments(p, run_log=False)
        p.set_defaults(func=func)


def _add_config_parser(sub: Any) -> None:
    """``hytrack config``: the resolved configuration, or one flight of a sweep's."""
    cfg = sub.add_parser("config", help="print the resolved configuration as TOML")
    _add_run_arguments(cfg)
    cfg.add_argument(
        "--sweep",
        type=Path,
        metavar="DIR",
        help="the configuration of one flight of the sweep in DIR (--trial, --controller,"
        " --noise-level; default: trial 0 of its first cell): hytrack fly --config of it flies"
        " that row again, logged",
    )
    cfg.add_argument("--trial", type=int, help="with --sweep: the trial number")
    cfg.add_argument("--noise-level", type=float, metavar="RAD", help="with --sweep: the cell's")
    cfg.add_argument(
        "--model-error-level",
        type=float,
        metavar="F",
        help="with --sweep: the cell's model mass factor (--model-error-levels)",
    )
    cfg.set_defaults(func=config_main)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line on ``argv`` (default: the process's); the exit status."""
    try:
        return _dispatch(list(sys.argv[1:] if argv is None else argv))
    except SystemExit as exc:  # argparse's --help and its one-line errors
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except BrokenPipeError:
        # The reader of our output went away (``hytrack review a b | head``): not an error.
        # Point stdout at /dev/null so that the interpreter's final flush does not fail too.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def _dispatch(argv: list[str]) -> int:
    if argv and argv[0] == "ground":
        return ground_main(argv[1:])
    parser = _parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # said by the subcommand's parser: its name and its --help
        parser.subcommands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        return int(args.func(args))
    except HytrackError as exc:
        return _error(str(exc), getattr(args, "error_prefix", "hytrack: error: "))
    except KeyboardInterrupt:
        return _error("interrupted")


def entry() -> NoReturn:
    """The ``hytrack`` command: :func:`main`, then the process ends at once (its output
    flushed): every file is closed by then, and the teardown of numba's and LLVM's state
    (some tenths of a second) is time the user would wait for nothing."""
    code = main()  # argparse's --help and errors included
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    entry()
