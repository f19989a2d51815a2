"""The configuration of a run: scenario defaults, TOML file, command-line overrides.

A TOML file may hold these tables (every key optional; the scenario fills the rest)::

    scenario = "paper"           # a name from runtime.scenarios

    [tracker]                    # tracking.params (gains, delta, jump_rule, rate_hz)
    [vehicle]                    # plant.params (mass_kg, inertia_kg_m2, physics_rate_hz,
                                 #   limits)
    [reference]                  # tracking.reference: kind = "paper_ellipse", ...
    [initial]                    # the initial state, paper frame (world z up, body thrust +z)
    p = [2.0, 0.0, 1.0]          #   position [m]; or p_offset = [...] from pd(0)
    v = [0.0, 0.0, 0.0]          #   velocity [m/s]
    q = [1.0, 0.0, 0.0, 0.0]     #   attitude q_wb [eta, eps1, eps2, eps3], unit; or "q0", "-q0"
    omega = [0.0, 0.0, 0.0]      #   body rate [rad/s]
    h = 1                        #   the tracker's logic variable, -1 or 1
    [sim]
    duration_s = 20.0
    [failsafe]                   # runtime.failsafe: hold_s, failsafe_s, give_up_s,
                                 #   min_thrust_accel_m_s2 (wall seconds; m/s^2)
    [noise]                      # plant.noise: position_m, velocity_m_s, attitude_rad,
                                 #   rate_rad_s (standard deviations, 0: off), seed
    [disturbance]                # plant.disturbance: force_w_n [N, world], torque_b_nm
                                 #   [N m, body] (constant), gust_force_n, gust_torque_nm
                                 #   (standard deviations), gust_period_s, seed (all 0: off)

``"q0"`` and ``"-q0"`` name the reference attitude ``q0(0)`` the tracker sets at its first step
and its negation (Section V uses ``q(0) = -q0(0)``). Every value is checked when the file is
loaded; an error names the parameter and the allowed range.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from base import quat
from base.errors import ConfigError
from base.loop import ReferenceSample, VehicleState
from base.quat import Quat
from base.validation import check_keys, require_range
from base.vec3 import Mat3, Vec3, add
from link.bounds import MAX_POSITION_M, MAX_RATE_RAD_S, MAX_SPEED_M_S
from plant.disturbance import DisturbanceParams
from plant.noise import NoiseParams
from plant.params import VehicleParams
from runtime import tomlwrite
from runtime.failsafe import FailsafeParams
from runtime.scenarios import SCENARIOS
from tracking.core import initial_reference_attitude
from tracking.params import UNLIMITED, Envelope, TrackerParams
from tracking.reference import Reference, reference_from_dict

TOP_LEVEL = {
    "scenario", "tracker", "vehicle", "reference", "initial", "sim", "failsafe", "noise",
    "disturbance",
}  # fmt: skip
INITIAL_KEYS = {"p", "p_offset", "v", "q", "omega", "h"}
SIM_KEYS = {"duration_s"}
MAX_DURATION_S = 1.0e6


@dataclass(frozen=True)
class InitialCondition:
    """The initial vehicle state (paper frame) and ``h(0)``."""

    p_w: Vec3
    v_w: Vec3
    q_wb: Quat
    omega_b: Vec3
    h: int

    def state(self) -> VehicleState:
        return VehicleState(self.p_w, self.v_w, self.q_wb, self.omega_b)


@dataclass(frozen=True)
class RunConfig:
    """A validated run: everything a simulation needs, nothing it must guess."""

    scenario: str
    tracker: TrackerParams
    vehicle: VehicleParams
    reference: Reference
    initial: InitialCondition
    duration_s: float
    failsafe: FailsafeParams = field(default_factory=FailsafeParams)
    """Link-loss and Assumption 2 failsafes of the pair (``[failsafe]``)."""
    noise: NoiseParams = field(default_factory=NoiseParams)
    """What the vehicle's measurement adds to the state it sends (``[noise]``; off)."""
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
    """The external wrench on the vehicle (``[disturbance]``; off)."""

    @property
    def substeps(self) -> int:
        """Physics steps per controller step."""
        return round(self.vehicle.physics_rate_hz / self.tracker.rate_hz)

    @property
    def control_dt_s(self) -> float:
        return 1.0 / self.tracker.rate_hz

    @property
    def control_period_us(self) -> int:
        """Controller period in whole microseconds (MAVLink ``time_usec``)."""
        return round(1e6 / self.tracker.rate_hz)

    @property
    def n_steps(self) -> int:
        """Controller steps after t = 0 (the run has ``n_steps + 1`` samples)."""
        return round(self.duration_s * self.tracker.rate_hz)

    def to_dict(self) -> dict[str, Any]:
        """The resolved configuration, as TOML tables (what the run actually used)."""
        v = self.vehicle
        return {
            "scenario": self.scenario,
            "tracker": self.tracker.to_dict(),
            "vehicle": {
                "mass_kg": v.mass_kg,
                "inertia_kg_m2": [list(r) for r in v.inertia_kg_m2],
                "gravity_m_s2": v.gravity_m_s2,
                "physics_rate_hz": v.physics_rate_hz,
                "max_thrust_n": v.max_thrust_n,
                "max_torque_nm": None if v.max_torque_nm is None else list(v.max_torque_nm),
                "actuators": v.actuators,
                **(
                    {
                        "arm_length_m": v.arm_length_m,
                        "rotor_max_thrust_n": v.rotor_max_thrust_n,
                        "rotor_yaw_coeff_m": v.rotor_yaw_coeff_m,
                        "motor_time_constant_s": v.motor_time_constant_s,
                    }
                    if v.actuators == "quadx"
                    else {}
                ),
            },
            "reference": {"kind": self.reference.name, **_fields(self.reference)},
            "initial": {
                "p": list(self.initial.p_w),
                "v": list(self.initial.v_w),
                "q": list(self.initial.q_wb),
                "omega": list(self.initial.omega_b),
                "h": self.initial.h,
            },
            "sim": {"duration_s": self.duration_s},
            "failsafe": self.failsafe.to_dict(),
            **({} if self.noise.is_off else {"noise": self.noise.to_dict()}),
            **({} if self.disturbance.is_off else {"disturbance": self.disturbance.to_dict()}),
        }

    def to_toml(self) -> str:
        return tomlwrite.dumps(self.to_dict())


