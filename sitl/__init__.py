"""Software-in-the-loop vehicle: the rigid-body model of eq. (2) of Casau et al. and its process.

* :mod:`sitl.params`: :class:`~sitl.params.VehicleParams` (mass, inertia, gravity, physics rate,
  actuator limits; the ``[vehicle]`` TOML table) and the kernel-side
  :class:`~sitl.params.VehicleModel`.
* :mod:`sitl.dynamics`: the state layout and the right-hand side of eq. (2).
* :mod:`sitl.integrate`: RK4 steps with zero-order-hold inputs and quaternion renormalization.
* :mod:`sitl.actuators`: thrust/torque limits and the non-finite command guard.

Frames are the paper's: world z-up, thrust along body ``+z``; NED/FRD conversion happens at the
MAVLink boundary.
"""
