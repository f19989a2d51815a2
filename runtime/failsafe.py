"""Failsafe policy of the pair: when a link counts as lost, and what is commanded then.

Pure: wall times in (seconds on any monotonic clock), decisions and commands out. The process
shells (:mod:`flightctl.app`, :mod:`sitl.app`) own the clocks and report what this decides.

TOML table ``[failsafe]`` (all wall-clock seconds, SI):

=======================  =======  ==============================================================
key                      default  meaning and allowed range
=======================  =======  ==============================================================
hold_s                   0.1      controller, real time: the last command is held at most this
                                  long without a fresh state, then the controller commands its
                                  failsafe (:func:`open_loop_hover`); in (0, 10]
failsafe_s               0.25     a peer silent this long is lost: the vehicle applies its own
                                  failsafe (real time, :func:`brake_hover`), both processes
                                  report; in (0, 60]
give_up_s                30.0     vehicle: stop (exit code 3) after this long without an
                                  answer to a new state; in (failsafe_s, 86400]
min_thrust_accel_m_s2    1.0      Assumption 2 watch: ``|F|`` of (6) below this is a fault
                                  (:mod:`tracking.assumption2`);
                                  in (0, g - K - a_max - max|pd''_z|), a_max the
                                  bound of the tracker's estimate
=======================  =======  ==============================================================

Notes
-----
*Controller without states* (:func:`open_loop_hover`): thrust ``m g``, zero torque. With no
fresh state every feedback is open loop on stale data: a torque computed from the last known
rate keeps pushing after the rate it damps has gone, and motors off drops the vehicle for what
is most often a short glitch. The vehicle applies it only if the controller's commands still
arrive (state path lost, command path up), and only until its own failsafe takes over: a
command repeated for an old state is no answer to a new one, so after ``failsafe_s`` without
answers the vehicle flies :func:`brake_hover` on its true state. In real time a lost state
path is thus met in three layers: the last command (up to ``hold_s``), the controller's open
loop hover (up to ``failsafe_s``), then the vehicle's closed-loop brake and hover.

*Vehicle without commands* (:func:`brake_hover`): the vehicle has its true state, so its
failsafe closes the loop: it brakes its velocity (tilting at most 30 degrees), then stays level
at the height where it stopped (yaw free, yaw rate damped). It is a local law (a vehicle upside
down is turned over first, thrust off), not the global tracker: it only has to stop the vehicle
and keep it in the air until a controller comes back (the same one resumes its tracker, a
restarted one starts afresh: fresh ``q0``, ``h`` by the jump rule at its first step).

*Assumption 2 fault*: the controller has a fresh state, so it commands :func:`brake_hover`
too, instead of dividing by ``|F| ~ 0`` in (6b); stopping and levelling is the one motion that
needs no thrust direction from (6).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, Literal

from base import quat
from base.errors import ConfigError
from base.loop import Command
from base.quat import Quat
from base.validation import check_keys, finite_number, require_range
from base.vec3 import E3, Mat3, Vec3, cross, dot, matvec, norm, scale, sub

LEVEL_ATTITUDE_GAIN_1_S2 = 36.0
"""Tilt stiffness of :func:`brake_hover` [1/s^2]: ``(6 rad/s)^2``."""
LEVEL_RATE_GAIN_1_S = 12.0
"""Rate damping of :func:`brake_hover` [1/s]: ``2 * 6 rad/s`` (critically damped tilt)."""
VERTICAL_RATE_GAIN_1_S = 2.0
"""Climb-rate damping of :func:`brake_hover` [1/s]."""
MAX_VERTICAL_ACCEL_G = 2.0
""":func:`brake_hover` asks at most this many ``g`` of vertical thrust acceleration."""
HORIZONTAL_RATE_GAIN_1_S = 1.0
"""Braking of :func:`brake_hover` [1/s]: the horizontal speed decays in about a second."""
MAX_TILT_RAD = math.radians(30.0)
""":func:`brake_hover` tilts at most this much to brake."""

FAILSAFE_KEYS = frozenset({"hold_s", "failsafe_s", "give_up_s", "min_thrust_accel_m_s2"})


@dataclass(frozen=True, slots=True)
class FailsafeParams:
    """Validated ``[failsafe]`` table (see the module table for ranges and defaults)."""

    hold_s: float = 0.1
    failsafe_s: float = 0.25
    give_up_s: float = 30.0
    min_thrust_accel_m_s2: float = 1.0

    def __post_init__(self) -> None:
        require_range(self.hold_s, "failsafe.hold_s", 0.0, 10.0, high_open=False, unit="s")
        require_range(self.failsafe_s, "failsafe.failsafe_s", 0.0, 60.0, high_open=False, unit="s")
        require_range(
            self.give_up_s,
            "failsafe.give_up_s",
            self.failsafe_s,
            86400.0,
            high_open=False,
            unit="s",
            reason="longer than failsafe.failsafe_s",
        )
        require_range(self.min_thrust_accel_m_s2, "failsafe.min_thrust_accel_m_s2", 0.0)

    def check_margin(self, bound_m_s2: float) -> None:
        """Refuse a margin the tracker can never keep: ``|F| >= g - K - a_max - max|pd''_z|``
        (5), ``a_max`` the bound of the tracker's estimate (:mod:`tracking.estimator`)."""
        if not self.min_thrust_accel_m_s2 < bound_m_s2:
            raise ConfigError(
                "failsafe.min_thrust_accel_m_s2",
                f"must be in (0, g - K - a_max - max|pd''_z|) = (0, {bound_m_s2:g}) m/s^2 for this"
                f" tracker and reference (Assumption 2), got {self.min_thrust_accel_m_s2:g}",
            )

    @classmethod
    def from_dict(cls, table: Mapping[str, Any]) -> FailsafeParams:
        check_keys(table, FAILSAFE_KEYS, "failsafe")
        values = {k: finite_number(v, f"failsafe.{k}") for k, v in table.items()}
        return cls(**values)

    def to_dict(self) -> dict[str, float]:
        return {
            "hold_s": self.hold_s,
            "failsafe_s": self.failsafe_s,
            "give_up_s": self.give_up_s,
            "min_thrust_accel_m_s2": self.min_thrust_accel_m_s2,
        }


