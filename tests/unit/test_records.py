"""base.records: the layouts of flat records, computed from their declarations."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import pytest

from base.records import BOOL, FLOAT, INT, MAT3, VEC3, RecordLayout, floats
from base.vec3 import Mat3, Vec3
from plant.hotstep import CONSTANTS_LAYOUT
from tracking import flat
from tracking.gains import GAINS_LAYOUT


@dataclass(frozen=True, slots=True)
class _Sample:
    h: int
    gap: float
    r: Vec3
    jumped: bool
    spare: float


_SAMPLE = RecordLayout(
    (
        ("h", INT, "-"),
        ("gap", FLOAT, "-"),
        ("r", VEC3, "m"),
        ("jumped", BOOL, "-"),
        ("spare", FLOAT, "s"),
    )
)


def test_offsets_follow_the_declaration_and_sections_nest() -> None:
    outer = RecordLayout((("t", FLOAT, "s"), ("sample", _SAMPLE), ("m", MAT3, "kg m^2")))
    assert outer.width == 1 + 7 + 9
    assert (outer.at("sample"), outer.stop("sample")) == (1, 8)
    assert outer.at("sample.r") == 3 and outer.slice("sample.r") == slice(3, 6)
    assert outer.at("m") == 8 and [f.name for f in outer.fields][:3] == [
        "t",
        "sample.h",
        "sample.gap",
    ]
    with pytest.raises(ValueError, match="twice"):
        RecordLayout((("a", FLOAT, "-"), ("a", FLOAT, "-")))


def test_objects_flatten_and_build_back_exactly() -> None:
    sample = _Sample(-1, 0.25, (1.0, 2.0, 3.0), True, 7.5)
    flat_values = _SAMPLE.flattener(_Sample)(sample)
    assert flat_values == [-1, 0.25, 1.0, 2.0, 3.0, True, 7.5]
    floats_ = [float(v) for v in flat_values]
    assert (
        _SAMPLE.floats_of({n: getattr(sample, n) for n in ("h", "gap", "r", "jumped", "spare")})
        == floats_
    )
    back = _SAMPLE.builder(_Sample)(floats_)
    assert back == sample and type(back.h) is int and type(back.jumped) is bool
    assert _SAMPLE.builder(_Sample, 2)([9.0, 9.0, *floats_]) == sample
    assert _SAMPLE.offsets(_Sample) == _Sample(0, 1, 2, 5, 6)  # type: ignore[arg-type]


def test_a_layout_that_does_not_match_its_class_is_refused() -> None:
    class Named(NamedTuple):
        m: Mat3
        f: tuple[float, float, float, float, float, float]

    RecordLayout((("m", MAT3, "-"), ("f", floats(6), "-"))).check_fields_of(Named)
    with pytest.raises(TypeError, match="not its record layout"):
        RecordLayout((("m", MAT3, "-"), ("f", floats(5), "-"))).check_fields_of(Named)
    with pytest.raises(TypeError, match="not its record layout"):
        RecordLayout((("gap", FLOAT, "-"),)).check_fields_of(_Sample)


def test_the_three_records_keep_their_sizes() -> None:
    assert (flat.STEP_LAYOUT.width, GAINS_LAYOUT.width, CONSTANTS_LAYOUT.width) == (98, 80, 44)
    for layout in (flat.STEP_LAYOUT, GAINS_LAYOUT, CONSTANTS_LAYOUT):
        assert all(f.unit for f in layout.fields)
