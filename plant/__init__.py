"""The vehicle model: the rigid body of eq. (2) of Casau et al., its actuators, its hot step.

* :mod:`plant.params`: :class:`~plant.params.VehicleParams` (mass, inertia, gravity,
  physics rate, actuator limits; the ``[vehicle]`` TOML table) and the kernel-side
  :class:`~plant.params.VehicleModel`.
* :mod:`plant.dynamics`: the state layout and the right-hand side of eq. (2).
* :mod:`plant.integrate`: RK4 steps with zero-order-hold inputs and quaternion
  renormalization.
* :mod:`plant.rotors`, :mod:`plant.actuators`: ideal actuators with their limits, or a
  quad-X rotor set behind its mixer and motors.
* :mod:`plant.noise`, :mod:`plant.disturbance`: seeded measurement noise on the state
  sent, and an external wrench (constant and gusting) on the body, both off by default.
* :mod:`plant.hotstep`: the vehicle process's step as one compiled call.

Frames are the paper's: world z-up, thrust along body ``+z``; NED/FRD conversion happens at the
MAVLink boundary (:mod:`link`). The controller's prediction (:mod:`tracking.sampled`)
flies the same eq. (2), so the model sits below the tracker, and below both processes: the
vehicle and the controller use this code without one importing the other.
"""