# --- link watch ------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class LinkChange:
    """A transition of a :class:`LinkWatch`."""

    kind: Literal["lost", "recovered"]
    silent_s: float
    """Wall time since the last reception: at ``lost`` about the timeout, at ``recovered``
    the whole outage."""


@dataclass(frozen=True, slots=True)
class LinkWatch:
    """Is a peer talking? Lost after ``timeout_s`` of silence, recovered at the next reception.

    Nothing is lost before the first reception (a peer that never talked is not "lost", it is
    not there yet). ``finished`` (the peer said it ended) stops the watch.
    """

    timeout_s: float
    last_rx_s: float | None = None
    lost: bool = False
    finished: bool = False
    losses: int = 0

    def received(self, now_s: float) -> tuple[LinkWatch, LinkChange | None]:
        """The peer was heard at ``now_s``."""
        change = None
        if self.lost and self.last_rx_s is not None:
            change = LinkChange("recovered", now_s - self.last_rx_s)
        # The positional constructor, not dataclasses.replace: called once per control step.
        return LinkWatch(self.timeout_s, now_s, False, False, self.losses), change

    def caught_up(self, heard_s: float | None) -> LinkWatch:
        """The watch as if it had taken the reception at ``heard_s``.

        For a caller that keeps the time of the last reception itself and calls
        :meth:`received` only when that can change something (the first reception, a
        recovery): once per control step a new watch would cost more than the check. Unchanged
        when ``heard_s`` is None or not newer, and when lost or finished (a recovery, or a
        peer talking again, is for :meth:`received` to tell).
        """
        if heard_s is None or self.lost or self.finished:
            return self
        if self.last_rx_s is not None and heard_s <= self.last_rx_s:
            return self
        return self.received(heard_s)[0]

    def due(self, now_s: float) -> bool:
        """Would :meth:`tick` report a loss at ``now_s``?"""
        if self.lost or self.finished or self.last_rx_s is None:
            return False
        return now_s - self.last_rx_s > self.timeout_s

    def tick(self, now_s: float) -> tuple[LinkWatch, LinkChange | None]:
        """Check the silence at ``now_s`` (call it often: each loop iteration)."""
        if not self.due(now_s):
            return self, None
        assert self.last_rx_s is not None
        silent = now_s - self.last_rx_s
        return replace(self, lost=True, losses=self.losses + 1), LinkChange("lost", silent)

    def silent_s(self, now_s: float) -> float:
        """Wall time since the last reception (infinite before the first)."""
        return math.inf if self.last_rx_s is None else now_s - self.last_rx_s


