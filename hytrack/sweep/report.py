"""A sweep's results for people: ``summary.json``, ``claims.md``, figures and ``report.html``.

Everything here is read back from ``trials.parquet`` one column at a time (the file is the
record; nothing of the flights is kept in memory while they fly). Per cell of the grid
(noise level x model error x controller) the summary gives the success rate, the settling
times' median and 90th percentile, the switches of ``h`` (mean, and the share of trials that
switched more than 10 times), the error quaternion's turn and the share that *unwound*
(turned at least half a turn more than the shortest way to its target:
:data:`UNWOUND_RAD`), and the height lost.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from hytrack.sweep.figures import NO_QUATERNION_STATE
from hytrack.sweep.spec import Cell

UNWOUND_RAD = math.pi
"""A trial *unwound* when its error quaternion turned this much more than the shortest way:
``net turn - initial error angle`` (:attr:`hytrack.batch.BatchResult.net_turn_rad`, on S^3,
less the angle of the error rotation at the start, on SO(3)). A full unwinding from the other
sheet of the double cover is 2 pi more; toward a fixed target the hybrid law's hysteresis
allows at most ``4 asin(delta / 4k)`` (29 deg with the paper's gains: it may head for the
farther sheet while ``|eta1| < delta / 4k``, rule A of :mod:`tracking.hybrid`)."""

_COLUMNS = (
    "controller", "attitude_noise_rad", "model_mass_factor", "start_kind", "success", "escaped",
    "t_to_0_1_m_s",
    "t_to_0_01_m_s", "t_omega_to_0_01_s", "switches", "rotation_travelled_rad", "net_turn_rad",
    "initial_error_angle_rad", "height_loss_m", "peak_thrust_n", "peak_rate_rad_s",
    "late_torque_rms_nm", "late_rate_rms_rad_s",
    "final_position_error_m",
)  # fmt: skip


def load(path: Path) -> dict[str, np.ndarray]:
    """The columns the summary and figures use, as numpy arrays (a file from before the
    model-error dimension reads as the exact model's)."""
    present = set(pq.read_schema(path).names)
    table = pq.read_table(path, columns=[c for c in _COLUMNS if c in present])
    cols = {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}
    cols.setdefault("model_mass_factor", np.ones(table.num_rows))
    return cols


def _quantile(x: np.ndarray, q: float) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.quantile(x, q)) if x.size else None


def _median_of(cols: dict[str, np.ndarray], name: str, mask: np.ndarray) -> float | None:
    """The median of a column over the cell (None for a file from before the column)."""
    return _quantile(cols[name][mask], 0.5) if name in cols else None


def cell_summary(
    cols: dict[str, np.ndarray], mask: np.ndarray, *, quaternion: bool = True
) -> dict[str, Any]:
    """The figures of one cell (module notes); times over the trials that settled. Without a
    ``quaternion`` state (:data:`~hytrack.sweep.figures.NO_QUATERNION_STATE`) there is no
    unwinding to count."""
    n = int(mask.sum())
    sw = cols["switches"][mask]
    turn = cols["net_turn_rad"][mask]
    excess = turn - cols["initial_error_angle_rad"][mask]
    out: dict[str, Any] = {
        "trials": n,
        "success_rate": float(cols["success"][mask].mean()) if n else None,
        "diverged": int(cols["escaped"][mask].sum()),
        "switches_mean": float(sw.mean()) if n else None,
        "switches_max": int(sw.max()) if n else None,
        "share_over_10_switches": float((sw > 10).mean()) if n else None,
        "unwound_share": float((excess > UNWOUND_RAD).mean()) if n and quaternion else None,
        "excess_turn_p90_deg": _deg(_quantile(excess, 0.9)) if quaternion else None,
        "net_turn_median_deg": _deg(_quantile(turn, 0.5)),
        "rotation_travelled_median_deg": _deg(_quantile(cols["rotation_travelled_rad"][mask], 0.5)),
        "height_loss_median_m": _quantile(cols["height_loss_m"][mask], 0.5),
        "height_loss_p90_m": _quantile(cols["height_loss_m"][mask], 0.9),
        "peak_thrust_max_n": float(cols["peak_thrust_n"][mask].max()) if n else None,
        "peak_rate_max_rad_s": float(cols["peak_rate_rad_s"][mask].max()) if n else None,
        "torque_rms_median_nm": _median_of(cols, "late_torque_rms_nm", mask),
        "rate_rms_median_rad_s": _median_of(cols, "late_rate_rms_rad_s", mask),
    }
    for name, key in (
        ("t_to_0_1_m_s", "t_0_1_m"),
        ("t_to_0_01_m_s", "t_0_01_m"),
        ("t_omega_to_0_01_s", "t_omega_0_01"),
    ):
        t = cols[name][mask]
        out[f"{key}_settled_share"] = float(np.isfinite(t).mean()) if n else None
        out[f"{key}_median_s"] = _quantile(t, 0.5)
        out[f"{key}_p90_s"] = _quantile(t, 0.9)
    return out


def _deg(x: float | None) -> float | None:
    return None if x is None else math.degrees(x)


