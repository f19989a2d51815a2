"""An external wrench on the vehicle (``[disturbance]``): constant and gusting, seeded, repeatable.

The wrench enters eq. (2) additively, a force in the world frame and a torque in body axes::

    m v' = R(q) e3 T - m g e3 + f_w        (2b) with the force
    J ω' = -S(ω) J ω + M + τ_b             (2d) with the torque

(:func:`plant.dynamics.derivative_wrench`). The controller is not told: its prediction
(:mod:`tracking.sampled`) flies eq. (2) without it.

Each axis of ``f_w`` and ``τ_b`` is its constant part plus a gust ``σ g_c(t)`` of standard
deviation ``σ`` (``gust_force_n`` for the three force axes, ``gust_torque_nm`` for the torque
axes)::

    g_c(t) = sqrt(2 / N) Σ_j sin(2π ν_cj t + φ_cj),   j = 1 .. N = 4,
    ν_cj = (0.5 + (j - 1 + u_cj) / N) / gust_period_s,   φ_cj = 2π u'_cj,   u, u' in (0, 1]

a sum of sinusoids of seeded phases and seeded frequencies between 0.5 and 1.5 times
``1 / gust_period_s``, one in each quarter of that band (so an axis's frequencies are
distinct): zero mean and unit variance over a long time (``N`` sinusoids of amplitude
``sqrt(2 / N)``), smooth, and a function of time alone. Two axes may happen to share a nearby
frequency and then correlate over windows shorter than their beat period. The constants
``u``, ``u'`` come from the counter-based generator of :mod:`plant.noise`
(``uniform(seed, 0, channel)``, channels from :data:`_CHANNEL0`, away from the noise's).

The wrench is evaluated at the start of each physics step ``i`` (``t = i dt``) and held over
that step (zero-order hold, like the actuators' command): it is a function of the physics step
index alone, so the pair, ``hytrack sim`` and the batch apply the same wrench bit for bit
whatever order they fly in. All values zero (the default): no wrench, and eq. (2) is integrated
by the very calls it was before (bit for bit).

Notes
-----
The tracker of the paper has no integral action: a constant force leaves a steady position
error along it, proportional to it while small (measured in hover on the 1.5 kg vehicle:
2.4 cm for 0.36 N, about a tenth of the ``|f| / (m kp)`` the double integrator of Appendix A
alone would keep, and 3 mm of height; ``tests/unit/test_disturbance.py``); a constant torque
likewise leaves a steady attitude error. The paper makes no claim about disturbances; this
model is for robustness studies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from base._jit import kernel
from base.errors import ConfigError
from base.validation import check_keys, require_range, vector3
from base.vec3 import Vec3
from plant.dynamics import State
from plant.integrate import propagate, rk4_step_wrench
from plant.noise import uniform
from plant.params import VehicleModel

DisturbanceVector = tuple[float, float, float, float, float, float, float, float, float, float]
"""``(fx, fy, fz [N, world], tx, ty, tz [N m, body], gust_force_n, gust_torque_nm,
gust_period_s, seed)``: what the kernels take (:meth:`DisturbanceParams.vector`)."""

NO_DISTURBANCE: DisturbanceVector = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0)
"""The vector of :class:`DisturbanceParams` off (no wrench)."""

N_SINES = 4
"""Sinusoids per axis of the gust."""
_CHANNEL0 = 1 << 20
"""First channel of the gust's constants in the generator (the noise uses channels < 32)."""
_AMPLITUDE = math.sqrt(2.0 / N_SINES)
MAX_FORCE_N = 1000.0
"""Largest constant force or gust deviation per axis [N]."""
MAX_TORQUE_NM = 100.0
"""Largest constant torque or gust deviation per axis [N m]."""
MAX_GUST_PERIOD_S = 3600.0


@kernel
def is_off(d: DisturbanceVector) -> bool:
    """True when ``d`` applies no wrench (constant parts and gust deviations all zero)."""
    return (
        d[0] == 0.0
        and d[1] == 0.0
        and d[2] == 0.0
        and d[3] == 0.0
        and d[4] == 0.0
        and d[5] == 0.0
        and d[6] == 0.0
        and d[7] == 0.0
    )


