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

N_CONSTANTS = 44
"""Length of :func:`step_constants`: m, J (9, rows), J^-1 (9), g, the thrust scale, the
three torque scales, the thrust limit, the three torque limits, the physics step, then the
actuators: quad-X (0/1), arm, rotor thrust limit, yaw coefficient, motor time constant; then
the disturbance's 10 numbers (:data:`plant.disturbance.DisturbanceVector`)."""


def step_constants(
    model: VehicleModel,
    scale: ActuatorScale,
    act: ActuatorModel,
    dt_s: float,
    disturbance: DisturbanceVector = NO_DISTURBANCE,
) -> np.ndarray:
    """What :func:`advance` holds constant over a run, as one float64 array.

    One array instead of the named tuples: numba unboxes a :class:`VehicleModel` field by
    field (about 3 us a call here), an array in a fraction of that. float64 holds every value
    exactly, so the kernel sees the same numbers.
    """
    limits, r = act.limits, act.rotors
    values = (
        model.mass_kg, *model.J[0], *model.J[1], *model.J[2],
        *model.J_inv[0], *model.J_inv[1], *model.J_inv[2], model.gravity_m_s2,
        scale.thrust_scale_n, *scale.torque_scale_nm,
        limits.max_thrust_n, *limits.max_torque_nm, dt_s,
        float(act.quadx), r.arm_m, r.max_rotor_thrust_n, r.yaw_coeff_m, r.motor_time_constant_s,
        *disturbance,
    )  # fmt: skip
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
    model = VehicleModel(c[0], (_row(c, 1), _row(c, 4), _row(c, 7)),
                         (_row(c, 10), _row(c, 13), _row(c, 16)), c[19])  # fmt: skip
    act = ActuatorModel(
        ActuatorLimits(c[24], _row(c, 25)), c[29] != 0.0, QuadX(c[30], c[31], c[32], c[33])
    )
    thrust_n, torque_b_nm = command_of_controls(controls, c[20], _row(c, 21))
    d = (c[34], c[35], c[36], c[37], c[38], c[39], c[40], c[41], c[42], c[43])
    x, rotors, _, _, flags = actuate(
        x, rotors, thrust_n, torque_b_nm, model, act, c[28], n_steps, step0, d
    )
    p_w, v_w, q_wb, omega_b = unpack(x)
    return x, rotors, state_to_wire_floats(p_w, v_w, q_wb, omega_b), flags
