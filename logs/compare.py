"""A/B comparison of two runs: ``hytrack review A.mcap B.mcap``.

:func:`compare` puts the figures a control engineer compares runs by side by side (final and
largest ``|p - pd|`` and ``|omega - omega0|``, settling times, jumps, thrust range, height loss,
timing percentiles) with their difference ``B - A``, and lists the configuration keys whose
values differ. :func:`format_compare` prints it as a table.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

__all__ = ["QUANTITIES", "compare", "config_differences", "format_compare", "summary_value"]

#: (name in the table, unit, path into :func:`logs.summary.summarize`'s result).
QUANTITIES: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("duration", "s", ("duration_s",)),
    ("|p - pd| final", "m", ("position_error_m", "final")),
    ("|p - pd| max", "m", ("position_error_m", "max")),
    ("|p - pd| < 0.1 m after", "s", ("position_error_m", "t_below_0.1")),
    ("|p - pd| < 0.01 m after", "s", ("position_error_m", "t_below_0.01")),
    ("|w - w0| final", "rad/s", ("omega_error_rad_s", "final")),
    ("|w - w0| max", "rad/s", ("omega_error_rad_s", "max")),
    ("|w - w0| < 0.1 rad/s after", "s", ("omega_error_rad_s", "t_below_0.1")),
    ("|w - w0| < 0.01 rad/s after", "s", ("omega_error_rad_s", "t_below_0.01")),
    ("|p - pd| max, last 5 s", "m", ("position_error_m", "late_max")),
    ("|w - w0| max, last 5 s", "rad/s", ("omega_error_rad_s", "late_max")),
    ("true |p - pd| final", "m", ("truth", "position_error_m", "final")),
    ("true |p - pd| max", "m", ("truth", "position_error_m", "max")),
    ("true |p - pd| max, last 5 s", "m", ("truth", "position_error_m", "late_max")),
    ("true |w - w0| max, last 5 s", "rad/s", ("truth", "omega_error_rad_s", "late_max")),
    ("true rate rms, last 5 s", "rad/s", ("truth", "rate_rms_true_rad_s")),
    ("measured rate rms, last 5 s", "rad/s", ("truth", "rate_rms_measured_rad_s")),
    ("torque rms, last 5 s", "N m", ("truth", "torque_rms_nm")),
    ("compensation", "", ("compensation", "mode")),
    ("latency predicted p50", "ms", ("compensation", "latency_estimate_ms", "p50")),
    ("jumps", "", ("jump_count",)),
    ("height loss", "m", ("height_loss_m",)),
    ("thrust min", "N", ("thrust_n", "min")),
    ("thrust max", "N", ("thrust_n", "max")),
    ("saturated steps", "", ("thrust_n", "saturated_steps")),
    ("latency p50", "ms", ("timing", "latency_ms", "p50")),
    ("latency p99", "ms", ("timing", "latency_ms", "p99")),
    ("latency max", "ms", ("timing", "latency_ms", "max")),
    ("|jitter| p50", "ms", ("timing", "jitter_ms", "p50")),
    ("|jitter| p99", "ms", ("timing", "jitter_ms", "p99")),
    ("|jitter| max", "ms", ("timing", "jitter_ms", "max")),
)


def summary_value(summary: dict[str, Any], path: tuple[str, ...]) -> Any:
    """The value at ``path`` in a summary (None where absent)."""
    value: Any = summary
    for key in path:
        if not isinstance(value, dict):
            return None
        value = value.get(key)
    return value


def _leaves(value: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """Dotted keys and leaf values of a nested config (lists are leaves)."""
    if isinstance(value, dict):
        for key, sub in value.items():
            yield from _leaves(sub, f"{prefix}.{key}" if prefix else str(key))
    else:
        yield prefix, value


def config_differences(
    params_a: dict[str, Any] | None, params_b: dict[str, Any] | None
) -> list[dict[str, Any]]:
    """``[{key, a, b}]`` for every config key (dotted, e.g. ``tracker.kp``) whose values differ.

    A key present in one config only appears with ``None`` for the other.
    """
    a = dict(_leaves(params_a or {}))
    b = dict(_leaves(params_b or {}))
    keys = list(a) + [k for k in b if k not in a]
    return [{"key": k, "a": a.get(k), "b": b.get(k)} for k in keys if a.get(k) != b.get(k)]


def compare(
    summary_a: dict[str, Any], summary_b: dict[str, Any], label_a: str, label_b: str
) -> dict[str, Any]:
    """The comparison of two :func:`logs.summary.summarize` results (JSON-serialisable).

    Returns
    -------
    dict
        ``labels`` ``[label_a, label_b]``; ``files``; ``quantities``: ``[{name, unit, a, b,
        diff}]`` over :data:`QUANTITIES` with ``diff = b - a`` (None where either is None;
        rows that neither run has, such as timing of lockstep runs or the true errors of runs
        without a ground truth, are left out);
        ``config_differences`` (:func:`config_differences`); ``truncated`` per run.
    """
    rows = []
    for name, unit, path in QUANTITIES:
        a, b = summary_value(summary_a, path), summary_value(summary_b, path)
        if a is None and b is None and path[0] in ("timing", "truth"):
            continue
        numeric = isinstance(a, int | float) and isinstance(b, int | float)
        diff = b - a if numeric else None
        rows.append({"name": name, "unit": unit, "a": a, "b": b, "diff": diff})
    return {
        "labels": [label_a, label_b],
        "files": [summary_a.get("file"), summary_b.get("file")],
        "truncated": [bool(summary_a.get("truncated")), bool(summary_b.get("truncated"))],
        "selection_s": [summary_a.get("selection_s"), summary_b.get("selection_s")],
        "quantities": rows,
        "config_differences": config_differences(summary_a.get("params"), summary_b.get("params")),
    }


def _num(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, int):  # bool too
        return str(x)
    if isinstance(x, float):
        return f"{x:.4g}"
    if isinstance(x, list):
        return "[" + ", ".join(_num(v) for v in x) + "]"
    return str(x)


def format_compare(comparison: dict[str, Any]) -> str:
    """A fixed-width text table of :func:`compare`."""
    la, lb = comparison["labels"]
    width = max(12, len(la), len(lb))
    lines = [f"hytrack review: {la} (A) vs {lb} (B)"]
    for label, truncated in zip(comparison["labels"], comparison["truncated"], strict=True):
        if truncated:
            lines.append(f"  {label} is TRUNCATED (reviewed up to its last complete record)")
    for label, sel in zip(comparison["labels"], comparison["selection_s"], strict=True):
        if sel is not None:
            lines.append(f"  {label}: t in [{sel['from']:g}, {sel['to']:g}] s")
    lines.append(f"  {'quantity':<30} {'unit':<6} {'A':>{width}} {'B':>{width}} {'B - A':>12}")
    for row in comparison["quantities"]:
        lines.append(
            f"  {row['name']:<30} {row['unit']:<6} {_num(row['a']):>{width}}"
            f" {_num(row['b']):>{width}} {_num(row['diff']):>12}"
        )
    diffs = comparison["config_differences"]
    if diffs:
        lines.append(f"  config keys that differ ({len(diffs)})")
        for d in diffs:
            lines.append(f"    {d['key']:<28} A {_num(d['a'])}   B {_num(d['b'])}")
    else:
        lines.append("  config       identical")
    return "\n".join(lines)