@kernel
def gust(seed: float, channel: int, t_s: float, period_s: float) -> float:
    """``g_c(t)`` of the module notes: the unit gust of axis ``channel`` (0..2 force x, y, z;
    3..5 torque x, y, z) at time ``t_s``."""
    total = 0.0
    for j in range(N_SINES):
        c = _CHANNEL0 + 2 * (N_SINES * channel + j)
        nu = (0.5 + (j + uniform(seed, 0, c)) / N_SINES) / period_s
        phase = 2.0 * math.pi * uniform(seed, 0, c + 1)
        total += math.sin(2.0 * math.pi * nu * t_s + phase)
    return _AMPLITUDE * total


@kernel
def wrench(step: int, dt_s: float, d: DisturbanceVector) -> tuple[Vec3, Vec3]:
    """``(f_w [N], τ_b [N m])`` held over physics step ``step`` (from ``t = step dt_s``)."""
    force = (d[0], d[1], d[2])
    torque = (d[3], d[4], d[5])
    sf, st, period, seed = d[6], d[7], d[8], d[9]
    t = step * dt_s
    if sf > 0.0:
        force = (
            force[0] + sf * gust(seed, 0, t, period),
            force[1] + sf * gust(seed, 1, t, period),
            force[2] + sf * gust(seed, 2, t, period),
        )
    if st > 0.0:
        torque = (
            torque[0] + st * gust(seed, 3, t, period),
            torque[1] + st * gust(seed, 4, t, period),
            torque[2] + st * gust(seed, 5, t, period),
        )
    return force, torque


@kernel
def propagate_disturbed(
    x: State,
    thrust_n: float,
    torque_b_nm: Vec3,
    model: VehicleModel,
    dt_s: float,
    n_steps: int,
    step0: int,
    d: DisturbanceVector,
) -> State:
    """:func:`plant.integrate.propagate` under the disturbance ``d``: physics steps
    ``step0 .. step0 + n_steps - 1``, each with its own wrench (:func:`wrench`) held over it.
    With ``d`` off it is ``propagate`` itself (bit for bit)."""
    if is_off(d):
        return propagate(x, thrust_n, torque_b_nm, model, dt_s, n_steps)
    for i in range(n_steps):
        f_w, tau_b = wrench(step0 + i, dt_s, d)
        x = rk4_step_wrench(x, thrust_n, torque_b_nm, f_w, tau_b, model, dt_s)
    return x


def disturbance_message(t_s: float, step: int, dt_s: float, d: DisturbanceVector) -> dict[str, Any]:
    """The ``/sitl/disturbance`` message at ``t_s``: the wrench of physics step ``step`` (the
    one that begins at ``t_s``)."""
    f_w, tau_b = wrench(step, dt_s, d)
    return {"t_s": t_s, "force_w_n": list(f_w), "torque_b_nm": list(tau_b)}