def _fields(ref: Reference) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(ref).items()}  # type: ignore[call-overload]


INITIAL_LIMITS = {
    "initial.p": MAX_POSITION_M,
    "initial.p_offset": MAX_POSITION_M,
    "initial.v": MAX_SPEED_M_S,
    "initial.omega": MAX_RATE_RAD_S,
}
"""Largest component of an initial position [m], velocity [m/s] and rate [rad/s]: what the
wire carries (:mod:`link.bounds`). A state beyond them is refused by the controller."""


def _vec(value: Any, parameter: str, n: int = 3) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise ConfigError(parameter, f"must be a list of {n} numbers")
    out = []
    limit = INITIAL_LIMITS.get(parameter, math.inf)
    for x in value:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise ConfigError(parameter, f"must be a list of {n} finite numbers, got {value!r}")
        if abs(x) > limit:
            raise ConfigError(
                parameter, f"components must be in [-{limit:g}, {limit:g}], got {value!r}"
            )
        out.append(float(x))
    return tuple(out)


def _initial(
    table: Mapping[str, Any], reference: Reference, tracker: TrackerParams
) -> InitialCondition:
    check_keys(table, INITIAL_KEYS, "initial")
    pd0 = reference.at(0.0)
    if "p" in table and "p_offset" in table:
        raise ConfigError("initial.p", "give either p or p_offset, not both")
    if "p" in table:
        p = _vec(table["p"], "initial.p")
    else:
        p = add(pd0[0], _vec(table.get("p_offset", (0.0, 0.0, 0.0)), "initial.p_offset"))
    v = _vec(table.get("v", (0.0, 0.0, 0.0)), "initial.v")
    omega = _vec(table.get("omega", (0.0, 0.0, 0.0)), "initial.omega")
    h = table.get("h", 1)
    if h not in (-1, 1) or isinstance(h, bool):
        raise ConfigError("initial.h", f"must be -1 or 1, got {h!r}")
    q_spec = table.get("q", (1.0, 0.0, 0.0, 0.0))
    if isinstance(q_spec, str):
        if q_spec not in ("q0", "-q0"):
            raise ConfigError("initial.q", f'must be 4 numbers, "q0" or "-q0", got {q_spec!r}')
        probe = VehicleState(p, v, quat.IDENTITY, omega)  # type: ignore[arg-type]
        q0 = initial_reference_attitude(probe, ReferenceSample(*pd0), tracker)
        q = quat.negate(q0) if q_spec == "-q0" else q0
    else:
        q = _vec(q_spec, "initial.q", 4)
        n = quat.norm(q)  # type: ignore[arg-type]
        if abs(n - 1.0) > 1e-6:
            raise ConfigError(
                "initial.q", f"must be a unit quaternion (|q| within 1e-6 of 1), |q| = {n:.9g}"
            )
        q = quat.normalize(q)  # type: ignore[arg-type]
    return InitialCondition(p, v, q, omega, int(h))  # type: ignore[arg-type]