def summarize(cols: dict[str, np.ndarray], cells: list[Cell]) -> list[dict[str, Any]]:
    """One entry per cell, in the grid's order, and per kind of start within it."""
    out = []
    for level, factor, controller in cells:
        mask = (
            (cols["controller"] == controller)
            & (cols["attitude_noise_rad"] == level)
            & (cols["model_mass_factor"] == factor)
        )
        entry = {"controller": controller, "attitude_noise_rad": level, "model_mass_factor": factor}
        quaternion = controller not in NO_QUATERNION_STATE
        entry.update(cell_summary(cols, mask, quaternion=quaternion))
        entry["by_start"] = {
            str(kind): cell_summary(
                cols, mask & (cols["start_kind"] == kind), quaternion=quaternion
            )
            for kind in np.unique(cols["start_kind"][mask])
        }
        upside_down = entry["by_start"].get("inverted")
        entry["switches_mean_upside_down"] = upside_down["switches_mean"] if upside_down else None
        out.append(entry)
    return out


def _fmt(x: float | None, spec: str, unit: str = "") -> str:
    return "-" if x is None else format(x, spec) + unit


CLAIMS_HEADER = (
    "| noise [rad] | controller | success | p within 0.1 m | unwound | excess turn, p90 |"
    " switches, mean | from upside down | > 10 switches | t to 0.1 m, median / p90 |"
    " height lost, p90 | torque rms, median |"
)


def _models(cells: list[dict[str, Any]]) -> bool:
    """Whether the cells fly more than one model error (then the tables say which)."""
    return len({c.get("model_mass_factor", 1.0) for c in cells}) > 1


def claims_table(cells: list[dict[str, Any]]) -> str:
    """The paper's claims as a Markdown table, one row per cell (with the model's mass as a
    factor of the vehicle's where the sweep flew more than one)."""
    models = _models(cells)
    header = (
        CLAIMS_HEADER.replace("| controller |", "| model mass | controller |")
        if models
        else CLAIMS_HEADER
    )
    lines = [header, "|" + " --- |" * (13 if models else 12)]
    for c in cells:
        inverted = c.get("switches_mean_upside_down")
        model = f" x{c['model_mass_factor']:g} |" if models else ""
        lines.append(
            f"| {c['attitude_noise_rad']:g} |{model} {c['controller']}"
            f" | {_fmt(c['success_rate'], '.1%')}"
            f" | {_fmt(c['t_0_1_m_settled_share'], '.1%')}"
            f" | {_fmt(c['unwound_share'], '.1%')}"
            f" | {_fmt(c['excess_turn_p90_deg'], '.0f', ' deg')}"
            f" | {_fmt(c['switches_mean'], '.2f')} | {_fmt(inverted, '.2f')}"
            f" | {_fmt(c['share_over_10_switches'], '.1%')}"
            f" | {_fmt(c['t_0_1_m_median_s'], '.2f')} / {_fmt(c['t_0_1_m_p90_s'], '.2f', ' s')}"
            f" | {_fmt(c['height_loss_p90_m'], '.2f', ' m')}"
            f" | {_fmt(c.get('torque_rms_median_nm'), '.3g', ' N m')} |"
        )
    return "\n".join(lines) + "\n"


def terminal_table(cells: list[dict[str, Any]]) -> str:
    """The claims table narrowed for a terminal (``claims.md`` has every column)."""
    models = _models(cells)
    model_head, model_unit = (f" {'model':>6}", f" {'mass':>6}") if models else ("", "")
    head = (
        f"{'noise':>7}{model_head} {'controller':<14} {'success':>8} {'unwound':>8} {'switches':>9}"
        f" {'(upside down)':>13} {'t 0.1 m':>8} {'height lost':>11} {'torque rms':>11}"
    )
    lines = [head, f"{'[rad]':>7}{model_unit} {'':<14} {'':>8} {'':>8} {'mean':>9} {'':>13}"
             f" {'median':>8} {'p90':>11} {'median':>11}"]  # fmt: skip
    for c in cells:
        inverted = c.get("switches_mean_upside_down")
        model = f" {'x' + format(c['model_mass_factor'], 'g'):>6}" if models else ""
        lines.append(
            f"{c['attitude_noise_rad']:>7g}{model} {c['controller']:<14}"
            f" {_fmt(c['success_rate'], '.1%'):>8} {_fmt(c['unwound_share'], '.1%'):>8}"
            f" {_fmt(c['switches_mean'], '.2f'):>9} {_fmt(inverted, '.2f'):>13}"
            f" {_fmt(c['t_0_1_m_median_s'], '.2f', ' s'):>8}"
            f" {_fmt(c['height_loss_p90_m'], '.2f', ' m'):>11}"
            f" {_fmt(c.get('torque_rms_median_nm'), '.2g', ' N m'):>11}"
        )
    return "\n".join(lines)


