"""One lockstep control period of the vehicle as one compiled call.

Between "command arrived" and "next state sent" the vehicle's work is on the lockstep pair's
critical path. Done as separate calls from Python it was: the command decoded into a
:class:`~tracking.core.Command`, :func:`plant.actuators.apply_limits`,
:func:`plant.integrate.propagate` (eq. (2), RK4, ``n`` physics substeps), then the state
unpacked into a :class:`~tracking.core.VehicleState` twice (the divergence check and
the ODOMETRY encoder) and converted to the wire's NED/FRD floats twice. :func:`advance` does
the command's decoding (from the HIL_ACTUATOR_CONTROLS controls, checked by
:func:`link.actuator_controls.controls_from_actuator_fields`), limits, integration and one
conversion in a single kernel call; the caller checks the floats
with :func:`link.odometry.floats_fit_the_wire` and sends them with
:meth:`link.codec.Codec.pack_odometry_floats`.

It calls the same kernels, so its results are bit-identical to the separate calls (no
``fastmath``: the compiler may not reassociate or contract; tested).
"""

from __future__ import annotations

import numpy as np

from base._jit import kernel
from base.records import BOOL, FLOAT, MAT3, VEC3, RecordLayout
from base.vec3 import Vec3
from link.actuator_controls import ActuatorScale, command_of_controls
from link.odometry import state_to_wire_floats
from plant.actuators import ActuatorLimits, ActuatorModel, actuate
from plant.disturbance import NO_DISTURBANCE, DisturbanceVector
from plant.dynamics import State, unpack
from plant.params import VehicleModel
from plant.rotors import QuadX, Rotors

WireFloats = tuple[
    float, float, float, float, float, float, float, float, float, float, float, float, float
]
"""The 13 ODOMETRY floats in float64, NED/FRD (:class:`link.odometry.OdometryFloats` order)."""

CONSTANTS_LAYOUT = RecordLayout(
    (
        ("mass_kg", FLOAT, "kg"),
        ("J", MAT3, "kg m^2"),
        ("J_inv", MAT3, "1/(kg m^2)"),
        ("gravity_m_s2", FLOAT, "m/s^2"),
        ("thrust_scale_n", FLOAT, "N"),
        ("torque_scale_nm", VEC3, "N m"),
        ("max_thrust_n", FLOAT, "N"),
        ("max_torque_nm", VEC3, "N m"),
        ("dt_s", FLOAT, "s"),
        ("quadx", BOOL, "-"),
        ("arm_m", FLOAT, "m"),
        ("max_rotor_thrust_n", FLOAT, "N"),
        ("yaw_coeff_m", FLOAT, "m"),
        ("motor_time_constant_s", FLOAT, "s"),
        (
            "disturbance",
            RecordLayout(
                (
                    ("force_w_n", VEC3, "N"),
                    ("torque_b_nm", VEC3, "N m"),
                    ("gust_force_n", FLOAT, "N"),
                    ("gust_torque_nm", FLOAT, "N m"),
                    ("gust_period_s", FLOAT, "s"),
                    ("seed", FLOAT, "-"),
                )
            ),
        ),
    )
)
"""The floats of :func:`step_constants`, declared once: the vehicle model (J and J^-1 row by
row), the wire's actuator scales, the actuators' limits, the physics step, the actuators
(quad-X or not, the rotors, the motors' lag), then the disturbance
(:data:`plant.disturbance.DisturbanceVector`)."""

N_CONSTANTS = CONSTANTS_LAYOUT.width
"""Length of :func:`step_constants`."""

_MASS = CONSTANTS_LAYOUT.at("mass_kg")
_J = CONSTANTS_LAYOUT.at("J")
_J_INV = CONSTANTS_LAYOUT.at("J_inv")
_GRAVITY = CONSTANTS_LAYOUT.at("gravity_m_s2")
_THRUST_SCALE = CONSTANTS_LAYOUT.at("thrust_scale_n")
_TORQUE_SCALE = CONSTANTS_LAYOUT.at("torque_scale_nm")
_MAX_THRUST = CONSTANTS_LAYOUT.at("max_thrust_n")
_MAX_TORQUE = CONSTANTS_LAYOUT.at("max_torque_nm")
_DT = CONSTANTS_LAYOUT.at("dt_s")
_QUADX = CONSTANTS_LAYOUT.at("quadx")
_ARM = CONSTANTS_LAYOUT.at("arm_m")
_ROTOR_THRUST = CONSTANTS_LAYOUT.at("max_rotor_thrust_n")
_YAW_COEFF = CONSTANTS_LAYOUT.at("yaw_coeff_m")
_MOTOR_TIME_CONSTANT = CONSTANTS_LAYOUT.at("motor_time_constant_s")
_DISTURBANCE = CONSTANTS_LAYOUT.at("disturbance")
assert CONSTANTS_LAYOUT.stop("disturbance") - _DISTURBANCE == 10  # a DisturbanceVector


