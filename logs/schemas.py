"""The telemetry contract: every MCAP topic hytrack writes, with its JSON Schema.

Why one file of over 600 lines: it is the table of the log format, every topic with its JSON
Schema and its CDR layout side by side, so that a change to a topic is one change in one place.

This module is the single source of the log format; ``docs/telemetry.md`` explains it and
``logs.writer`` registers exactly the channels listed in :data:`TOPICS`.

Conventions
-----------
* Messages are JSON (MCAP message encoding ``json``), schemas JSON Schema (schema encoding
  ``jsonschema``), one schema per topic.
* MCAP ``log_time`` is the simulated time in nanoseconds since the start of the run;
  ``publish_time = log_time`` (PlotJuggler plots by publish time). Each hytrack message also
  carries ``t_s``, the same simulated time in seconds.
* World frame ``w``: the paper's inertial frame, fixed as ENU (x east, y north, z up; gravity
  ``-g e3``). Body frame ``b``: FLU (x forward, y left, z up); thrust acts along body ``+z``.
* Quaternions in hytrack messages are scalar first ``[eta, eps1, eps2, eps3]``; ``q_wb`` maps
  body vectors to world vectors, ``v_w = R(q_wb) v_b``. The Foxglove pose topics use
  Foxglove's order ``{x, y, z, w}``; :func:`pose_in_frame` converts without changing the sign.
* SI units; every field name ends with its unit (``_m``, ``_m_s``, ``_rad_s``, ``_n``, ...)
  except dimensionless ones (``h``, ``V0``, ``q1``, ...).

The Foxglove schemas (``foxglove.PoseInFrame``, ``foxglove.Log``) follow the JSON Schemas
published in Foxglove's schema repository (``schemas/jsonschema/*.json``), without the
optional ``message_id``/``lineage`` fields of recent SDK versions.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

from logs.cdr import CdrLayout, is_numeric_schema, layout_from_schema

JsonSchema = dict[str, Any]

# ---------------------------------------------------------------------------------------------
# Topic names
# ---------------------------------------------------------------------------------------------
VEHICLE_STATE = "/vehicle/state"
REFERENCE = "/reference"
COMMAND = "/command"
TRACKER = "/tracker"
JUMP_EVENT = "/events/jump"
VEHICLE_POSE = "/vehicle/pose"
REFERENCE_POSE = "/reference/pose"
LOG = "/log"
GROUND_TRUTH = "/sitl/ground_truth"
VEHICLE_TIMING = "/sitl/timing"
CONTROLLER_TIMING = "/ctl/timing"
LINK_EVENT = "/link"
TRANSFORM = "/tf"
ROTORS = "/sitl/rotors"
DISTURBANCE = "/sitl/disturbance"
BODY_FRAME_ID = "base_link"

#: Name of the single MCAP metadata record of a run.
RUN_METADATA_NAME = "hytrack.run"
#: Metadata record the writer adds when it finishes a file: ``summary_json``, the review
#: summary computed from every message written (``logs.runstats``).
SUMMARY_METADATA_NAME = "hytrack.summary"
#: Keys the writer expects in the ``hytrack.run`` metadata record (all values are strings).
RUN_METADATA_KEYS = ("config_json", "hytrack", "python", "numpy", "numba", "mcap", "command")
#: Name and media type of the single attachment: the resolved config as TOML text.
CONFIG_ATTACHMENT_NAME = "config.toml"
CONFIG_ATTACHMENT_MEDIA_TYPE = "application/toml"
#: ``frame_id`` of the Foxglove pose topics.
WORLD_FRAME_ID = "world"

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"
CDR_MESSAGE_ENCODING = "cdr"
CDR_SCHEMA_ENCODING = "ros2msg"


# ---------------------------------------------------------------------------------------------
# Schema building blocks
# ---------------------------------------------------------------------------------------------
def _number(description: str) -> JsonSchema:
    return {"type": "number", "description": description}


def _integer(description: str, **extra: Any) -> JsonSchema:
    return {"type": "integer", "description": description, **extra}


def _boolean(description: str) -> JsonSchema:
    return {"type": "boolean", "description": description}


def _string(description: str) -> JsonSchema:
    return {"type": "string", "description": description}


def _array(n: int, description: str) -> JsonSchema:
    return {
        "type": "array",
        "items": {"type": "number"},
        "minItems": n,
        "maxItems": n,
        "description": description,
    }


def _vec3(description: str) -> JsonSchema:
    return _array(3, description)


def _quat(description: str) -> JsonSchema:
    return _array(4, description + " Unit quaternion, scalar first [eta, eps1, eps2, eps3].")


_T_S = _number("Simulated time since the start of the run [s]; equals MCAP log_time / 1e9.")


def _hytrack_schema(name: str, description: str, properties: dict[str, JsonSchema]) -> JsonSchema:
    """A closed object schema: every property required, no others allowed."""
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": name,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": list(properties),
        "additionalProperties": False,
    }


VEHICLE_STATE_SCHEMA = _hytrack_schema(
    "hytrack.VehicleState",
    "Vehicle state as measured by the controller at one controller step (the paper's x).",
    {
        "t_s": _T_S,
        "p_w_m": _vec3("Position p of the body origin in the world frame (ENU) [m]."),
        "v_w_m_s": _vec3("Velocity v = p' in the world frame (ENU) [m/s]."),
        "q_wb": _quat("Attitude q: maps body (FLU) vectors to world (ENU) vectors."),
        "omega_b_rad_s": _vec3("Angular velocity omega of the body, in the body frame [rad/s]."),
    },
)

REFERENCE_SCHEMA = _hytrack_schema(
    "hytrack.Reference",
    "Reference trajectory pd and its first four time derivatives at one controller step.",
    {
        "t_s": _T_S,
        "p_w_m": _vec3("Reference position pd in the world frame (ENU) [m]."),
        "v_w_m_s": _vec3("Reference velocity pd' in the world frame [m/s]."),
        "a_w_m_s2": _vec3("Reference acceleration pd'' in the world frame [m/s^2]."),
        "jerk_w_m_s3": _vec3("Reference jerk pd''' in the world frame [m/s^3]."),
        "snap_w_m_s4": _vec3("Reference snap pd'''' in the world frame [m/s^4]."),
    },
)

COMMAND_SCHEMA = _hytrack_schema(
    "hytrack.Command",
    "Actuator command of one controller step: as computed by the tracker and as applied "
    "after the actuator limits.",
    {
        "t_s": _T_S,
        "thrust_n": _number("Thrust T commanded by the tracker (T = T0), along body +z [N]."),
        "torque_b_nm": _vec3("Torque M commanded by the tracker, in the body frame [N m]."),
        "thrust_applied_n": _number("Thrust after actuator limits [N]."),
        "torque_applied_b_nm": _vec3("Torque after actuator limits, in the body frame [N m]."),
        "saturated": _boolean("True if any actuator limit changed the command at this step."),
    },
)

TRACKER_SCHEMA = _hytrack_schema(
    "hytrack.TrackerDiagnostics",
    "Internal quantities of the hybrid tracker at one controller step (equation numbers of "
    "Casau et al.).",
    {
        "t_s": _T_S,
        "h": _integer(
            "Logic variable h of the hybrid law, +1 or -1 (after this step).", enum=[-1, 1]
        ),
        "jump": _boolean("True if h jumped at this step (eq. 13)."),
        "V0": _number("Lyapunov function of the translational errors, eq. (16) [-]."),
        "V1": _number("V1 = V0 + 2k(1 - h eta1), eq. (10a) [-]."),
        "V2": _number("V2 = V1 + 1/2 |omega1|^2 [-]."),
        "jump_gap": _number(
            "V2(h) - min over h' of V2(h'): the quantity compared with delta, eq. (13) [-]."
        ),
        "p0_w_m": _vec3("Position error p0 = p - pd in the world frame [m]."),
        "v0_w_m_s": _vec3("Velocity error v0 = v - pd' in the world frame [m/s]."),
        "position_error_m": _number("|p - pd| (the paper's Fig. 2) [m]."),
        "q0_wb": _quat("Reference attitude q0 (a controller state): body-reference to world."),
        "q1": _quat("Attitude error q1 = q ⊗ q0^-1 = [eta1, eps1]."),
        "omega0_b_rad_s": _vec3(
            "Reference angular velocity omega0 = S(e3) R0^T d/dt(R0 e3), in the reference "
            "body frame; its third component is zero [rad/s]."
        ),
        "omega0_dot_b_rad_s2": _vec3("Time derivative of omega0 [rad/s^2]."),
        "omega1_star_rad_s": _vec3("Virtual control omega1*, eq. (9), world axes [rad/s]."),
        "omega1_rad_s": _vec3("omega1 = omega1* + R0 (omega - omega0), eq. (8), world [rad/s]."),
        "omega_error_rad_s": _number("|omega - omega0| (the paper's Fig. 1) [rad/s]."),
        "T0_n": _number("Thrust reference T0 = m |F|, eq. (6) [N]."),
        "thrust_dir_w": _vec3("Desired thrust direction r3 = F / |F| in the world frame [-]."),
        "horizon_s": _number(
            "Sampled-data compensation: from the state's time to where the command was "
            "evaluated, latency + part of the hold interval; 0 for the plain law [s]."
        ),
        "latency_s": _number(
            "The latency the prediction covered: the state's age when its command starts to "
            "act (0 in lockstep; estimated in real time) [s]."
        ),
        "compensation_level": _integer(
            "0: the law at the middle of the hold interval; n: at 1/2^n of the half period "
            "(the prediction was not trusted further); -1: at the start of the hold "
            "(no prediction trusted); -2: compensation off."
        ),
        "correction_rad_s": _number(
            "Last correction of the predicted body rate by the fixed-point iteration [rad/s]."
        ),
        "accel_estimate_w_m_s2": _vec3(
            "Estimate a_hat of the translational acceleration the tracker's model misses, in "
            "the world frame, that the law used (F = u0 + g e3 + pd'' - a_hat; zero without "
            "an estimator) [m/s^2]."
        ),
        "alpha_estimate_b_rad_s2": _vec3(
            "Estimate alpha_hat of the angular acceleration the model misses, body axes (the "
            "torque less J alpha_hat) [rad/s^2]."
        ),
        "mass_estimate_kg": _number(
            "The mass the law used: the estimator's, or the tracker's model without one [kg]."
        ),
        "inertia_factor_b": _vec3(
            "Each body axis's inertia the law used, as a factor of the tracker's model's [-]."
        ),
    },
)

JUMP_EVENT_SCHEMA = _hytrack_schema(
    "hytrack.JumpEvent",
    "One jump of the logic variable h (eq. 13d); also flagged by /tracker.jump.",
    {
        "t_s": _T_S,
        "h_before": _integer("h before the jump, +1 or -1.", enum=[-1, 1]),
        "h_after": _integer("h after the jump, +1 or -1.", enum=[-1, 1]),
        "V2_before": _number("V2 evaluated with h_before at the jump [-]."),
        "V2_after": _number("V2 evaluated with h_after at the jump [-]."),
        "eta1": _number("Scalar part of the attitude error q1 at the jump [-]."),
        "rule": _string("Which jump rule fired (the tracker's name for it)."),
    },
)

VEHICLE_TIMING_SCHEMA = _hytrack_schema(
    "hytrack.VehicleTiming",
    "Real-time mode, vehicle side: one command applied (the pair's latency).",
    {
        "t_s": _T_S,
        "latency_s": _number(
            "Wall time from sending the state at t_s to applying the command answering it [s]."
        ),
        "wall_time_s": _number("Wall clock when the command was applied [s since the Unix epoch]."),
    },
)

ROTORS_SCHEMA = _hytrack_schema(
    "hytrack.Rotors",
    "Quad-X vehicles: the rotors over one control period and what the mixer gave up "
    "(plant.rotors: yaw first, then collective thrust, then roll/pitch magnitude).",
    {
        "t_s": _T_S,
        "command_n": _array(4, "Thrust each rotor was set to by the mixer, rotors 1..4 [N]."),
        "thrust_n": _array(
            4, "Thrust of each rotor at the period's end, after its motor's lag [N]."
        ),
        "saturated_rotors": _integer(
            "Bits 0..3: rotor 1..4 was asked for more than it makes or for less than 0."
        ),
        "yaw_reduced": _boolean("The mixer gave up part of the yaw torque."),
        "thrust_moved": _boolean("The collective thrust gave way to roll/pitch."),
        "roll_pitch_reduced": _boolean("Roll/pitch was scaled down, its direction kept."),
    },
)

DISTURBANCE_SCHEMA = _hytrack_schema(
    "hytrack.Disturbance",
    "The external wrench on the vehicle ([disturbance], plant.disturbance) held over the "
    "physics step that begins at t_s.",
    {
        "t_s": _T_S,
        "force_w_n": _vec3("Force on the body, world frame (ENU, z up) [N]."),
        "torque_b_nm": _vec3("Torque on the body, body frame (FLU) [N m]."),
    },
)

CONTROLLER_TIMING_SCHEMA = _hytrack_schema(
    "hytrack.ControllerTiming",
    "Real-time mode, controller side: one tick of the control loop.",
    {
        "t_s": _T_S,
        "jitter_s": _number("Tick interval minus the nominal period 1/rate_hz [s]."),
        "wall_time_s": _number("Wall clock at the tick [s since the Unix epoch]."),
    },
)

LINK_EVENT_SCHEMA = _hytrack_schema(
    "hytrack.LinkEvent",
    "Something that happened on a link or to a process: resend, stale, arm, rejection, ...",
    {
        "t_s": _T_S,
        "source": _string("Which process saw it: vehicle or controller."),
        "event": _string("Short name of the event (resend, stale_command, armed, ...)."),
        "detail": _string("Free text."),
    },
)

_FOXGLOVE_TIME: JsonSchema = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
    "required": ["sec", "nsec"],
}


def _xyz(title: str, names: Sequence[str], description: str) -> JsonSchema:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": {k: {"type": "number", "description": f"{k} value"} for k in names},
        "required": list(names),
    }


POSE_IN_FRAME_SCHEMA: JsonSchema = {
    "title": "foxglove.PoseInFrame",
    "description": "A timestamped pose for an object or reference frame in 3D space",
    "type": "object",
    "properties": {
        "timestamp": {**_FOXGLOVE_TIME, "description": "Timestamp of pose"},
        "frame_id": {
            "type": "string",
            "description": "Frame of reference for pose position and orientation",
        },
        "pose": {
            "title": "foxglove.Pose",
            "description": "Pose in 3D space",
            "type": "object",
            "properties": {
                "position": _xyz("foxglove.Vector3", "xyz", "Point denoting position in 3D space"),
                "orientation": _xyz(
                    "foxglove.Quaternion", "xyzw", "Quaternion denoting orientation in 3D space"
                ),
            },
            "required": ["position", "orientation"],
        },
    },
    "required": ["timestamp", "frame_id", "pose"],
}


class LogLevel(IntEnum):
    """``foxglove.LogLevel``."""

    UNKNOWN = 0
    DEBUG = 1
    INFO = 2
    WARNING = 3
    ERROR = 4
    FATAL = 5


LOG_SCHEMA: JsonSchema = {
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": {**_FOXGLOVE_TIME, "description": "Timestamp of log message"},
        "level": {
            "title": "foxglove.LogLevel",
            "description": "Log level",
            "oneOf": [
                {
                    "title": lvl.name,
                    "const": int(lvl),
                    "description": f"{lvl.name.title()} log level",
                }
                for lvl in LogLevel
            ],
        },
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
    },
    "required": ["timestamp", "level", "message", "name", "file", "line"],
}


FRAME_TRANSFORM_SCHEMA: JsonSchema = {
    "title": "foxglove.FrameTransform",
    "description": "A transform between two reference frames in 3D space",
    "type": "object",
    "properties": {
        "timestamp": {**_FOXGLOVE_TIME, "description": "Timestamp of transform"},
        "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
        "child_frame_id": {"type": "string", "description": "Name of the child frame"},
        "translation": _xyz("foxglove.Vector3", "xyz", "Translation component of the transform"),
        "rotation": _xyz("foxglove.Quaternion", "xyzw", "Rotation component of the transform"),
    },
    "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
}


# ---------------------------------------------------------------------------------------------
# The topic table
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TopicSpec:
    """One MCAP channel of the hytrack log.

    Attributes
    ----------
    topic : str
        MCAP channel topic, e.g. ``"/vehicle/state"``.
    schema_name : str
        MCAP schema name: ``hytrack/msg/VehicleState`` for the numeric hytrack topics (ROS 2
        naming, CDR), the schema's ``title`` for the JSON ones (``foxglove.PoseInFrame``).
    schema : dict
        The JSON Schema of the messages of this topic: the one definition of its fields
        (the CDR layout of a numeric topic is derived from it, :mod:`logs.cdr`).
    """

    topic: str
    schema_name: str
    schema: JsonSchema = field(repr=False)
    layout: CdrLayout | None = field(default=None, repr=False, compare=False)
    """The CDR layout of a numeric topic (message encoding ``cdr``); None for a JSON one."""

    @property
    def message_encoding(self) -> str:
        return CDR_MESSAGE_ENCODING if self.layout is not None else MESSAGE_ENCODING

    @property
    def schema_encoding(self) -> str:
        return CDR_SCHEMA_ENCODING if self.layout is not None else SCHEMA_ENCODING

    @property
    def schema_bytes(self) -> bytes:
        """The schema as stored in the MCAP schema record: ros2msg text or JSON Schema."""
        if self.layout is not None:
            return self.layout.ros2msg().encode()
        return json.dumps(self.schema, separators=(",", ":")).encode()


def _ros2_name(title: str) -> str:
    """``hytrack.VehicleState`` -> ``hytrack/msg/VehicleState`` (ROS 2 type naming)."""
    package, _, name = title.partition(".")
    return f"{package}/msg/{name}"


def _spec(topic: str, schema: JsonSchema) -> TopicSpec:
    title = schema["title"]
    if title.startswith("hytrack.") and is_numeric_schema(schema):
        return TopicSpec(topic, _ros2_name(title), schema, layout_from_schema(schema))
    return TopicSpec(topic=topic, schema_name=title, schema=schema)


#: Every topic of a hytrack log, in registration order.
TOPICS: dict[str, TopicSpec] = {
    s.topic: s
    for s in (
        _spec(VEHICLE_STATE, VEHICLE_STATE_SCHEMA),
        _spec(REFERENCE, REFERENCE_SCHEMA),
        _spec(COMMAND, COMMAND_SCHEMA),
        _spec(TRACKER, TRACKER_SCHEMA),
        _spec(JUMP_EVENT, JUMP_EVENT_SCHEMA),
        _spec(VEHICLE_POSE, POSE_IN_FRAME_SCHEMA),
        _spec(REFERENCE_POSE, POSE_IN_FRAME_SCHEMA),
        _spec(LOG, LOG_SCHEMA),
        _spec(GROUND_TRUTH, VEHICLE_STATE_SCHEMA),
        _spec(VEHICLE_TIMING, VEHICLE_TIMING_SCHEMA),
        _spec(CONTROLLER_TIMING, CONTROLLER_TIMING_SCHEMA),
        _spec(LINK_EVENT, LINK_EVENT_SCHEMA),
        _spec(TRANSFORM, FRAME_TRANSFORM_SCHEMA),
        _spec(ROTORS, ROTORS_SCHEMA),
        _spec(DISTURBANCE, DISTURBANCE_SCHEMA),
    )
}


# ---------------------------------------------------------------------------------------------
# Message builders for the Foxglove topics
# ---------------------------------------------------------------------------------------------
def foxglove_time(t_ns: int) -> dict[str, int]:
    """Foxglove ``time`` ``{sec, nsec}`` of a non-negative time in nanoseconds."""
    if t_ns < 0:
        raise ValueError(f"foxglove time must be non-negative, got {t_ns} ns")
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def frame_transform(
    t_ns: int,
    p_w_m: Sequence[float],
    q_wb: Sequence[float],
    parent: str = WORLD_FRAME_ID,
    child: str = BODY_FRAME_ID,
) -> dict[str, Any]:
    """A ``foxglove.FrameTransform`` from ``world`` to the body frame ``base_link``.

    Same conventions as :func:`pose_in_frame`: scalar-first ``q_wb`` reordered to Foxglove's
    ``x, y, z, w``, the sign kept.
    """
    eta, ex, ey, ez = q_wb
    px, py, pz = p_w_m
    return {
        "timestamp": foxglove_time(t_ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": {"x": float(px), "y": float(py), "z": float(pz)},
        "rotation": {"x": float(ex), "y": float(ey), "z": float(ez), "w": float(eta)},
    }


def pose_in_frame(
    t_ns: int,
    p_w_m: Sequence[float],
    q_wb: Sequence[float],
    frame_id: str = WORLD_FRAME_ID,
) -> dict[str, Any]:
    """A ``foxglove.PoseInFrame`` message.

    Parameters
    ----------
    t_ns : int
        Simulated time [ns] (the message's MCAP log_time).
    p_w_m : sequence of 3 floats
        Position in the world frame (ENU) [m].
    q_wb : sequence of 4 floats
        Attitude, scalar first ``[eta, eps1, eps2, eps3]``, body (FLU) to world.
    frame_id : str
        Foxglove frame of the pose, ``"world"`` by default.

    Returns
    -------
    dict
        ``{"timestamp": {sec, nsec}, "frame_id": ..., "pose": {"position": {x, y, z},
        "orientation": {x, y, z, w}}}``: Foxglove's quaternion order is ``x, y, z, w``, so
        ``w = eta`` and ``(x, y, z) = eps``; the sign of ``q`` is kept as given.
    """
    eta, ex, ey, ez = q_wb
    px, py, pz = p_w_m
    return {
        "timestamp": foxglove_time(t_ns),
        "frame_id": frame_id,
        "pose": {
            "position": {"x": float(px), "y": float(py), "z": float(pz)},
            "orientation": {"x": float(ex), "y": float(ey), "z": float(ez), "w": float(eta)},
        },
    }


def log_entry(
    t_ns: int,
    level: LogLevel | int,
    message: str,
    *,
    name: str = "hytrack",
    file: str = "",
    line: int = 0,
) -> dict[str, Any]:
    """A ``foxglove.Log`` message at simulated time ``t_ns`` [ns]."""
    return {
        "timestamp": foxglove_time(t_ns),
        "level": int(LogLevel(level)),
        "message": message,
        "name": name,
        "file": file,
        "line": int(line),
    }


# ---------------------------------------------------------------------------------------------
# A small JSON Schema checker (the subset the schemas above use; no dependency)
# ---------------------------------------------------------------------------------------------
_TYPE_CHECKS = {
    "object": lambda v: isinstance(v, Mapping),
    "array": lambda v: isinstance(v, list | tuple),
    "string": lambda v: isinstance(v, str),
    "boolean": lambda v: isinstance(v, bool),
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "number": lambda v: isinstance(v, int | float) and not isinstance(v, bool),
    "null": lambda v: v is None,
}

#: JSON Schema keywords the checker understands; :func:`check_schema` refuses others.
SUPPORTED_KEYWORDS = frozenset(
    {
        "$schema",
        "$comment",
        "title",
        "description",
        "type",
        "properties",
        "required",
        "additionalProperties",
        "items",
        "minItems",
        "maxItems",
        "enum",
        "const",
        "oneOf",
        "minimum",
        "maximum",
    }
)


def check_schema(schema: JsonSchema, path: str = "#") -> list[str]:
    """Problems with the shape of a JSON Schema (empty if it is well formed).

    Checks what :func:`validate` relies on: known keywords and types, ``properties`` a mapping
    of schemas, ``required`` a list of declared properties, ``items`` a schema, sizes
    non-negative integers.
    """
    problems: list[str] = []
    if not isinstance(schema, Mapping):
        return [f"{path}: schema is not an object"]
    for key in schema:
        if key not in SUPPORTED_KEYWORDS:
            problems.append(f"{path}: unsupported keyword {key!r}")
    types = schema.get("type")
    if types is not None:
        for t in [types] if isinstance(types, str) else types:
            if t not in _TYPE_CHECKS:
                problems.append(f"{path}: unknown type {t!r}")
    props = schema.get("properties", {})
    if not isinstance(props, Mapping):
        problems.append(f"{path}: properties is not an object")
        props = {}
    for name, sub in props.items():
        problems += check_schema(sub, f"{path}/properties/{name}")
    required = schema.get("required", [])
    if not isinstance(required, list) or not all(isinstance(r, str) for r in required):
        problems.append(f"{path}: required is not a list of strings")
    else:
        problems += [
            f"{path}: required {r!r} is not a property" for r in required if r not in props
        ]
    if "items" in schema:
        problems += check_schema(schema["items"], f"{path}/items")
    for key in ("minItems", "maxItems"):
        if key in schema and not (isinstance(schema[key], int) and schema[key] >= 0):
            problems.append(f"{path}: {key} is not a non-negative integer")
    if "additionalProperties" in schema and not isinstance(schema["additionalProperties"], bool):
        problems.append(f"{path}: additionalProperties must be a boolean here")
    for i, sub in enumerate(schema.get("oneOf", [])):
        problems += check_schema(sub, f"{path}/oneOf/{i}")
    return problems


def validate(schema: JsonSchema, value: Any, path: str = "$") -> list[str]:
    """Ways in which ``value`` breaks ``schema`` (empty if it conforms).

    Supports the keywords in :data:`SUPPORTED_KEYWORDS`. Booleans are not numbers; tuples
    count as arrays (they serialise as JSON arrays); non-finite numbers are refused (JSON has
    none).
    """
    errors: list[str] = []
    types = schema.get("type")
    if types is not None:
        type_list = [types] if isinstance(types, str) else list(types)
        if not any(_TYPE_CHECKS[t](value) for t in type_list):
            return [f"{path}: expected {'/'.join(type_list)}, got {type(value).__name__}"]
    if isinstance(value, float) and not math.isfinite(value):
        errors.append(f"{path}: {value} is not a finite number")
    if "const" in schema and not _json_equal(value, schema["const"]):
        errors.append(f"{path}: expected {schema['const']!r}, got {value!r}")
    if "enum" in schema and not any(_json_equal(value, e) for e in schema["enum"]):
        errors.append(f"{path}: {value!r} not in {schema['enum']!r}")
    if "minimum" in schema and _TYPE_CHECKS["number"](value) and value < schema["minimum"]:
        errors.append(f"{path}: {value!r} < minimum {schema['minimum']!r}")
    if "maximum" in schema and _TYPE_CHECKS["number"](value) and value > schema["maximum"]:
        errors.append(f"{path}: {value!r} > maximum {schema['maximum']!r}")
    if "oneOf" in schema:
        matches = sum(not validate(sub, value, path) for sub in schema["oneOf"])
        if matches != 1:
            errors.append(f"{path}: {value!r} matches {matches} of the oneOf alternatives, not 1")
    if isinstance(value, Mapping):
        props = schema.get("properties", {})
        for name in schema.get("required", []):
            if name not in value:
                errors.append(f"{path}: missing required key {name!r}")
        for name, item in value.items():
            if name in props:
                errors += validate(props[name], item, f"{path}.{name}")
            elif schema.get("additionalProperties", True) is False:
                errors.append(f"{path}: unexpected key {name!r}")
    if isinstance(value, list | tuple):
        if "minItems" in schema and len(value) < schema["minItems"]:
            errors.append(f"{path}: {len(value)} items < minItems {schema['minItems']}")
        if "maxItems" in schema and len(value) > schema["maxItems"]:
            errors.append(f"{path}: {len(value)} items > maxItems {schema['maxItems']}")
        if "items" in schema:
            for i, item in enumerate(value):
                errors += validate(schema["items"], item, f"{path}[{i}]")
    return errors


def validate_message(topic: str, message: Any) -> list[str]:
    """Ways in which ``message`` breaks the schema of ``topic`` (empty if it conforms).

    Raises
    ------
    ValueError
        If ``topic`` is not one of :data:`TOPICS`.
    """
    try:
        spec = TOPICS[topic]
    except KeyError:
        raise ValueError(f"unknown topic {topic!r}; known topics: {', '.join(TOPICS)}") from None
    return validate(spec.schema, message)


def _json_equal(a: Any, b: Any) -> bool:
    """Equality as JSON sees it: ``True`` is not ``1``."""
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    return a == b
