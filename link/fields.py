"""Field checks and float32 rounding shared by the message modules of the link."""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np
from pymavlink.dialects.v20 import common as ml

from base._jit import kernel
from link.rejections import WireError

_UINT64_MAX = 2**64 - 1
_UINT32_MASK = 0xFFFFFFFF

# --- float32 helpers --------------------------------------------------------------------------


def to_f32(values: Sequence[float], packer: struct.Struct, what: str) -> tuple[float, ...]:
    """``values`` rounded to binary32 exactly as pymavlink's ``struct`` format ``f`` does."""
    try:
        out: tuple[float, ...] = packer.unpack(packer.pack(*values))
    except OverflowError:
        raise WireError(f"{what}: a value exceeds the float32 range") from None
    if not all(map(math.isfinite, out)):
        raise WireError(f"{what}: non-finite value", "nonfinite")
    return out


def _f32_bytes(values: Sequence[float], packer: struct.Struct, what: str) -> bytes:
    """``values`` packed as binary32 (what :func:`to_f32` rounds to), checked the same way."""
    try:
        data: bytes = packer.pack(*values)
    except OverflowError:
        raise WireError(f"{what}: a value exceeds the float32 range") from None
    if not all(map(math.isfinite, packer.unpack(data))):
        raise WireError(f"{what}: non-finite value")
    return data


def check_time_usec(time_usec: int) -> int:
    if not 0 <= time_usec <= _UINT64_MAX:
        raise WireError(f"time_usec out of uint64 range: {time_usec!r}")
    return int(time_usec)


def _ms(time_boot_ms: int) -> int:
    """``time_boot_ms`` wraps at 2^32 ms (49.7 days), as MAVLink's uint32 does."""
    return int(time_boot_ms) & _UINT32_MASK


def check_finite(values: Sequence[float], what: str) -> None:
    if not all(map(math.isfinite, values)):
        raise WireError(f"{what}: non-finite value", "nonfinite")


def check_bound(values: Sequence[float], bound: float, what: str) -> None:
    """Refuse (``out_of_range``) a component beyond ``bound``; call after :func:`check_finite`."""
    if not max(map(abs, values)) <= bound:
        raise WireError(f"{what} beyond {bound:g}: {tuple(values)!r}", "out_of_range")


@kernel
def f32(x: float) -> float:
    """``x`` rounded to binary32 (round to nearest even, as ``struct`` format ``f``)."""
    return np.float64(np.float32(x))  # float64: numba types float() of a float32 as float32


def wire_order_index(cls: type[ml.MAVLink_message], name: str) -> int:
    """Where field ``name`` starts in ``cls.unpacker``'s tuple (pymavlink's own tables:
    ``lengths`` follow the wire order ``ordered_fieldnames``)."""
    return sum(cls.lengths[: cls.ordered_fieldnames.index(name)])