def _by_start_table(cells: list[dict[str, Any]]) -> str:
    """The cells of the lowest noise level, split by kind of start (an HTML table)."""
    if not cells:
        return ""
    low = min(c["attitude_noise_rad"] for c in cells)
    exact = min({c.get("model_mass_factor", 1.0) for c in cells}, key=lambda f: (abs(f - 1), f))
    head = "".join(
        f"<th>{h}</th>"
        for h in ("controller", "start", "trials", "success", "unwound", "switches, mean",
                  "t to 0.1 m, median [s]", "height lost, p90 [m]")
    )  # fmt: skip
    rows = []
    for c in cells:
        if c["attitude_noise_rad"] != low or c.get("model_mass_factor", 1.0) != exact:
            continue
        for kind, k in c["by_start"].items():
            values = (
                c["controller"],
                kind,
                str(k["trials"]),
                _fmt(k["success_rate"], ".1%"),
                _fmt(k["unwound_share"], ".1%"),
                _fmt(k["switches_mean"], ".2f"),
                _fmt(k["t_0_1_m_median_s"], ".2f"),
                _fmt(k["height_loss_p90_m"], ".2f"),
            )
            rows.append("<tr>" + "".join(f"<td>{html.escape(v)}</td>" for v in values) + "</tr>")
    return (
        f"<h2>By kind of start (noise {low:g} rad)</h2>"
        f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"
    )


def _omega_rule(spec: dict[str, Any]) -> str:
    w = spec.get("success_omega_rad_s")
    return "" if w is None else f" and |omega - omega0| &lt; {w:g} rad/s"


def write_report(out_dir: Path, summary: dict[str, Any], pngs: list[Path]) -> Path:
    """``report.html``: the claims table, the figures (PNG files beside it) and the sweep."""
    rows = []
    for c in summary["cells"]:
        rows.append(
            "<tr>"
            + "".join(
                f"<td>{html.escape(v)}</td>"
                for v in (
                    f"{c['attitude_noise_rad']:g}",
                    f"x{c.get('model_mass_factor', 1.0):g}",
                    c["controller"],
                    _fmt(c["success_rate"], ".1%"),
                    str(c["diverged"]),
                    _fmt(c["t_0_1_m_settled_share"], ".1%"),
                    _fmt(c["unwound_share"], ".1%"),
                    _fmt(c["excess_turn_p90_deg"], ".0f"),
                    _fmt(c["switches_mean"], ".2f"),
                    _fmt(c["share_over_10_switches"], ".1%"),
                    _fmt(c["t_0_1_m_median_s"], ".2f"),
                    _fmt(c["t_0_01_m_median_s"], ".2f"),
                    _fmt(c["height_loss_p90_m"], ".2f"),
                )
            )
            + "</tr>"
        )
    head = "".join(
        f"<th>{h}</th>"
        for h in (
            "noise [rad]", "model mass", "controller", "success", "diverged", "p within 0.1 m",
            "unwound",
            "excess turn, p90 [deg]", "switches, mean", "&gt; 10 switches",
            "t to 0.1 m, median [s]", "t to 0.01 m, median [s]", "height lost, p90 [m]",
        )
    )  # fmt: skip
    by_start = _by_start_table(summary["cells"])
    figs = "\n".join(
        f'<figure><img src="{html.escape(p.relative_to(out_dir).as_posix())}" '
        f'alt="{html.escape(p.stem)}"></figure>'
        for p in pngs
    )
    spec = html.escape(json.dumps(summary["spec"], indent=2, default=str))
    t = summary["timing"]
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>hytrack sweep</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em; max-width: 72em; color: #222; }}
table {{ border-collapse: collapse; font-size: 0.9em; }}
td, th {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }}
th {{ background: #f3f3f3; }}
figure {{ margin: 1em 0; }} img {{ max-width: 100%; }}
pre {{ background: #f7f7f7; padding: 1em; font-size: 0.8em; overflow-x: auto; }}
</style></head><body>
<h1>Global-convergence sweep</h1>
<p>{summary["flights"]} flights ({summary["spec"]["trials"]} starts x
{len(summary["spec"]["controllers"])} controllers x {len(summary["spec"]["noise_levels_rad"])}
noise levels x {len(summary["spec"].get("model_mass_factors", [1.0]))}
model masses) of {summary["duration_s"]:g} s each, flown {html.escape(summary["engine"])}
with {summary["workers"]} workers in {t["flights_s"]:.1f} s.
Success: the flight did not diverge and ends with |p - pd| &lt;
{summary["spec"]["success_position_m"]:g} m{_omega_rule(summary["spec"])}. Unwound: the error
quaternion turned at least 180 deg more than the shortest way to its target (excess turn:
its net turn on S^3 less the initial error angle). Model mass: the tracker's mass as a factor
of the vehicle's (its estimator on unless the sweep's configuration turns it off).</p>
<table><thead><tr>{head}</tr></thead><tbody>
{"".join(rows)}
</tbody></table>
{by_start}
{figs}
<h2>The sweep</h2><pre>{spec}</pre>
<p>Rows: <code>trials.parquet</code>; figures: <code>summary.json</code>.</p>
</body></html>
"""
    path = out_dir / "report.html"
    path.write_text(page)
    return path
