"""Flat records of float64 slots, each declared once: its fields' names, types and units.

Records cross a boundary as flat floats: the controller's step record
(:data:`tracking.flat.STEP_LAYOUT`: what the log keeps of a step), the tracker's
gains handed to its kernels (:data:`tracking.gains.GAINS_LAYOUT`) and the vehicle's
constants of one lockstep period (:data:`plant.hotstep.CONSTANTS_LAYOUT`). Each is a
:class:`RecordLayout` built from one module-level declaration, a tuple of ``(name, kind,
unit)`` rows (or ``(name, layout)`` for a section that is itself a layout); the offsets, the
widths and the record's size are computed from it at import. Writers and readers take their
offsets from the layout (module-level integers, which numba freezes into a kernel as the
literals they are), never from numbers kept by hand.

Kinds: :data:`FLOAT`, :data:`INT`, :data:`BOOL` (one slot each: float64 holds every int and
bool these records carry exactly), :data:`VEC3`, :data:`QUAT`, :data:`MAT3` (row by row) and
:func:`floats` ``(n)``. Units are SI, written as in the docstrings (``"m/s"``, ``"N m"``,
``"-"`` for none).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from itertools import chain
from operator import attrgetter
from typing import Any, NamedTuple

__all__ = [
    "BOOL",
    "FLOAT",
    "INT",
    "MAT3",
    "QUAT",
    "VEC3",
    "Kind",
    "RecordField",
    "RecordLayout",
    "floats",
]


class Kind(NamedTuple):
    """What a field holds: ``float``, ``int`` or ``bool`` values, ``width`` of them (a
    vector; a 3x3 matrix row by row has ``rows`` 3)."""

    name: str
    width: int = 1
    rows: int = 0


FLOAT = Kind("float")
INT = Kind("int")
BOOL = Kind("bool")
VEC3 = Kind("float", 3)
QUAT = Kind("float", 4)
MAT3 = Kind("float", 9, rows=3)


def floats(n: int) -> Kind:
    """A vector of ``n`` floats."""
    return Kind("float", n)


class RecordField(NamedTuple):
    """One field of a :class:`RecordLayout`: its slots are ``at .. at + width - 1``."""

    name: str
    """Dotted for a field of a section (``"diagnostics.q0_wb"``)."""
    kind: Kind
    unit: str
    at: int

    @property
    def width(self) -> int:
        return self.kind.width

    @property
    def stop(self) -> int:
        return self.at + self.kind.width


Row = tuple[str, Kind, str] | tuple[str, "RecordLayout"]
"""A row of a declaration: ``(name, kind, unit)``, or ``(name, layout)`` for a section."""

_FIELD_TYPES = {"float": FLOAT, "int": INT, "bool": BOOL, "Vec3": VEC3, "Quat": QUAT, "Mat3": MAT3}


def _kind_of(annotation: str, aliases: Mapping[str, Kind] | None = None) -> Kind | None:
    """The kind of a field annotated ``annotation`` (None: no record holds it); ``aliases``
    names the kinds of a module's own type aliases (``Wrench``: four floats, say)."""
    if aliases and annotation in aliases:
        return aliases[annotation]
    if annotation.startswith("tuple[") and annotation.endswith("]"):
        items = [item.strip() for item in annotation[6:-1].split(",")]
        if items and all(item == "float" for item in items):
            return floats(len(items))
    return _FIELD_TYPES.get(annotation)


