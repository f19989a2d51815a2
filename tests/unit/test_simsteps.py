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


@pytest.mark.parametrize("compiled", [True, False])
def test_a_non_finite_command_stops_the_run_with_the_steps_before_it_logged(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, compiled: bool
) -> None:
    """Step 259 (t = 1.036 s, in the second block of 250) gets a NaN thrust: the run stops
    with a message naming the time, nothing is applied, and the log, closed, holds every
    step before it."""
    import numpy as np

    from logs import schemas
    from logs.reader import read_log
    from runtime import sim, simsteps
    from tracking import flat

    bad = 259
    if compiled:
        real = simsteps.fly_steps

        def fly_steps(memory, first, rows, *args):  # type: ignore[no-untyped-def]
            if first + rows <= bad:
                return real(memory, first, rows, *args)
            memory, m, saturated, _ = real(memory, first, bad - first + 1, *args)
            args[-1][m - 1, flat.COMMAND_AT] = np.nan
            return memory, m, saturated, simsteps.STOPPED_NONFINITE

        monkeypatch.setattr(simsteps, "fly_steps", fly_steps)
    else:
        real_step = sim.controller_step_into

        def controller_step_into(*args):  # type: ignore[no-untyped-def]
            f_norm, record, motors = real_step(*args)
            if args[6] >= bad * 0.004 - 1e-9:  # t_s
                record = (*record[: flat.COMMAND_AT], np.nan, *record[flat.COMMAND_AT + 1 :])
            return f_norm, record, motors

        monkeypatch.setattr(sim, "controller_step_into", controller_step_into)
    config = build({}, scenario="paper", duration_s=3.0)
    path = tmp_path / "run.mcap"
    writer = TelemetryWriter(path, metadata=META, config_toml=None)
    with writer, pytest.raises(sim.NonFiniteCommandError, match=r"t = 1\.036000 s"):
        _simulate_flat(config, writer, False, None, compiled=compiled)
    times = read_log(path).topics[schemas.VEHICLE_STATE].log_time_ns
    assert times.tolist() == [k * 4_000_000 for k in range(bad)]
