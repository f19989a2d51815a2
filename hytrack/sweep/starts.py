"""The sweep's initial conditions: seeded draws that depend on ``(seed, trial)`` alone.

Each trial's start is a function of the sweep's seed and the trial's number, drawn with the
counter-based generator of :mod:`plant.noise` (no stream): the same trial starts the same
whether it is flown alone, in a chunk of any size, in this process or on a Dask worker, and
every controller and noise level of a sweep flies the same starts (a paired comparison).

Three kinds of start (:class:`StartDistribution`), chosen per trial with the given shares:

``uniform``
    Position ``pd(0)`` plus uniform in ``+-position_m`` per axis, velocity uniform in
    ``+-velocity_m_s``, attitude uniform on S^3 (four Gaussians normalized: either sign, any
    tilt), body rate uniform in ``+-rate_rad_s``.
``antipodal``
    On the reference (``p = pd(0)``, ``v = pd'(0)``, ``omega = 0``) with ``q`` near ``-q_ref``,
    ``q_ref`` the attitude whose thrust axis gives the reference's acceleration (no twist about
    it): the reference's attitude on the other sheet of the double cover, ``q1`` near ``-1``
    (the Section V start, where continuous quaternion feedback unwinds a full turn).
``inverted``
    On the reference, upside down from ``q_ref``: a half turn about a body axis of uniform
    direction in its horizontal plane, so the error's ``eta1`` is near 0, where a switch without
    hysteresis is at the mercy of noise.

The special kinds are perturbed by a Gaussian rotation vector of ``spread_rad`` per axis.
``h(0)`` is +-1 with equal odds, or the value ``h0`` fixes.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from base import quat
from base._jit import kernel
from base.errors import ConfigError
from base.quat import Quat
from base.validation import check_keys, parse_numbers, require_range
from plant.noise import gaussian, uniform
from runtime.config import RunConfig

START_KINDS = ("uniform", "antipodal", "inverted")
"""The names of the kinds of start, by their code in the ``start_kind`` column."""

StartVector = tuple[float, float, float, float, float, float, float]
"""``(position_m, velocity_m_s, rate_rad_s, share_antipodal, share_inverted, spread_rad, h0)``
(``h0`` 0 for +-1 at random)."""

_CHANNEL = 1000  # the draws' channels: clear of the measurement noise's


def within(value: object, parameter: str, low: float, high: float) -> float:
    """``value`` in the closed interval ``[low, high]`` (else the parameter's error)."""
    return require_range(value, parameter, low, high, low_open=False, high_open=False)


@dataclass(frozen=True)
class StartDistribution:
    """Where the sweep's trials start (module notes)."""

    position_m: float = 5.0
    velocity_m_s: float = 3.0
    rate_rad_s: float = 6.0
    share_antipodal: float = 0.1
    share_inverted: float = 0.1
    spread_rad: float = 0.05
    h0: int = 0
    """+1 or -1 for every trial; 0: +-1 with equal odds."""

    def __post_init__(self) -> None:
        within(self.position_m, "starts.position_m", 0.0, 100.0)
        within(self.velocity_m_s, "starts.velocity_m_s", 0.0, 50.0)
        within(self.rate_rad_s, "starts.rate_rad_s", 0.0, 50.0)
        within(self.share_antipodal, "starts.share_antipodal", 0.0, 1.0)
        within(self.share_inverted, "starts.share_inverted", 0.0, 1.0)
        if self.share_antipodal + self.share_inverted > 1.0:
            raise ConfigError(
                "starts.share_antipodal + starts.share_inverted",
                f"must be at most 1, got {self.share_antipodal + self.share_inverted:g}",
            )
        within(self.spread_rad, "starts.spread_rad", 0.0, math.pi)
        if self.h0 not in (-1, 0, 1):
            raise ConfigError("starts.h0", f"must be -1, 0 (random) or 1, got {self.h0!r}")

    @classmethod
    def from_dict(cls, table: dict[str, Any]) -> StartDistribution:
        check_keys(table, set(cls.__dataclass_fields__), "starts")
        try:
            return cls(**{k: (int(v) if k == "h0" else float(v)) for k, v in table.items()})
        except (TypeError, ValueError) as exc:
            raise ConfigError("starts", f"values must be numbers: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def vector(self) -> StartVector:
        return (
            float(self.position_m),
            float(self.velocity_m_s),
            float(self.rate_rad_s),
            float(self.share_antipodal),
            float(self.share_inverted),
            float(self.spread_rad),
            float(self.h0),
        )


def parse_starts(spec: str) -> dict[str, Any]:
    """``--starts position=5,antipodal=0.2,h0=1``: the :class:`StartDistribution` keys given
    (``antipodal``, ``inverted``, ``velocity``, ``rate``, ``position``, ``spread`` short)."""
    short = {"position": "position_m", "velocity": "velocity_m_s", "rate": "rate_rad_s",
             "antipodal": "share_antipodal", "inverted": "share_inverted",
             "spread": "spread_rad", "h0": "h0"}  # fmt: skip
    return parse_numbers(spec, "--starts", short, integers={"h0"})


@kernel
def _rotation_vector_quat(seed: float, trial: int, channel: int, sigma: float) -> Quat:
    """``exp(delta / 2)``, ``delta ~ N(0, sigma^2 I)``: a small random rotation."""
    d = (
        sigma * gaussian(seed, trial, channel),
        sigma * gaussian(seed, trial, channel + 1),
        sigma * gaussian(seed, trial, channel + 2),
    )
    angle = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if angle == 0.0:
        return quat.IDENTITY
    return quat.from_axis_angle((d[0] / angle, d[1] / angle, d[2] / angle), angle)


@kernel
def start_of(
    seed: float, trial: int, ref: tuple[float, ...], dist: StartVector
) -> tuple[tuple[float, ...], float, int]:
    """Trial ``trial``'s start: ``(x0, h0, kind)`` (13-state of the paper's frame, ``h(0)``,
    the index in :data:`START_KINDS`). ``ref``: ``pd(0)``, ``pd'(0)``, ``q_ref``
    (:func:`reference_start`)."""
    pos, vel, rate, s_anti, s_inv, spread, h_fixed = dist
    c = _CHANNEL
    pd0 = (ref[0], ref[1], ref[2])
    q_ref = (ref[6], ref[7], ref[8], ref[9])
    p = (
        pd0[0] + pos * (2.0 * uniform(seed, trial, c + 1) - 1.0),
        pd0[1] + pos * (2.0 * uniform(seed, trial, c + 2) - 1.0),
        pd0[2] + pos * (2.0 * uniform(seed, trial, c + 3) - 1.0),
    )
    pick = uniform(seed, trial, c + 0)
    if pick <= s_anti:
        kind = 1
        q = quat.multiply(quat.negate(q_ref), _rotation_vector_quat(seed, trial, c + 20, spread))
    elif pick <= s_anti + s_inv:
        kind = 2
        phi = 2.0 * math.pi * uniform(seed, trial, c + 10)
        flipped = quat.multiply(q_ref, (0.0, math.cos(phi), math.sin(phi), 0.0))
        q = quat.multiply(flipped, _rotation_vector_quat(seed, trial, c + 20, spread))
    else:
        kind = 0
        g = (
            gaussian(seed, trial, c + 30),
            gaussian(seed, trial, c + 31),
            gaussian(seed, trial, c + 32),
            gaussian(seed, trial, c + 33),
        )
        q = quat.normalize(g)
    if kind == 0:
        v = (
            vel * (2.0 * uniform(seed, trial, c + 4) - 1.0),
            vel * (2.0 * uniform(seed, trial, c + 5) - 1.0),
            vel * (2.0 * uniform(seed, trial, c + 6) - 1.0),
        )
        w = (
            rate * (2.0 * uniform(seed, trial, c + 7) - 1.0),
            rate * (2.0 * uniform(seed, trial, c + 8) - 1.0),
            rate * (2.0 * uniform(seed, trial, c + 9) - 1.0),
        )
    else:  # on the reference, not turning
        p = pd0
        v = (ref[3], ref[4], ref[5])
        w = (0.0, 0.0, 0.0)
    h0 = h_fixed if h_fixed != 0.0 else (1.0 if uniform(seed, trial, c + 11) <= 0.5 else -1.0)
    x = (p[0], p[1], p[2], v[0], v[1], v[2], q[0], q[1], q[2], q[3], w[0], w[1], w[2])
    return x, h0, kind


@kernel
def _starts_into(
    seed: float,
    first: int,
    ref: tuple[float, ...],
    dist: StartVector,
    x0s: np.ndarray,
    h0s: np.ndarray,
    kinds: np.ndarray,
) -> None:
    for i in range(x0s.shape[0]):
        x, h0, kind = start_of(seed, first + i, ref, dist)
        for j in range(13):
            x0s[i, j] = x[j]
        h0s[i] = h0
        kinds[i] = kind


def reference_start(config: RunConfig) -> tuple[float, ...]:
    """``pd(0)``, ``pd'(0)`` and ``q_ref``, the attitude whose thrust axis ``R e3`` gives the
    reference's acceleration, ``(pd''(0) + g e3) / |.|``, turned to it from level by the
    shortest rotation: the 10-vector :func:`start_of` takes."""
    pd, pd_d, pd_dd = config.reference.at(0.0)[:3]
    g = config.tracker.gravity_m_s2
    up = (pd_dd[0], pd_dd[1], pd_dd[2] + g)
    n = math.sqrt(up[0] ** 2 + up[1] ** 2 + up[2] ** 2)
    q_ref = quat.between((0.0, 0.0, 1.0), (up[0] / n, up[1] / n, up[2] / n))
    return (*pd, *pd_d, *q_ref)


def starts(
    seed: int, first: int, count: int, config: RunConfig, dist: StartDistribution
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The starts of trials ``first .. first + count - 1`` around ``config``'s reference:
    ``(x0s (N, 13), h0s, kinds)``."""
    x0s = np.empty((count, 13))
    h0s = np.empty(count)
    kinds = np.empty(count, dtype=np.int8)
    _starts_into(float(seed), first, reference_start(config), dist.vector(), x0s, h0s, kinds)
    return x0s, h0s, kinds
