"""One lockstep control period of the vehicle as one compiled call.

Between "command arrived" and "next state sent" the vehicle's work is on the lockstep pair's
critical path. Done as separate calls from Python it was: the command decoded into a
:class:`~flightctl.tracker.core.Command`, :func:`sitl.actuators.apply_limits`,
:func:`sitl.integrate.propagate` (eq. (2), RK4, ``n`` physics substeps), then the state
unpacked into a :class:`~flightctl.tracker.core.VehicleState` twice (the divergence check and
the ODOMETRY encoder) and converted to the wire's NED/FRD floats twice. :func:`advance` does
the command's decoding (from the HIL_ACTUATOR_CONTROLS controls, checked by
:func:`flightctl.wire.controls_from_actuator_fields`), limits, integration and one conversion in
a single kernel call; the caller checks the floats
with :func:`flightctl.wire.floats_fit_the_wire` and sends them with
:meth:`flightctl.wire.Codec.pack_odometry_floats`.

It calls the same kernels, so its results are bit-identical to the separate calls (no
``fastmath``: the compiler may not reassociate or contract; tested).
"""

from __future__ import annotations

from flightctl._jit import kernel
from flightctl.vec3 import Vec3
from flightctl.wire import command_of_controls, state_to_wire_floats
from sitl.actuators import apply_limits
from sitl.dynamics import State, unpack
from sitl.integrate import propagate
from sitl.params import VehicleModel

WireFloats = tuple[
    float, float, float, float, float, float, float, float, float, float, float, float, float
]
"""The 13 ODOMETRY floats in float64, NED/FRD (:class:`flightctl.wire.OdometryFloats` order)."""


@kernel
def advance(
    x: State,
    controls: tuple[float, float, float, float],
    thrust_scale_n: float,
    torque_scale_nm: Vec3,
    max_thrust_n: float,
    max_torque_nm: Vec3,
    model: VehicleModel,
    dt_s: float,
    n_steps: int,
) -> tuple[State, WireFloats]:
    """HIL_ACTUATOR_CONTROLS ``controls[0..3]`` (checked, as sent) decoded to thrust [N] and
    body torque [N m], through the actuator limits, held for ``n_steps`` RK4 steps of ``dt_s``
    [s] of eq. (2); the new state and its wire floats.

    Equal, bit for bit, to ``command_from_actuator_fields``, ``apply_limits``, ``propagate``
    and ``state_to_wire_floats(*unpack(x))`` called one by one.
    """
    thrust_n, torque_b_nm = command_of_controls(controls, thrust_scale_n, torque_scale_nm)
    thrust, torque, _ = apply_limits(thrust_n, torque_b_nm, max_thrust_n, max_torque_nm)
    x = propagate(x, thrust, torque, model, dt_s, n_steps)
    p_w, v_w, q_wb, omega_b = unpack(x)
    return x, state_to_wire_floats(p_w, v_w, q_wb, omega_b)
