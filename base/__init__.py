"""The bottom layer: what every other package stands on (docs/architecture.md).

* :mod:`base.vec3`, :mod:`base.quat`: 3-vectors and quaternions as float tuples, the paper's
  conventions (scalar first, ``q_wb`` maps body to world);
* :mod:`base.frames`: ENU/FLU <-> NED/FRD, the only place the axes flip;
* :mod:`base._jit`: the one compile decorator of the math kernels and their disk cache;
* :mod:`base.records`: the layouts of flat float records, computed from one declaration each;
* :mod:`base.errors`, :mod:`base.validation`: user-facing errors and the checks of a
  configuration value (unit, range).

Imports the standard library, numpy and numba only.
"""
