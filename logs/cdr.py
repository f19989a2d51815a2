"""ROS 2 CDR encoding of the hytrack numeric topics, derived from their JSON Schemas.

A numeric hytrack topic (every field a number, an integer, a boolean or a fixed-size array of
numbers) is written as a ROS 2 message: MCAP message encoding ``cdr``, schema encoding
``ros2msg``, the schema text generated here from the topic's JSON Schema
(:mod:`logs.schemas`, the one definition of every field, its unit and frame). Foxglove and
PlotJuggler decode such channels without ROS installed; a message is one ``struct.pack`` of
its values (about 1 us, against 10-30 us to format the same floats as JSON), and a batch of
messages decodes as one numpy structured array.

Layout (OMG CDR, little endian, as ROS 2 writes it): the 4-byte encapsulation header
``00 01 00 00`` (CDR_LE), then the fields in schema order, each aligned to its own size
counted from the end of the header (8 for float64; 1 for int8 and bool). Fixed-size arrays
(``float64[3]``) carry no length. Numbers are float64, so every value reads back bit for bit.

Names: ROS 2 wants field names in lower case (``^[a-z](_?[a-z0-9]+)*$``; Foxglove's parser
refuses others), so the ros2msg text names a field in lower case (:attr:`CdrField.ros2_name`:
``/tracker``'s ``V0``, ``V1``, ``V2``, ``T0_n`` are ``v0``, ``v1``, ``v2``, ``t0_n`` in Foxglove
and PlotJuggler); hytrack's own reader, the CSV and the review keep the schema's names (the
paper's symbols). A name that does not lower-case to a valid, distinct ROS 2 name is refused.

Types: JSON ``number`` -> ``float64``; ``integer`` -> ``int8`` when its ``enum`` fits (``h`` = +-1),
``int32`` otherwise; ``boolean`` -> ``bool``; an
``array`` of numbers with ``minItems == maxItems == n`` -> ``float64[n]``.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["ENCAPSULATION", "CdrField", "CdrLayout", "layout_from_schema"]

ENCAPSULATION = b"\x00\x01\x00\x00"
"""CDR little-endian encapsulation header, first 4 bytes of every message."""

_KINDS = {
    # kind: (struct code, alignment [bytes], numpy type)
    "float64": ("d", 8, "<f8"),
    "int8": ("b", 1, "i1"),
    "int32": ("i", 4, "<i4"),
    "bool": ("?", 1, "?"),
}


@dataclass(frozen=True)
class CdrField:
    """One field of a CDR message: ``kind`` is a ROS 2 primitive; ``count`` 0 for a scalar,
    n for a fixed-size array ``kind[n]``."""

    name: str
    kind: str
    count: int = 0
    description: str = ""

    @property
    def width(self) -> int:
        """Values the field holds (1 for a scalar)."""
        return max(self.count, 1)

    @property
    def ros2_name(self) -> str:
        """The field's name in the ros2msg text: lower case (module docstring)."""
        return self.name.lower()


_ROS2_FIELD_NAME = re.compile(r"^[a-z](?:_?[a-z0-9]+)*$")