# --- failsafe commands -------------------------------------------------------------------------


def open_loop_hover(mass_kg: float, gravity_m_s2: float) -> Command:
    """The controller's failsafe without a fresh state: thrust ``m g``, zero torque."""
    return Command(mass_kg * gravity_m_s2, (0.0, 0.0, 0.0))


def brake_hover(
    v_w_m_s: Vec3,
    q_wb: Quat,
    omega_b_rad_s: Vec3,
    mass_kg: float,
    gravity_m_s2: float,
    inertia_kg_m2: Mat3,
) -> Command:
    """Stop, level and hold height: the failsafe of whoever has a fresh state.

    The acceleration asked for brakes the velocity and holds the weight (world z up),

        a_w = (-k_h v_x, -k_h v_y, g - k_vz v_z),

    its horizontal part limited to ``tan(MAX_TILT_RAD)`` times its vertical part (clipped to
    ``[0, MAX_VERTICAL_ACCEL_G g]``), so the thrust direction ``d_w = a_w / |a_w|`` stays
    within ``MAX_TILT_RAD`` of vertical: once stopped, ``d_w = e3`` and the vehicle is level.
    With ``d_b = R(q)^T d_w`` and ``theta`` the angle from body +z to ``d_b``, the tilt error is
    ``e_b = theta (e3 x d_b) / |e3 x d_b|`` (turning the body at ``omega = e_b`` moves body +z
    toward ``d``), and the torque the PD

        tau_b = J (k_att e_b - k_rate omega_b) + omega_b x J omega_b

    (the last term cancels the gyroscopic term of eq. (2c)); yaw is left free and its rate
    damped. The thrust is the part of ``m a_w`` along body +z, ``m (a_w . R e3)``, never
    negative: zero while the body points away from ``d`` (upside down the torque turns it over
    first; thrust would push it toward the ground).
    """
    a_z = gravity_m_s2 - VERTICAL_RATE_GAIN_1_S * v_w_m_s[2]
    a_z = min(max(a_z, 0.0), MAX_VERTICAL_ACCEL_G * gravity_m_s2)
    a_x = -HORIZONTAL_RATE_GAIN_1_S * v_w_m_s[0]
    a_y = -HORIZONTAL_RATE_GAIN_1_S * v_w_m_s[1]
    a_h = math.hypot(a_x, a_y)
    a_h_max = math.tan(MAX_TILT_RAD) * a_z
    if a_h > a_h_max:
        a_x, a_y = a_x * a_h_max / a_h, a_y * a_h_max / a_h
    a_w = (a_x, a_y, a_z)
    a_norm = norm(a_w)
    d_w = scale(1.0 / a_norm, a_w) if a_norm > 0.0 else E3
    d_b = quat.rotate_inverse(q_wb, d_w)
    axis = cross(E3, d_b)
    s = norm(axis)
    c = dot(E3, d_b)
    theta = math.atan2(s, c)
    if s > 1e-9:
        e_b = scale(theta / s, axis)
    elif c < 0.0:
        e_b = (math.pi, 0.0, 0.0)  # upside down: any horizontal axis; take body x
    else:
        e_b = (0.0, 0.0, 0.0)
    J = inertia_kg_m2
    accel = sub(scale(LEVEL_ATTITUDE_GAIN_1_S2, e_b), scale(LEVEL_RATE_GAIN_1_S, omega_b_rad_s))
    Jw = matvec(J, omega_b_rad_s)
    wxJw = cross(omega_b_rad_s, Jw)
    Ja = matvec(J, accel)
    torque_b_nm = (Ja[0] + wxJw[0], Ja[1] + wxJw[1], Ja[2] + wxJw[2])
    thrust_n = mass_kg * max(0.0, dot(a_w, quat.rotate(q_wb, E3)))
    return Command(thrust_n, torque_b_nm)
