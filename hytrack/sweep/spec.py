"""What a sweep flies: controllers x noise levels x model errors x seeded starts, and how it is
cut in chunks.

A sweep is a grid: every controller of ``controllers`` at every attitude-noise level of
``noise_levels`` and every model mass of ``model_mass_factors`` (the tracker's mass as a factor
of the vehicle's, ``--model-error-levels``) flies the same ``trials`` starts
(:mod:`hytrack.sweep.starts`). A *task* is one chunk of consecutive trials of one cell; tasks
are what go to the threads of this process or to the workers of a Dask cluster, and their
results are written in task order, so the file is the same whoever flew them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from base.errors import ConfigError
from base.validation import require_range
from hytrack.sweep.starts import StartDistribution, within
from runtime.config import RunConfig, build

MAX_TRIALS = 2**20
"""Trials per sweep at most: a trial's noise seed is ``seed * 2^20 + trial`` (exact in the
float the kernels carry for ``seed < 2^32``)."""


@dataclass(frozen=True)
class Task:
    """A chunk of trials ``first .. first + count - 1`` of one cell of the grid."""

    index: int
    controller: str
    noise_level_rad: float
    first: int
    count: int
    model_mass_factor: float = 1.0
    """The tracker's mass as a factor of the vehicle's."""


class Cell(NamedTuple):
    """One cell of the grid."""

    noise_level_rad: float
    model_mass_factor: float
    controller: str


@dataclass(frozen=True)
class SweepSpec:
    """A sweep (module notes). ``config`` and ``overrides`` are what :func:`runtime.config.build`
    takes (a parsed TOML mapping and the command line's overrides, ``controller`` and the
    attitude noise excepted: the grid sets those)."""

    controllers: tuple[str, ...] = ("hybrid",)
    trials: int = 1000
    noise_levels_rad: tuple[float, ...] = (0.0,)
    model_mass_factors: tuple[float, ...] = (1.0,)
    seed: int = 1
    starts: StartDistribution = field(default_factory=StartDistribution)
    chunk: int = 100
    quantize_wire: bool = True
    success_position_m: float = 0.1
    success_omega_rad_s: float | None = None
    """Also require ``|omega - omega0|`` below this at the end (none by default: the law's yaw
    mode settles with a 20 s time constant, and under attitude noise the final sample of
    ``omega - omega0`` is mostly noise; its settling time is a column of its own)."""
    config: Mapping[str, Any] = field(default_factory=dict)
    overrides: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.controllers:
            raise ConfigError("--controllers", "name at least one controller")
        if len(set(self.controllers)) != len(self.controllers):
            raise ConfigError("--controllers", f"names a controller twice: {self.controllers}")
        if isinstance(self.trials, bool) or not isinstance(self.trials, int):
            raise ConfigError("--trials", "must be a whole number")
        within(self.trials, "--trials", 1, MAX_TRIALS)
        if not self.noise_levels_rad:
            raise ConfigError("--noise-levels", "name at least one level")
        for level in self.noise_levels_rad:
            within(level, "--noise-levels", 0.0, 0.5)
        if not self.model_mass_factors:
            raise ConfigError("--model-error-levels", "name at least one factor")
        for factor in self.model_mass_factors:
            require_range(factor, "--model-error-levels", 0.0, 10.0, high_open=False)
        if len(set(self.model_mass_factors)) != len(self.model_mass_factors):
            raise ConfigError("--model-error-levels", "names a factor twice")
        within(self.seed, "--seed", 0, 2**32 - 1)
        within(self.chunk, "--chunk", 1, 100_000)
        require_range(self.success_position_m, "--success-position", 0.0, 100.0)
        if self.success_omega_rad_s is not None:
            require_range(self.success_omega_rad_s, "--success-omega", 0.0, 100.0)
        for controller in self.controllers:
            for factor in self.model_mass_factors:  # refuse a bad one at start
                self.run_config(controller, self.noise_levels_rad[0], factor)

    def run_config(
        self, controller: str, noise_level_rad: float, model_mass_factor: float = 1.0
    ) -> RunConfig:
        """The run configuration one cell of the grid flies. Its model's mass is
        ``model_mass_factor`` of the vehicle's, its inertia that of ``--model-error``."""
        noise = dict(self.overrides.get("noise") or {})
        noise["attitude_rad"] = noise_level_rad
        rest = {k: v for k, v in self.overrides.items() if k not in ("noise", "model_error")}
        model = {**(self.overrides.get("model_error") or {}), "mass": model_mass_factor}
        return build(self.config, **rest, controller=controller, noise=noise, model_error=model)

    @property
    def reference_mass_factor(self) -> float:
        """The model error of the figures drawn for one model: the factor nearest 1."""
        return min(self.model_mass_factors, key=lambda f: (abs(f - 1.0), f))

    @property
    def cells(self) -> list[Cell]:
        """The grid's cells in the order the file holds them."""
        return [
            Cell(level, factor, c)
            for level in self.noise_levels_rad
            for factor in self.model_mass_factors
            for c in self.controllers
        ]

    def tasks(self) -> list[Task]:
        out: list[Task] = []
        for cell in self.cells:
            for first in range(0, self.trials, self.chunk):
                count = min(self.chunk, self.trials - first)
                out.append(
                    Task(len(out), cell.controller, cell.noise_level_rad, first, count,
                         cell.model_mass_factor)
                )  # fmt: skip
        return out

    @property
    def flights(self) -> int:
        return self.trials * len(self.cells)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SweepSpec:
        """The sweep :meth:`to_dict` recorded."""
        return cls(
            **{
                **d,
                "controllers": tuple(d["controllers"]),
                "noise_levels_rad": tuple(d["noise_levels_rad"]),
                "model_mass_factors": tuple(d.get("model_mass_factors", (1.0,))),
                "starts": StartDistribution(**d["starts"]),
            }
        )

    def to_dict(self) -> dict[str, Any]:
        """The sweep as ``summary.json`` records it (enough to run it again)."""
        return {
            "controllers": list(self.controllers),
            "trials": self.trials,
            "noise_levels_rad": list(self.noise_levels_rad),
            "model_mass_factors": list(self.model_mass_factors),
            "seed": self.seed,
            "starts": self.starts.to_dict(),
            "chunk": self.chunk,
            "quantize_wire": self.quantize_wire,
            "success_position_m": self.success_position_m,
            "success_omega_rad_s": self.success_omega_rad_s,
            "config": dict(self.config),
            "overrides": dict(self.overrides),
        }


def noise_seed(seed: int, trial: int) -> int:
    """The measurement-noise seed of a trial: the same for every controller and level."""
    return seed * MAX_TRIALS + trial
