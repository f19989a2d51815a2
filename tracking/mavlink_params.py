"""The tracker's parameters as a ground station sees them: MAVLink parameters ``HT_*``.

The tracker gains are MAVLink parameters (parameter protocol: PARAM_REQUEST_LIST,
PARAM_REQUEST_READ, PARAM_SET, each answered with PARAM_VALUE):

=============  ===============  ========  ====================================================
param_id       TrackerParams    unit      notes
=============  ===============  ========  ====================================================
HT_KP          ``kp``           1/s^2     position gain, > 0
HT_KV          ``kv``           1/s       velocity gain, > ``b``
HT_B           ``b``            -         ``0 < b < kv`` (P > 0, eq. 16)
HT_KSAT        ``K``            m/s^2     saturation level, ``0 < K < g``
HT_K           ``k``            -         attitude gain, > 0
HT_GAMMA       ``Gamma``        1/s       scalar ``x``: a set makes ``Gamma = x I``; a read of
                                          a non-isotropic Gamma gives the mean of its diagonal
HT_DELTA       ``delta``        -         hysteresis, ``0 < delta < 4k``
HT_JUMP_RULE   ``jump_rule``    -         0 = "paper" (rule A), 1 = "measured" (rule B)
HT_RATE_HZ     ``rate_hz``      Hz        read-only (the loop rate is fixed at start)
HT_COMP        ``compensation`` -         0 = "none" (the plain law), 1 = "predictive"
                                          (tracker.sampled): switch it in flight to compare
=============  ===============  ========  ====================================================

Every parameter is ``MAV_PARAM_TYPE_REAL32``, HT_JUMP_RULE included (its value is 0.0 or 1.0).
An INT32 parameter travels in the float ``param_value`` either bytewise (PX4, MAVSDK) or
C-cast (ArduPilot, MAVProxy), and a client that guesses the other encoding reads 1 as 1.4e-45:
with REAL32 only, both conventions read the same numbers. A set arrives as a float32; the value
stored is that float32 as a float64 (``0.1`` is stored as ``0.10000000149011612``), so the
PARAM_VALUE echoed packs to the very bits the ground station sent, and its comparison of the
echo with the value it wrote succeeds.

A set is validated by building a new :class:`~tracking.params.TrackerParams` with
:func:`dataclasses.replace`. A refused set (``ConfigError``, a read-only parameter) is answered
with PARAM_VALUE carrying the unchanged value and a STATUSTEXT with the reason (the
``ConfigError`` message, which names the TOML key, e.g. ``tracker.delta``). Because the ranges
couple (``b < kv``, ``delta < 4k``), the order of dependent sets matters: raise ``kv`` before
``b``. An unknown name or index gets a PARAM_ERROR (``DOES_NOT_EXIST``; clients without it
ignore it), a PARAM_SET of an unknown name also a STATUSTEXT. Names are matched without regard
to case; the replies carry the canonical (upper-case) name.

:data:`TRACKER_PARAMETERS` is the table the controller hands its ground-station server
(:class:`link.gcs.GroundStationServer`), which speaks the parameter protocol.
"""

from __future__ import annotations

import dataclasses
import math

from base.errors import ConfigError
from link.gcs import ParameterTable, ParamSpec
from tracking.params import COMPENSATIONS, JUMP_RULES, TrackerParams

PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("HT_KP", "kp", "1/s^2", "position gain kp (= c)"),
    ParamSpec("HT_KV", "kv", "1/s", "velocity gain kv (= a c / b)"),
    ParamSpec("HT_B", "b", "", "b of P = [[a, -b], [-b, c]] (16), 0 < b < kv"),
    ParamSpec("HT_KSAT", "K", "m/s^2", "saturation level K, 0 < K < g"),
    ParamSpec("HT_K", "k", "", "attitude gain k"),
    ParamSpec("HT_GAMMA", "Gamma", "1/s", "rate gain: Gamma = x I (read: mean of diagonal)"),
    ParamSpec("HT_DELTA", "delta", "", "hysteresis delta of (13), 0 < delta < 4k"),
    ParamSpec("HT_JUMP_RULE", "jump_rule", "", "0 paper (rule A), 1 measured (rule B)"),
    ParamSpec("HT_RATE_HZ", "rate_hz", "Hz", "controller rate (read-only)", read_only=True),
    ParamSpec("HT_COMP", "compensation", "", "sampled-data compensation: 0 none, 1 predictive"),
)
"""The parameter table, in ``param_index`` order."""

_PARAM_BY_NAME = {spec.name: (i, spec) for i, spec in enumerate(PARAMS)}
_JUMP_RULE_NAMES = {code: name for name, code in JUMP_RULES.items()}
_COMPENSATION_NAMES = {code: name for name, code in COMPENSATIONS.items()}
_CODED = {
    "jump_rule": (JUMP_RULES, _JUMP_RULE_NAMES),
    "compensation": (COMPENSATIONS, _COMPENSATION_NAMES),
}
"""The parameters whose value is a name, sent as its code."""


def param_value_of(params: TrackerParams, spec: ParamSpec) -> float:
    """The value of parameter ``spec`` in ``params`` (float64; the wire rounds it to float32)."""
    if spec.field == "Gamma":
        G = params.Gamma
        return (G[0][0] + G[1][1] + G[2][2]) / 3.0
    if spec.field in _CODED:
        return float(_CODED[spec.field][0][getattr(params, spec.field)])
    return float(getattr(params, spec.field))


def params_with(params: TrackerParams, spec: ParamSpec, value: float) -> TrackerParams:
    """``params`` with parameter ``spec`` set to ``value``, validated.

    Raises
    ------
    ConfigError
        ``value`` is not finite, not a jump rule code, or the new parameters are invalid; the
        message names the TOML key (``tracker.<field>``).
    """
    key = f"tracker.{spec.field}"
    if not math.isfinite(value):
        raise ConfigError(key, f"must be a finite number, got {value!r}")
    if spec.field == "Gamma":
        gamma = ((value, 0.0, 0.0), (0.0, value, 0.0), (0.0, 0.0, value))
        return dataclasses.replace(params, Gamma=gamma)
    if spec.field in _CODED:
        names = _CODED[spec.field][1]
        codes = ", ".join(f"{c} ({n})" for c, n in sorted(names.items()))
        if value not in names:
            raise ConfigError(key, f"must be one of {codes}, got {value:g}")
        return dataclasses.replace(params, **{spec.field: names[int(value)]})
    return dataclasses.replace(params, **{spec.field: value})


TRACKER_PARAMETERS: ParameterTable[TrackerParams] = ParameterTable(
    PARAMS, param_value_of, params_with, key_prefix="tracker."
)
"""The ``HT_*`` parameters of :class:`~tracking.params.TrackerParams`."""
