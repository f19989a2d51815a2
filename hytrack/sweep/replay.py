"""A row of a sweep as a run configuration: fly any trial again, through the pair, logged.

The configuration is the sweep's own for that cell (:meth:`hytrack.sweep.spec.SweepSpec.
run_config`: scenario, rates, vehicle, tuning, controller, noise level) with the trial's start
as ``[initial]`` and its seed as ``[noise] seed`` (and ``[disturbance] seed``: a trial's gusts are
its own too). ``hytrack sim --quantize-wire`` of it
flies the row's flight bit for bit, and so does ``hytrack fly`` (lockstep), which equals that
simulation; a trial that diverged is flown past where the sweep stopped it (the 20 m ball).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import pyarrow.compute as pc
import pyarrow.parquet as pq

from base.errors import ConfigError
from hytrack.sweep.run import STATE_COLUMNS
from hytrack.sweep.spec import SweepSpec
from runtime.config import RunConfig, build


def spec_of(out_dir: Path) -> SweepSpec:
    """The sweep that wrote ``out_dir`` (its ``summary.json``)."""
    try:
        spec = json.loads((out_dir / "summary.json").read_text())["spec"]
    except FileNotFoundError:
        raise ConfigError(
            "--sweep", f"no summary.json in {out_dir}: not a finished sweep"
        ) from None
    return SweepSpec.from_dict(spec)


def trial_config(
    out_dir: Path,
    trial: int,
    controller: str | None = None,
    noise_level_rad: float | None = None,
    model_mass_factor: float | None = None,
) -> RunConfig:
    """The configuration that flies ``trial`` of the sweep in ``out_dir`` (module notes); the
    controller, noise level and model error default to the sweep's first."""
    spec = spec_of(out_dir)
    controller = spec.controllers[0] if controller is None else controller
    level = spec.noise_levels_rad[0] if noise_level_rad is None else noise_level_rad
    factor = spec.model_mass_factors[0] if model_mass_factor is None else model_mass_factor
    if controller not in spec.controllers:
        raise ConfigError("--controller", f"the sweep flew {', '.join(spec.controllers)}")
    if level not in spec.noise_levels_rad:
        levels = ", ".join(f"{x:g}" for x in spec.noise_levels_rad)
        raise ConfigError("--noise-level", f"the sweep flew {levels}")
    if factor not in spec.model_mass_factors:
        factors = ", ".join(f"{x:g}" for x in spec.model_mass_factors)
        raise ConfigError("--model-error-level", f"the sweep flew {factors}")
    table = pq.read_table(out_dir / "trials.parquet")
    match = pc.and_(
        pc.and_(pc.equal(table["trial"], trial), pc.equal(table["controller"], controller)),
        pc.equal(table["attitude_noise_rad"], level),
    )
    if "model_mass_factor" in table.column_names:
        match = pc.and_(match, pc.equal(table["model_mass_factor"], factor))
    rows = table.filter(match).to_pylist()
    if not rows:
        raise ConfigError("--trial", f"must be in [0, {spec.trials - 1}], got {trial}")
    row: dict[str, Any] = rows[0]
    base = spec.run_config(controller, level, factor)
    x = [row[name] for name in STATE_COLUMNS]
    initial = {"p": x[0:3], "v": x[3:6], "q": x[6:10], "omega": x[10:13], "h": row["start_h"]}
    data = base.to_dict()
    data["initial"] = initial
    data["noise"] = {**dataclasses.asdict(base.noise), "seed": row["noise_seed"]}
    if not base.disturbance.is_off:  # the trial's gusts: the same seed, other channels
        data["disturbance"] = {**base.disturbance.to_dict(), "seed": row["noise_seed"]}
    return build(data, duration_s=base.duration_s)