def has_limits(vehicle: VehicleParams) -> bool:
    """A vehicle whose torque is limited (a quad-X's rotors, or ``[vehicle] max_torque_nm``):
    it flies ``tracker.tuning = "envelope"`` unless a tuning is named (the paper's asks for
    tens of N m at the Section V start and falls)."""
    return vehicle.actuators == "quadx" or vehicle.max_torque_nm is not None


@dataclass(frozen=True)
class ModelError:
    """The tracker's model as factors of the vehicle's own values (``--model-error``)."""

    mass: float = 1.0
    """Model mass / vehicle mass."""
    inertia: Vec3 = (1.0, 1.0, 1.0)
    """Model inertia / vehicle inertia, per body axis."""

    def __post_init__(self) -> None:
        require_range(self.mass, "--model-error mass", 0.0, 10.0, high_open=False)
        for f in self.inertia:
            require_range(f, "--model-error inertia", 0.0, 10.0, high_open=False)

    def inertia_of(self, J: Mat3) -> list[list[float]]:
        """``S^1/2 J S^1/2``, ``S = diag(inertia)``: each axis's moments scaled, the matrix
        kept symmetric."""
        r = [math.sqrt(f) for f in self.inertia]
        return [[J[i][j] * r[i] * r[j] for j in range(3)] for i in range(3)]

    @property
    def is_exact(self) -> bool:
        return self.mass == 1.0 and self.inertia == (1.0, 1.0, 1.0)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ModelError:
        """From ``{"mass": F, "inertia": [FX, FY, FZ]}`` (either key optional)."""
        inertia = d.get("inertia", (1.0, 1.0, 1.0))
        return cls(float(d.get("mass", 1.0)), tuple(float(x) for x in inertia))  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        return {"mass": self.mass, "inertia": list(self.inertia)}


def parse_model_error(spec: str) -> dict[str, Any]:
    """``--model-error mass=1.25,inertia=0.8`` or ``inertia=0.8,1.2,1``: the factors given
    (:class:`ModelError`'s fields, as :meth:`ModelError.to_dict` writes them), checked."""
    given: dict[str, list[str]] = {}
    key: str | None = None
    for part in spec.split(","):
        name, sep, value = part.partition("=")
        if sep:
            key = name.strip()
            if key not in ("mass", "inertia"):
                raise ConfigError(
                    "--model-error", f"unknown key {key!r}; expected mass=F and/or inertia=F"
                )
            if key in given:
                raise ConfigError("--model-error", f"{key} given twice")
            given[key] = [value]
        elif key == "inertia":
            given[key].append(part)
        else:
            raise ConfigError("--model-error", f"expected KEY=VALUE, got {part!r} in {spec!r}")
    try:
        numbers = {k: [float(v) for v in values] for k, values in given.items()}
    except ValueError:
        raise ConfigError("--model-error", f"factors must be numbers, got {spec!r}") from None
    out: dict[str, Any] = {}
    if "mass" in numbers:
        if len(numbers["mass"]) != 1:
            raise ConfigError("--model-error", "mass takes one factor")
        out["mass"] = numbers["mass"][0]
    if "inertia" in numbers:
        f = numbers["inertia"]
        if len(f) not in (1, 3):
            raise ConfigError("--model-error", f"inertia takes 1 or 3 factors, got {len(f)}")
        out["inertia"] = f * 3 if len(f) == 1 else f
    ModelError.from_dict(out)  # refuse a bad factor here, naming the option
    return out


