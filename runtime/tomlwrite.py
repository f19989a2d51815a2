"""A minimal TOML writer for resolved run configurations (tables of numbers, strings, lists).

The standard library reads TOML (``tomllib``) but does not write it; our configurations are
flat tables, so a few lines do.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        escaped = v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        return f'"{escaped}"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def dumps(config: Mapping[str, Any]) -> str:
    """TOML text for a mapping of scalars and one level of tables."""
    lines: list[str] = []
    for key, value in config.items():
        if not isinstance(value, Mapping):
            lines.append(f"{key} = {_value(value)}")
    for key, value in config.items():
        if isinstance(value, Mapping):
            lines.append("")
            lines.append(f"[{key}]")
            for k, v in value.items():
                if v is None:
                    continue
                lines.append(f"{k} = {_value(v)}")
    return "\n".join(lines).lstrip("\n") + "\n"