class RecordLayout:
    """The slots of a flat record, from its declaration (module notes).

    :attr:`fields` lists every leaf field in order with its offset, :attr:`width` is the
    record's size; :meth:`at`, :meth:`stop` and :meth:`slice` name a field's slots, a section's
    too (``"diagnostics"``: all its fields).
    """

    def __init__(self, rows: Sequence[Row]) -> None:
        self.rows = tuple(rows)
        fields: list[RecordField] = []
        spans: dict[str, tuple[int, int]] = {}
        sections: dict[str, RecordLayout] = {}
        at = 0
        for row in self.rows:
            name = row[0]
            if name in spans:
                raise ValueError(f"record field {name!r} declared twice")
            if len(row) == 2:
                section = row[1]
                assert isinstance(section, RecordLayout)
                sections[name] = section
                for f in section.fields:
                    fields.append(RecordField(f"{name}.{f.name}", f.kind, f.unit, at + f.at))
                    spans[f"{name}.{f.name}"] = (at + f.at, at + f.stop)
                spans[name] = (at, at + section.width)
                at += section.width
            else:
                _, kind, unit = row  # type: ignore[misc]
                fields.append(RecordField(name, kind, unit, at))
                spans[name] = (at, at + kind.width)
                at += kind.width
        self.fields = tuple(fields)
        self.width = at
        self._spans = spans
        self._sections = sections

    def at(self, name: str) -> int:
        """The first slot of the field or section ``name``."""
        return self._spans[name][0]

    def stop(self, name: str) -> int:
        """The slot after the field or section ``name``."""
        return self._spans[name][1]

    def slice(self, name: str) -> slice:
        return slice(*self._spans[name])

    def section(self, name: str) -> RecordLayout:
        return self._sections[name]

    def top(self) -> tuple[tuple[str, Kind | None, int, int], ...]:
        """``(name, kind, at, stop)`` of each row of the declaration (kind None for a section)."""
        return tuple(
            (row[0], None if len(row) == 2 else row[1], *self._spans[row[0]])  # type: ignore[misc]
            for row in self.rows
        )

    def check_fields_of(self, cls: type, aliases: Mapping[str, Kind] | None = None) -> None:
        """Raise TypeError unless ``cls`` (a dataclass or a named tuple) has this layout's rows
        as its fields, in order and of the same kinds (``float``, ``int``, ``bool``, ``Vec3``,
        ``Quat``, ``Mat3``, ``tuple[float, ...]`` of n, or a name of ``aliases``)."""
        if dataclasses.is_dataclass(cls):
            declared = [(f.name, str(f.type)) for f in dataclasses.fields(cls)]
        else:
            hints = cls.__annotations__  # a named tuple's, as ForwardRef or str
            declared = [
                (name, getattr(hints[name], "__forward_arg__", str(hints[name])))
                for name in cls._fields  # type: ignore[attr-defined]
            ]
        theirs = [(name, _kind_of(kind, aliases)) for name, kind in declared]
        ours = [(name, kind) for name, kind, _, _ in self.top()]
        if theirs != ours:
            raise TypeError(f"{cls.__name__}'s fields are not its record layout's: {theirs}")

    def floats_of(self, values: Mapping[str, Any]) -> list[float]:
        """The record's floats from each row's value by name: a scalar as ``float``, a vector
        (or a section) spread, a matrix row by row."""
        out: list[float] = []
        for name, kind, at, stop in self.top():
            value = values[name]
            if kind is not None and kind.rows:
                out += (x for row in value for x in row)
            elif kind is None or kind.width > 1:
                out += value
            else:
                out.append(float(value))
            if len(out) != stop:
                raise ValueError(f"{name}: {stop - at} floats expected, got {value!r}")
        return out

    def offsets(self, cls: Callable[..., Any]) -> Any:
        """A ``cls`` whose fields hold their first slots (ints): for a kernel, which reads a
        field as ``a[at.name]`` (numba freezes the global into the literal offsets)."""
        return cls(*(at for _, _, at, _ in self.top()))

    def builder(self, cls: Callable[..., Any], start: int = 0) -> Callable[[Sequence[float]], Any]:
        """``build(floats)``: ``cls`` of the slots ``start ..`` of the floats, a field each row
        (vectors as tuples, ints and bools converted), positionally."""
        ops: list[tuple[int, int, int]] = []  # (op, at, stop): runs of floats sliced at once
        for _, kind, at, stop in self.top():
            if kind is None:
                raise TypeError("a layout with sections builds no single object")
            op = _VECTOR if kind.width > 1 else _SCALARS[kind.name]
            if op == _FLOATS and ops and ops[-1][0] == _FLOATS and ops[-1][2] == at + start:
                ops[-1] = (_FLOATS, ops[-1][1], stop + start)
            else:
                ops.append((op, at + start, stop + start))

        def build(f: Sequence[float]) -> Any:
            values: list[Any] = []
            for op, at, stop in ops:
                if op == _VECTOR:
                    values.append(tuple(f[at:stop]))
                elif op == _FLOATS:
                    values += f[at:stop]
                elif op == _INT:
                    values.append(int(f[at]))
                else:
                    values.append(bool(f[at]))
            return cls(*values)

        return build

    def flattener(self, cls: type) -> Callable[[Any], list[Any]]:
        """``flat(obj)``: the fields of the dataclass ``obj`` (this layout's rows) as one flat
        list, vectors spread (the inverse of :meth:`builder`, ints and bools as they are)."""
        self.check_fields_of(cls)
        groups: list[tuple[bool, list[str]]] = []  # runs of vector fields, of scalar fields
        for name, kind, _, _ in self.top():
            vector = kind is not None and kind.width > 1
            if groups and groups[-1][0] == vector:
                groups[-1][1].append(name)
            else:
                groups.append((vector, [name]))
        steps = [(attrgetter(*names), vector, len(names) > 1) for vector, names in groups]

        def flat(obj: Any) -> list[Any]:
            out: list[Any] = []
            for get, vector, several in steps:
                if not several:
                    if vector:
                        out += get(obj)
                    else:
                        out.append(get(obj))
                elif vector:
                    out += chain.from_iterable(get(obj))
                else:
                    out += get(obj)
            return out

        return flat


_VECTOR, _FLOATS, _INT, _BOOL = range(4)
_SCALARS = {"float": _FLOATS, "int": _INT, "bool": _BOOL}