def _envelope(vehicle: VehicleParams) -> Envelope:
    """The vehicle's actuators as the tracker's estimator models them: its mixer or limits."""
    if vehicle.actuators == "quadx":
        q = vehicle.quadx
        return Envelope(True, math.inf, UNLIMITED.max_torque_nm,
                        (q.arm_m, q.max_rotor_thrust_n, q.yaw_coeff_m))  # fmt: skip
    thrust = math.inf if vehicle.max_thrust_n is None else vehicle.max_thrust_n
    torque = UNLIMITED.max_torque_nm if vehicle.max_torque_nm is None else vehicle.max_torque_nm
    return Envelope(False, thrust, torque, (0.0, 0.0, 0.0))


def _table(config: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = config.get(key, {})
    if not isinstance(value, Mapping):
        raise ConfigError(key, "must be a table")
    return value


def _state_filter(tracker_table: Mapping[str, Any], noise: NoiseParams) -> dict[str, Any]:
    """``tracker.state_filter`` with the noise it expects. Named ``"kalman"``: the standard
    deviations the table leaves out are ``[noise]``'s. Not named: the Kalman filter with the
    measurement noise of ``[noise]`` when the vehicle measures with noise (and the tracker has
    its estimator), the state as measured otherwise; the envelope tuning flies without it (its
    weak coupling, ``V0`` in ``V1``, is not the path that turns velocity noise into torque,
    and the filter's lag cost it more position than it saved torque: docs/noise.md)."""
    if "state_filter" not in tracker_table:
        quiet = tracker_table.get("tuning") == "envelope"
        if noise.is_off or quiet or tracker_table.get("estimator", "observer") == "none":
            return {"state_filter": "none"}
    return {
        "state_filter": "kalman",
        "filter_position_m": tracker_table.get("filter_position_m", noise.position_m),
        "filter_velocity_m_s": tracker_table.get("filter_velocity_m_s", noise.velocity_m_s),
        "filter_attitude_rad": tracker_table.get("filter_attitude_rad", noise.attitude_rad),
        "filter_rate_rad_s": tracker_table.get("filter_rate_rad_s", noise.rate_rad_s),
    }


def build(
    config: Mapping[str, Any],
    *,
    scenario: str | None = None,
    duration_s: float | None = None,
    rate_hz: float | None = None,
    physics_rate_hz: float | None = None,
    compensation: str | None = None,
    vehicle_preset: str | None = None,
    tuning: str | None = None,
    controller: str | None = None,
    noise: Mapping[str, Any] | None = None,
    disturbance: Mapping[str, Any] | None = None,
    estimator: str | None = None,
    state_filter: str | None = None,
    model_error: ModelError | Mapping[str, Any] | None = None,
) -> RunConfig:
    """Validate a configuration mapping (parsed TOML) with command-line overrides.

    ``model_error`` sets the tracker's model as factors of the vehicle's mass and inertia
    (``--model-error``): it replaces ``tracker.model_mass_kg`` and ``model_inertia_kg_m2``."""
    check_keys(config, TOP_LEVEL, "config")
    name = scenario if scenario is not None else config.get("scenario", "paper")
    if name not in SCENARIOS:
        raise ConfigError("scenario", f"must be one of {', '.join(SCENARIOS)}, got {name!r}")
    sc = SCENARIOS[name]

    vehicle_table = dict(_table(config, "vehicle"))
    if vehicle_preset is not None:
        vehicle_table["preset"] = vehicle_preset
    if physics_rate_hz is not None:
        vehicle_table["physics_rate_hz"] = physics_rate_hz
    vehicle = VehicleParams.from_dict(vehicle_table)

    tracker_table = dict(_table(config, "tracker"))
    if rate_hz is not None:
        tracker_table["rate_hz"] = rate_hz
    if compensation is not None:
        tracker_table["compensation"] = compensation
    if tuning is not None:
        tracker_table["tuning"] = tuning
    if controller is not None:
        tracker_table["kind"] = controller
    if estimator is not None:
        tracker_table["estimator"] = estimator
    if state_filter is not None:
        tracker_table["state_filter"] = state_filter
    if "tuning" not in tracker_table and has_limits(vehicle):
        tracker_table["tuning"] = "envelope"  # the paper's tuning falls on such a vehicle
    noise_params = NoiseParams.from_dict({**_table(config, "noise"), **(noise or {})})
    if tracker_table.get("state_filter", "kalman") == "kalman":
        tracker_table.update(_state_filter(tracker_table, noise_params))
    if isinstance(model_error, Mapping):
        model_error = ModelError.from_dict(model_error)
    if model_error is not None:
        tracker_table["model_mass_kg"] = model_error.mass * vehicle.mass_kg
        tracker_table["model_inertia_kg_m2"] = model_error.inertia_of(vehicle.inertia_kg_m2)
    tracker = TrackerParams.from_dict(
        tracker_table,
        mass_kg=vehicle.mass_kg,
        inertia_kg_m2=vehicle.inertia_kg_m2,
        gravity_m_s2=vehicle.gravity_m_s2,
        motor_time_constant_s=(
            vehicle.motor_time_constant_s if vehicle.actuators == "quadx" else 0.0
        ),
        actuator_envelope=_envelope(vehicle),
    )

    ref_table = dict(_table(config, "reference"))
    if "kind" not in ref_table or ref_table["kind"] == sc.reference["kind"]:
        ref_table = {**sc.reference, **ref_table}
    reference = reference_from_dict(ref_table)
    tracker.check_reference(reference.max_abs_accel_z_m_s2())

    ratio = vehicle.physics_rate_hz / tracker.rate_hz
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
        raise ConfigError(
            "vehicle.physics_rate_hz",
            f"must be a whole multiple (>= 1) of tracker.rate_hz = {tracker.rate_hz:g} Hz,"
            f" got {vehicle.physics_rate_hz:g} Hz",
        )

    period_us = 1e6 / tracker.rate_hz
    if abs(period_us - round(period_us)) > 1e-6:
        raise ConfigError(
            "tracker.rate_hz",
            f"must give a whole number of microseconds per period (MAVLink time_usec):"
            f" 1e6 / {tracker.rate_hz:g} = {period_us:.6g} us",
        )

    initial_table = dict(_table(config, "initial"))
    defaults = dict(sc.initial)
    if "p" in initial_table:
        defaults.pop("p_offset", None)
    if "p_offset" in initial_table:
        defaults.pop("p", None)
    initial = _initial({**defaults, **initial_table}, reference, tracker)

    sim = _table(config, "sim")
    check_keys(sim, SIM_KEYS, "sim")
    duration = duration_s if duration_s is not None else sim.get("duration_s", 20.0)
    if isinstance(duration, bool) or not isinstance(duration, int | float):
        raise ConfigError("sim.duration_s", "must be a number of seconds")
    require_range(float(duration), "sim.duration_s", 0.0, MAX_DURATION_S)

    failsafe = FailsafeParams.from_dict(_table(config, "failsafe"))
    failsafe.check_margin(tracker.thrust_accel_floor(reference.max_abs_accel_z_m_s2()))
    disturbance_params = DisturbanceParams.from_dict(
        {**_table(config, "disturbance"), **(disturbance or {})}
    )
    return RunConfig(
        name, tracker, vehicle, reference, initial, float(duration), failsafe, noise_params,
        disturbance_params,
    )  # fmt: skip


def read(path: Path | str | None) -> dict[str, Any]:
    """The tables of a TOML configuration file (none for ``None``); a missing or malformed
    file is refused as ``--config``."""
    if path is None:
        return {}
    p = Path(path)
    try:
        with p.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError("--config", f"file not found: {p}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("--config", f"{p} is not valid TOML: {exc}") from None


def load(
    path: Path | str | None,
    **overrides: Any,
) -> RunConfig:
    """Read a TOML file (or nothing) and :func:`build` the run configuration."""
    return build(read(path), **overrides)