def step_constants(
    model: VehicleModel,
    scale: ActuatorScale,
    act: ActuatorModel,
    dt_s: float,
    disturbance: DisturbanceVector = NO_DISTURBANCE,
) -> np.ndarray:
    """What :func:`advance` holds constant over a run, as one float64 array
    (:data:`CONSTANTS_LAYOUT`).

    One array instead of the named tuples: numba unboxes a :class:`VehicleModel` field by
    field (about 3 us a call here), an array in a fraction of that. float64 holds every value
    exactly, so the kernel sees the same numbers.
    """
    limits, r = act.limits, act.rotors
    values = CONSTANTS_LAYOUT.floats_of(
        {
            "mass_kg": model.mass_kg,
            "J": model.J,
            "J_inv": model.J_inv,
            "gravity_m_s2": model.gravity_m_s2,
            "thrust_scale_n": scale.thrust_scale_n,
            "torque_scale_nm": scale.torque_scale_nm,
            "max_thrust_n": limits.max_thrust_n,
            "max_torque_nm": limits.max_torque_nm,
            "dt_s": dt_s,
            "quadx": act.quadx,
            "arm_m": r.arm_m,
            "max_rotor_thrust_n": r.max_rotor_thrust_n,
            "yaw_coeff_m": r.yaw_coeff_m,
            "motor_time_constant_s": r.motor_time_constant_s,
            "disturbance": disturbance,
        }
    )
    out = np.array(values, dtype=np.float64)
    assert out.shape == (N_CONSTANTS,)
    return out


@kernel
def _row(c: np.ndarray, i: int) -> Vec3:
    return (c[i], c[i + 1], c[i + 2])


@kernel
def advance(
    x: State,
    rotors: Rotors,
    controls: tuple[float, float, float, float],
    constants: np.ndarray,
    n_steps: int,
    step0: int = 0,
) -> tuple[State, Rotors, WireFloats, int]:
    """HIL_ACTUATOR_CONTROLS ``controls[0..3]`` (checked, as sent) decoded to thrust [N] and
    body torque [N m], through the actuators (:func:`plant.actuators.actuate`: the limits, or
    the quad-X mixer and motors), held for ``n_steps`` RK4 steps of eq. (2): the new state,
    the rotors' thrusts, its wire floats and the actuators' flags. ``constants``:
    :func:`step_constants`; ``step0``: the physics steps flown since ``t = 0`` (the
    disturbance's clock, :mod:`plant.disturbance`).

    Equal, bit for bit, to ``command_from_actuator_fields``, ``actuate`` and
    ``state_to_wire_floats(*unpack(x))`` called one by one.
    """
    c = constants
    j, j_inv, w = _J, _J_INV, _DISTURBANCE
    model = VehicleModel(
        c[_MASS], (_row(c, j), _row(c, j + 3), _row(c, j + 6)),
        (_row(c, j_inv), _row(c, j_inv + 3), _row(c, j_inv + 6)), c[_GRAVITY],
    )  # fmt: skip
    act = ActuatorModel(
        ActuatorLimits(c[_MAX_THRUST], _row(c, _MAX_TORQUE)),
        c[_QUADX] != 0.0,
        QuadX(c[_ARM], c[_ROTOR_THRUST], c[_YAW_COEFF], c[_MOTOR_TIME_CONSTANT]),
    )
    thrust_n, torque_b_nm = command_of_controls(controls, c[_THRUST_SCALE], _row(c, _TORQUE_SCALE))
    d = (c[w], c[w + 1], c[w + 2], c[w + 3], c[w + 4], c[w + 5], c[w + 6], c[w + 7], c[w + 8],
         c[w + 9])  # fmt: skip
    x, rotors, _, _, flags = actuate(
        x, rotors, thrust_n, torque_b_nm, model, act, c[_DT], n_steps, step0, d
    )
    p_w, v_w, q_wb, omega_b = unpack(x)
    return x, rotors, state_to_wire_floats(p_w, v_w, q_wb, omega_b), flags
