"""``hytrack``: the command line. Each subcommand parses its arguments and calls a library.

hytrack sim      fly a scenario in one process (no network), log to MCAP, print a summary
hytrack review   summarize a log, as text or JSON, and plot it
hytrack config   print the resolved configuration of a scenario as TOML
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from flightctl.errors import HytrackError
from hytrack import __version__
from hytrack.scenarios import SCENARIOS

if TYPE_CHECKING:
    from hytrack.config import RunConfig


def _error(message: str) -> int:
    print(f"hytrack: error: {message}", file=sys.stderr)
    return 2


def _add_run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenario", choices=sorted(SCENARIOS), help="named scenario (default: paper, Section V)"
    )
    p.add_argument("--config", type=Path, help="TOML file with [tracker], [vehicle], ... tables")
    p.add_argument("--duration", type=float, metavar="S", help="simulated seconds (default 20)")
    p.add_argument("--rate-hz", type=float, help="controller rate [Hz] (default 250)")
    p.add_argument("--physics-rate-hz", type=float, help="physics rate [Hz] (default 1000)")


def _load(args: argparse.Namespace) -> RunConfig:
    from hytrack.config import load

    return load(
        args.config,
        scenario=args.scenario,
        duration_s=args.duration,
        rate_hz=args.rate_hz,
        physics_rate_hz=args.physics_rate_hz,
    )


def _default_log_path(scenario: str) -> Path:
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"sim-{scenario}-{stamp}.mcap"


def sim_main(args: argparse.Namespace) -> int:
    from hytrack.progress import RunProgress
    from hytrack.sim import simulate
    from logs.reader import read_log
    from logs.review import format_summary, summarize
    from logs.writer import TelemetryWriter, run_metadata

    config = _load(args)
    log_path: Path = args.log or _default_log_path(config.scenario)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    show = not args.quiet and sys.stderr.isatty()
    start = time.perf_counter()
    with (
        TelemetryWriter(
            log_path,
            metadata=run_metadata(config.to_dict(), ["hytrack", *sys.argv[1:]]),
            config_toml=config.to_toml(),
        ) as writer,
        RunProgress(config.duration_s, config.n_steps, enabled=show) as progress,
    ):
        simulate(config, writer=writer, on_step=progress)
    wall = time.perf_counter() - start
    summary = summarize(read_log(log_path))
    summary["wall_time_s"] = wall
    summary["real_time_factor"] = config.duration_s / wall if wall > 0 else None
    summary["log"] = str(log_path)
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    else:
        print(format_summary(summary))
        print(f"\nwall time {wall:.2f} s ({config.duration_s / wall:.0f}x real time)")
        print(f"log: {log_path}")
        print(f"review it: hytrack review {log_path} --plot {log_path.with_suffix('')}-plots")
    return 0


def config_main(args: argparse.Namespace) -> int:
    print(_load(args).to_toml(), end="")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hytrack",
        description="SITL flight controller around the hybrid global trajectory tracker"
        " of Casau et al.",
    )
    parser.add_argument("--version", action="version", version=f"hytrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sim = sub.add_parser("sim", help="fly a scenario in one process and log it to MCAP")
    _add_run_arguments(sim)
    sim.add_argument("--log", type=Path, help="MCAP log path (default: runs/sim-...mcap)")
    sim.add_argument("--json", action="store_true", help="print the summary as JSON")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=sim_main)

    review = sub.add_parser("review", help="summarize and plot an MCAP log", add_help=False)
    review.set_defaults(func=None)

    cfg = sub.add_parser("config", help="print the resolved configuration as TOML")
    _add_run_arguments(cfg)
    cfg.set_defaults(func=config_main)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "review":
        from logs.review import main as review_main

        return review_main(argv[1:])
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args))
    except HytrackError as exc:
        return _error(str(exc))
    except KeyboardInterrupt:
        return _error("interrupted")


if __name__ == "__main__":
    sys.exit(main())
