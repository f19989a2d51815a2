"""The hybrid global trajectory tracker (Casau et al., Section IV and Appendix A).

One module per part of the paper:

* :mod:`~tracking.saturated`: the saturated double-integrator law and ``V0``
  (Appendix A, eq. 16);
* :mod:`~tracking.thrust`: thrust and thrust direction (eq. 6) with their exact time
  derivatives;
* :mod:`~tracking.attitude`: the reference attitude ``q0`` and ``omega0``;
* :mod:`~tracking.backstepping`: ``q1``, ``omega1*`` (9), ``omega1`` (8), ``V1`` (10a),
  ``V2``, ``kappa2`` (14) and the torque input transformation;
* :mod:`~tracking.hybrid`: flow and jump sets (13) and the jump rule;
* :mod:`~tracking.law`: one controller step assembled from the above (compiled);
* :mod:`~tracking.core`: the public pure function ``step``.
"""

from tracking.core import (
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
