"""The in-process simulation's compiled loop (runtime.simsteps) against its steps called one at
a time from Python: the same flight and the same log, byte for byte."""

from __future__ import annotations

from pathlib import Path

import pytest
from test_logsink import META

from logs.writer import TelemetryWriter
from runtime.config import build
from runtime.sim import _simulate_flat


@pytest.mark.parametrize(
    ("quantize_wire", "noise"),
    [(False, None), (True, None), (True, {"attitude_rad": 0.01, "rate_rad_s": 0.02, "seed": 3})],
)
def test_the_compiled_loop_flies_and_logs_what_the_steps_from_python_do(
    tmp_path: Path, quantize_wire: bool, noise: dict[str, float] | None
) -> None:
    # 2.2 s: the jump at t = 0 (a step written one by one), blocks of 250 and a partial one
    config = build({}, scenario="paper", duration_s=2.2, noise=noise)
    runs = {}
    for compiled in (False, True):
        path = tmp_path / f"{compiled}.mcap"
        writer = TelemetryWriter(
            path, metadata=META, config_toml=None, chunk_size=50_000, flush_interval_s=1e9
        )
        with writer:
            result = _simulate_flat(config, writer, quantize_wire, None, compiled=compiled)
        runs[compiled] = (result, path.read_bytes())
    (slow, slow_log), (fast, fast_log) = runs[False], runs[True]
    assert fast_log == slow_log
    assert fast.final_state == slow.final_state and fast.final_memory == slow.final_memory
    assert fast.jumps == slow.jumps and len(fast.jumps) >= 1
    assert fast.steps == slow.steps and fast.saturated_steps == slow.saturated_steps
    assert fast.final_diagnostics == slow.final_diagnostics


def test_the_progress_bar_follows_the_blocks_and_counts_their_jumps() -> None:
    from hytrack.progress import RunProgress
    from runtime.sim import simulate

    config = build({}, scenario="paper", duration_s=3.0)  # 751 steps: 3 blocks of 250 and 1
    progress = RunProgress(config.duration_s, config.n_steps, enabled=True)
    shown: list[dict[str, float]] = []
    progress._progress.update = lambda task, **fields: shown.append(fields)  # type: ignore[method-assign]
    result = simulate(config, on_block=progress.block)
    assert [s["completed"] for s in shown] == [250, 500, 750, 751]
    assert [s["t"] for s in shown] == [0.996, 1.996, 2.996, 3.0]
    assert shown[-1]["jumps"] == len(result.jumps) == 1
