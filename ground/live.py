"""``hytrack ground --foxglove``: what this ground station receives, on the Foxglove protocol.

For a pair flying elsewhere (or a controller whose log is not at hand), the view republishes
what MAVLink tells it, converted to the paper's frames (world ENU, body FLU), with the log's
Foxglove topics and schemas where MAVLink carries what they hold:

==================  =========================  ==========================================
topic               schema                     from
==================  =========================  ==========================================
``/vehicle/pose``   ``foxglove.PoseInFrame``   LOCAL_POSITION_NED and ATTITUDE_QUATERNION
``/tf``             ``foxglove.FrameTransform``  the same (``world`` -> ``base_link``)
``/reference/pose`` ``foxglove.PoseInFrame``   POSITION_TARGET_LOCAL_NED, ATTITUDE_TARGET q0
``/ground/tracker`` ``hytrack.GroundTracker``  one tracker step (:class:`ground.telemetry.Instant`)
``/log``            ``foxglove.Log``           STATUSTEXT
==================  =========================  ==========================================

Log times are the wall clock when the station received the message [ns since the Unix
epoch]: MAVLink's ``time_boot_ms`` is the controller's own clock, and only the tracker step
carries the simulated time, which ``/ground/tracker`` has as ``t_s`` (and the poses' stamps
inside the messages are their log times). :meth:`GroundLive.update` publishes what is new in
a :class:`ground.telemetry.GroundState`; the shell passes the clock in.
"""

from __future__ import annotations

from typing import Any

from base.frames import attitude_ned_frd_to_enu_flu
from ground.telemetry import GroundState, Instant
from logs import schemas
from logs.live import LiveServer

__all__ = ["GROUND_TRACKER", "GROUND_TRACKER_SCHEMA", "GroundLive"]

GROUND_TRACKER = "/ground/tracker"


def _number(description: str) -> dict[str, Any]:
    return {"type": ["number", "null"], "description": description}


def _vec3(description: str) -> dict[str, Any]:
    item = {"type": "number"}
    return {
        "type": "array",
        "items": item,
        "minItems": 3,
        "maxItems": 3,
        "description": description,
    }


GROUND_TRACKER_SCHEMA: dict[str, Any] = {
    "title": "hytrack.GroundTracker",
    "description": "One tracker step as a ground station receives it over MAVLink (float32"
    " values; null: not sent with the step).",
    "type": "object",
    "properties": {
        "t_s": {"type": "number", "description": "Simulated time of the step [s]."},
        "position_error_m": _number("|p - pd| at the step, as the controller computed it [m]."),
        "omega_error_rad_s": _number("|omega - omega0| at the step [rad/s]."),
        "position_error_peak_m": _number(
            "The largest |p - pd| over the steps since the previous batch [m]."
        ),
        "omega_error_peak_rad_s": _number(
            "The largest |omega - omega0| over the steps since the previous batch [rad/s]."
        ),
        "h": {"type": ["integer", "null"], "description": "Logic variable h, +1 or -1."},
        "V2": _number("V2 of the hybrid law [-]."),
        "thrust": _number("Thrust over full scale [-]."),
        "p_w_m": _vec3("Position p, world ENU [m]."),
        "pd_w_m": _vec3("Reference position pd, world ENU [m]."),
    },
    "required": ["t_s", "p_w_m", "pd_w_m"],
    "additionalProperties": False,
}

_TOPICS = {
    spec.topic: spec
    for spec in (
        schemas.TOPICS[schemas.VEHICLE_POSE],
        schemas.TOPICS[schemas.TRANSFORM],
        schemas.TOPICS[schemas.REFERENCE_POSE],
        schemas.TOPICS[schemas.LOG],
        schemas.TopicSpec(GROUND_TRACKER, "hytrack.GroundTracker", GROUND_TRACKER_SCHEMA),
    )
}
_LEVELS = {0: 5, 1: 5, 2: 5, 3: 4, 4: 3, 5: 2, 6: 2, 7: 1}
"""MAV_SEVERITY -> foxglove.LogLevel (emergency .. critical: FATAL; error; warning; notice and
info: INFO; debug)."""


class GroundLive:
    """Publishes a ground station's state on a Foxglove server (module docstring)."""

    def __init__(self, host: str, port: int) -> None:
        self.server = LiveServer(host, port, topics=_TOPICS, name="hytrack ground")
        self._p_ms: int | None = None
        self._step_t_s: float | None = None
        self._last_text: Any = None

    @property
    def url(self) -> str:
        return self.server.url

    def update(self, state: GroundState, wall_ns: int) -> None:
        """Publish what arrived since the last call, received at ``wall_ns``."""
        self._pose(state, wall_ns)
        for step in state.instants:
            if self._step_t_s is None or step.t_s > self._step_t_s:
                self._step(step, state, wall_ns)
        if state.instants:
            self._step_t_s = max(self._step_t_s or 0.0, state.instants[-1].t_s)
        self._texts(state, wall_ns)

    def _pose(self, state: GroundState, t_ns: int) -> None:
        ms, p, q = state.p_ms, state.p_ned, state.q_enu_flu
        if ms is None or p is None or q is None or ms == self._p_ms:
            return
        self._p_ms = ms
        p_enu = state.p_enu
        assert p_enu is not None
        publish = self.server.publish
        publish(schemas.VEHICLE_POSE, t_ns, schemas.pose_in_frame(t_ns, p_enu, q))
        publish(schemas.TRANSFORM, t_ns, schemas.frame_transform(t_ns, p_enu, q))

    def _step(self, step: Instant, state: GroundState, t_ns: int) -> None:
        if state.q0_ned_frd is not None:
            q0 = attitude_ned_frd_to_enu_flu(state.q0_ned_frd)
            pose = schemas.pose_in_frame(t_ns, step.pd_enu, q0)
            self.server.publish(schemas.REFERENCE_POSE, t_ns, pose)
        self.server.publish(
            GROUND_TRACKER,
            t_ns,
            {
                "t_s": step.t_s,
                "position_error_m": step.pos_err_m,
                "omega_error_rad_s": step.w_err_rad_s,
                "position_error_peak_m": step.pos_err_max_m,
                "omega_error_peak_rad_s": step.w_err_max_rad_s,
                "h": step.h,
                "V2": step.V2,
                "thrust": step.thrust,
                "p_w_m": list(step.p_enu),
                "pd_w_m": list(step.pd_enu),
            },
        )

    def _texts(self, state: GroundState, t_ns: int) -> None:
        new = state.texts_since(self._last_text)
        if new:
            self._last_text = new[-1]
        for text in new:
            entry = schemas.log_entry(
                t_ns, _LEVELS.get(text.severity, 0), text.text, name="controller"
            )
            self.server.publish(schemas.LOG, t_ns, entry)

    def close(self) -> None:
        self.server.close()