@dataclass(frozen=True, slots=True)
class DisturbanceParams:
    """``[disturbance]``: the external wrench on the vehicle (module notes); all zero: off."""

    force_w_n: Vec3 = (0.0, 0.0, 0.0)
    """Constant force, world frame (z up), N."""
    torque_b_nm: Vec3 = (0.0, 0.0, 0.0)
    """Constant torque, body axes, N m."""
    gust_force_n: float = 0.0
    """Standard deviation of the gust on each world force axis, N."""
    gust_torque_nm: float = 0.0
    """Standard deviation of the gust on each body torque axis, N m."""
    gust_period_s: float = 2.0
    """Characteristic period of the gust (its frequencies are 0.5..1.5 times 1/period), s."""
    seed: int = 1

    def __post_init__(self) -> None:
        for key, unit, high in (
            ("force_w_n", "N", MAX_FORCE_N),
            ("torque_b_nm", "N m", MAX_TORQUE_NM),
        ):
            parameter = f"disturbance.{key}"
            value = vector3(getattr(self, key), parameter, unit=unit)
            for x in value:
                require_range(x, parameter, -high, high, low_open=False, high_open=False,
                              unit=unit)  # fmt: skip
            object.__setattr__(self, key, value)
        for key, unit, high in (
            ("gust_force_n", "N", MAX_FORCE_N),
            ("gust_torque_nm", "N m", MAX_TORQUE_NM),
        ):
            value = require_range(getattr(self, key), f"disturbance.{key}", 0.0, high,
                                  low_open=False, high_open=False, unit=unit)  # fmt: skip
            object.__setattr__(self, key, value)
        period = require_range(self.gust_period_s, "disturbance.gust_period_s", 0.0,
                               MAX_GUST_PERIOD_S, high_open=False, unit="s")  # fmt: skip
        object.__setattr__(self, "gust_period_s", period)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ConfigError("disturbance.seed", f"must be an integer, got {self.seed!r}")
        if not 0 <= self.seed < 2**53:
            raise ConfigError("disturbance.seed", f"must be in [0, 2^53), got {self.seed}")

    @property
    def is_off(self) -> bool:
        return not any(self.vector()[:8])

    def vector(self) -> DisturbanceVector:
        """What :func:`wrench` and :func:`propagate_disturbed` take."""
        f, tau = self.force_w_n, self.torque_b_nm
        return (*f, *tau, self.gust_force_n, self.gust_torque_nm, self.gust_period_s,
                float(self.seed))  # fmt: skip

    @classmethod
    def from_dict(cls, table: dict[str, Any]) -> DisturbanceParams:
        check_keys(table, [f for f in cls.__dataclass_fields__], "disturbance")
        return cls(**table)

    def to_dict(self) -> dict[str, Any]:
        return {
            f: list(v) if isinstance(v := getattr(self, f), tuple) else v
            for f in self.__dataclass_fields__
        }


_SHORT_NAMES = {
    "force": "force_w_n",
    "torque": "torque_b_nm",
    "gust_force": "gust_force_n",
    "gust_torque": "gust_torque_nm",
    "period": "gust_period_s",
    "seed": "seed",
}
_VECTORS = {"force_w_n", "torque_b_nm"}


def parse_disturbance(spec: str) -> dict[str, Any]:
    """``--disturbance force=0,0.5,0,gust_force=0.3,period=2,seed=3``: the ``[disturbance]``
    keys given (short names ``force``, ``torque``, ``gust_force``, ``gust_torque``, ``period``,
    ``seed``, or the TOML names).

    Items are separated by commas; an item without ``=`` continues the vector of the key
    before it, so ``force`` and ``torque`` take their three numbers comma separated.
    """
    names = {**_SHORT_NAMES, **{v: v for v in _SHORT_NAMES.values()}}
    given: dict[str, list[str]] = {}
    key: str | None = None
    for part in spec.split(","):
        name, sep, value = part.partition("=")
        if sep:
            key = names.get(name.strip())
            if key is None:
                raise ConfigError(
                    "--disturbance",
                    f"unknown key {name.strip()!r}; expected KEY=VALUE with KEY in"
                    f" {', '.join(_SHORT_NAMES)}",
                )
            if key in given:
                raise ConfigError("--disturbance", f"{name.strip()} given twice")
            given[key] = [value]
        elif key is None:
            raise ConfigError("--disturbance", f"expected KEY=VALUE, got {part!r}")
        else:
            given[key].append(part)
    table: dict[str, Any] = {}
    for key, values in given.items():
        want = 3 if key in _VECTORS else 1
        if len(values) != want:
            raise ConfigError(
                "--disturbance",
                f"{key} takes {want} number(s), got {len(values)}: {','.join(values)!r}",
            )
        try:
            numbers = [int(v) if key == "seed" else float(v) for v in values]
        except ValueError:
            raise ConfigError(
                "--disturbance", f"{key} must be a number, got {','.join(values)!r}"
            ) from None
        table[key] = numbers if key in _VECTORS else numbers[0]
    return table