class CdrLayout:
    """The byte layout of one message type: struct format, numpy dtype and ros2msg text."""

    def __init__(self, fields: Sequence[CdrField], description: str = "") -> None:
        self.fields = tuple(fields)
        self.description = description
        names = [f.ros2_name for f in self.fields]
        bad = [n for n in names if not _ROS2_FIELD_NAME.match(n)]
        if bad or len(set(names)) != len(names):
            raise ValueError(f"field names that are not distinct valid ROS 2 names: {bad or names}")
        fmt = ["<4s"]
        names, formats, offsets = [], [], []
        pos = 0
        for f in self.fields:
            code, align, np_type = _KINDS[f.kind]
            pad = -pos % align
            if pad:
                fmt.append(f"{pad}x")
                pos += pad
            fmt.append(f"{f.width}{code}" if f.count else code)
            names.append(f.name)
            formats.append((np_type, (f.count,)) if f.count else np_type)
            offsets.append(4 + pos)
            pos += f.width * struct.calcsize(code)
        self.struct = struct.Struct("".join(fmt))
        self.size = self.struct.size
        self.dtype = np.dtype(
            {"names": names, "formats": formats, "offsets": offsets, "itemsize": self.size}
        )
        self.width = sum(f.width for f in self.fields)
        """Values a message packs (arrays spread)."""

    def pack(self, values: Sequence[Any]) -> bytes:
        """The message of the flat values (arrays spread, schema order)."""
        return self.struct.pack(ENCAPSULATION, *values)

    def flatten(self, message: Mapping[str, Any]) -> list[Any]:
        """The flat values of a message given as a dict (arrays as sequences).

        Raises ``ValueError`` for a missing or extra key or an array of the wrong length.
        """
        if len(message) != len(self.fields):
            extra = sorted(set(message) - {f.name for f in self.fields})
            if extra:
                raise ValueError(f"unexpected keys {extra}")
        out: list[Any] = []
        for f in self.fields:
            try:
                value = message[f.name]
            except KeyError:
                raise ValueError(f"missing required key {f.name!r}") from None
            if f.count:
                items = list(value)
                if len(items) != f.count:
                    raise ValueError(f"{f.name}: {len(items)} items, expected {f.count}")
                out += items
            else:
                out.append(value)
        return out

    def encode(self, message: Mapping[str, Any]) -> bytes:
        """The CDR bytes of a message given as a dict."""
        try:
            return self.pack(self.flatten(message))
        except struct.error as exc:
            raise TypeError(f"a value does not fit its CDR type: {exc}") from None

    def decode(self, data: bytes) -> dict[str, Any]:
        """The message as a dict (arrays as lists, ``int8`` as int, ``bool`` as bool)."""
        values = self.struct.unpack(data)[1:]
        out: dict[str, Any] = {}
        k = 0
        for f in self.fields:
            if f.count:
                out[f.name] = list(values[k : k + f.count])
            else:
                out[f.name] = values[k]
            k += f.width
        return out

    def ros2msg(self) -> str:
        """The ROS 2 ``.msg`` text of the type (descriptions as comments, in ASCII: ``⊗``
        becomes ``(x)``, any other non-ASCII character ``?``)."""
        lines = [f"# {self.description}"] if self.description else []
        for f in self.fields:
            if f.description:
                lines.append(f"# {f.description}")
            name = f.ros2_name
            lines.append(f"{f.kind}[{f.count}] {name}" if f.count else f"{f.kind} {name}")
        text = "\n".join(lines).replace("⊗", "(x)")
        return text.encode("ascii", "replace").decode() + "\n"


def _field(name: str, prop: Mapping[str, Any]) -> CdrField:
    kind = prop.get("type")
    description = str(prop.get("description", "")).replace("\n", " ")
    if kind == "number":
        return CdrField(name, "float64", 0, description)
    if kind == "boolean":
        return CdrField(name, "bool", 0, description)
    if kind == "integer":
        allowed = prop.get("enum")
        if allowed is not None and all(-128 <= v <= 127 for v in allowed):
            return CdrField(name, "int8", 0, description)
        return CdrField(name, "int32", 0, description)
    if kind == "array":
        n = prop.get("minItems")
        if prop.get("items", {}).get("type") != "number" or n is None or prop.get("maxItems") != n:
            raise ValueError(f"{name}: only fixed-size arrays of numbers map to CDR")
        return CdrField(name, "float64", int(n), description)
    raise ValueError(f"{name}: JSON type {kind!r} has no CDR mapping here")


def layout_from_schema(schema: Mapping[str, Any]) -> CdrLayout:
    """The CDR layout of a closed JSON Schema object of numeric fields (module docstring)."""
    fields = [_field(name, prop) for name, prop in schema["properties"].items()]
    return CdrLayout(fields, str(schema.get("description", "")))


def is_numeric_schema(schema: Mapping[str, Any]) -> bool:
    """True if every field of the schema has a CDR type (strings, say, make a JSON topic)."""
    try:
        for name, prop in schema["properties"].items():
            _field(name, prop)
    except (ValueError, KeyError):
        return False
    return True
