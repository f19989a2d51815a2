"""The hybrid global trajectory tracker (Casau et al., Section IV and Appendix A).

One module per part of the paper:

* :mod:`~flightctl.tracker.saturated`: the saturated double-integrator law and ``V0``
  (Appendix A, eq. 16);
* :mod:`~flightctl.tracker.thrust`: thrust and thrust direction (eq. 6) with their exact time
  derivatives;
* :mod:`~flightctl.tracker.attitude`: the reference attitude ``q0`` and ``omega0``;
* :mod:`~flightctl.tracker.backstepping`: ``q1``, ``omega1*`` (9), ``omega1`` (8), ``V1`` (10a),
  ``V2``, ``kappa2`` (14) and the torque input transformation;
* :mod:`~flightctl.tracker.hybrid`: flow and jump sets (13) and the jump rule;
* :mod:`~flightctl.tracker.law`: one controller step assembled from the above (compiled);
* :mod:`~flightctl.tracker.core`: the public pure function ``step``.
"""

from flightctl.tracker.core import (
    Command,
    Diagnostics,
    ReferenceSample,
    TrackerMemory,
    VehicleState,
    initial_memory,
    step,
)

__all__ = [
    "Command",
    "Diagnostics",
    "ReferenceSample",
    "TrackerMemory",
    "VehicleState",
    "initial_memory",
    "step",
]
