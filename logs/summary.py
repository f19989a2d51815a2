"""What a run did, in numbers: the summary ``hytrack review`` prints (and ``hytrack fly``,
``hytrack sim`` after a flight).

:func:`summarize` reduces a log to the quantities of the paper's Section V (errors over time,
jumps, height loss, thrust range) plus the run's parameters; :func:`summarize_file` does it on
a stream of a log file (the statistics its writer kept, when it has them); :func:`format_summary`
prints them. Sources: ``/tracker`` for the errors and ``omega0``, ``/vehicle/state`` and
``/reference`` for the height loss, ``/command`` for the thrust, ``/events/jump`` for the jumps;
for runs of the two-process pair also ``/sitl/timing`` (latency), ``/ctl/timing`` (loop jitter)
and ``/link`` (link and process events).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from logs import schemas
from logs.display import DisplayLog
from logs.logfile import LogInfo, LogInfoError, log_info
from logs.reader import LogData, LogReadError
from logs.runstats import (
    GAP_FACTOR,
    LATE_WINDOW_S,
    OMEGA_THRESHOLDS_RAD_S,
    POSITION_THRESHOLDS_M,
    SERIES_TIMES_S,
    RunStats,
    messages_to_batch,
)
from logs.scan import ScanError, ScanResult, scan

__all__ = [
    "LATE_WINDOW_S",
    "OMEGA_THRESHOLDS_RAD_S",
    "POSITION_THRESHOLDS_M",
    "SERIES_TIMES_S",
    "format_outputs",
    "format_summary",
    "format_topic_stats",
    "settle_time",
    "summarize",
    "summarize_file",
]


def settle_time(t_s: np.ndarray, error: np.ndarray, threshold: float) -> float | None:
    """First logged time after which ``error`` stays below ``threshold`` to the end of the log.

    Parameters
    ----------
    t_s : ndarray, shape (N,)
        Sample times [s], increasing.
    error : ndarray, shape (N,)
        Error samples (any unit, the threshold's).
    threshold : float
        Strict upper bound the error must stay under.

    Returns
    -------
    float or None
        ``t_s[k]`` of the first sample of the final run of samples below the threshold
        (``t_s[0]`` if all are); None if the last sample is not below it or there are none.
    """
    if len(error) == 0:
        return None
    above = np.flatnonzero(error >= threshold)
    if len(above) == 0:
        return float(t_s[0])
    last = int(above[-1])
    if last == len(error) - 1:
        return None
    return float(t_s[last + 1])


def _file_keys(
    path: Path,
    *,
    truncated: bool,
    stop_reason: str | None,
    config: dict[str, Any] | None,
    run_metadata: dict[str, str],
) -> dict[str, Any]:
    meta = dict(run_metadata)
    meta.pop("config_json", None)
    return {
        "file": str(path),
        "truncated": truncated,
        "stop_reason": stop_reason,
        "params": config,
        "versions": meta,
    }


def _ordered(file_keys: dict[str, Any], stats: dict[str, Any]) -> dict[str, Any]:
    """The summary with its keys in the documented order (docs/telemetry.md)."""
    out = {k: file_keys[k] for k in ("file", "truncated", "stop_reason")}
    out["ended_early"] = stats.get("ended_early")
    out["params"], out["versions"] = file_keys["params"], file_keys["versions"]
    out.update({k: v for k, v in stats.items() if k not in out})
    return out


FEED_SLICE_NS = 1_000_000_000
"""A log read whole is fed to :class:`RunStats` a second of every topic at a time."""


def summarize(log: LogData) -> dict[str, Any]:
    """The review summary of a log read whole (JSON-serialisable; see docs/telemetry.md).

    Keys: ``file``, ``truncated``, ``stop_reason``, ``ended_early`` (the log process's ``/log``
    error when the process it logged for died without closing the log, e.g. ``kill -9``: the
    file is complete but the run's telemetry stops there; None otherwise), ``params`` (the
    resolved config from ``config_json``, None if absent), ``versions``, ``t_start_s``,
    ``t_end_s``, ``duration_s``, ``jumps`` (``[{t_s, h_before, h_after, V2_before, V2_after,
    eta1, rule}]``, the first :data:`logs.runstats.MAX_JUMPS_LISTED`), ``jump_count``,
    ``tracker_jump_flags`` (steps with ``/tracker.jump`` set, a cross-check),
    ``position_error_m`` and ``omega_error_rad_s`` (``initial``, ``final``, ``max``,
    ``t_max_s``, ``t_below_0.1``, ``t_below_0.01``: the time after which the error stays below
    the threshold, None if it never settles), ``max_abs_e3_omega0`` [rad/s], ``thrust_n``
    (``min``, ``max`` commanded; ``applied_min``, ``applied_max``; ``saturated_steps``),
    ``height_loss_m`` (max of ``pd_z - p_z``, floored at 0) and ``height_loss_t_s``,
    ``series`` (errors at ``SERIES_TIMES_S`` within the run and at its end, each the logged step
    nearest that time), ``messages`` (count per topic) and ``link_events`` (count per event
    name on ``/link``; empty for a single-process run). Values absent from the log are None.
    Runs of the pair with real-time timing (messages on ``/sitl/timing`` or ``/ctl/timing``) also
    get ``timing``: ``latency_ms`` (``p50``, ``p99``, ``max``, ``count`` of ``latency_s``) and
    ``jitter_ms`` (``p50``, ``p99``, ``max`` of ``|jitter_s|``, ``count``), in ms.

    The numbers are those of :class:`logs.runstats.RunStats`, which the log writer keeps as
    it writes and ``hytrack review`` uses on a stream (:func:`summarize_file`).
    """
    stats = RunStats()
    # in slices of FEED_SLICE_NS, every topic's slice in turn: log-time order, as the writer
    # and the stream feed it (the true errors join topics on time)
    batches = {
        topic: (np.asarray(data.log_time_ns, np.int64), messages_to_batch(topic, data.messages))
        for topic, data in log.topics.items()
        if len(data)
    }
    if batches:
        first = min(int(t[0]) for t, _ in batches.values())
        last = max(int(t[-1]) for t, _ in batches.values())
        for start in range(first, last + 1, FEED_SLICE_NS):
            for topic, (t, values) in batches.items():
                i, j = np.searchsorted(t, [start, start + FEED_SLICE_NS])
                if j > i:
                    stats.feed(topic, t[i:j], values[i:j])
    computed = stats.summary()
    computed.pop("topic_stats")
    keys = _file_keys(
        log.path,
        truncated=log.truncated,
        stop_reason=log.stop_reason,
        config=log.config,
        run_metadata=log.run_metadata,
    )
    summary = _ordered(keys, computed)
    counts = dict.fromkeys(schemas.TOPICS, 0)
    counts.update({topic: len(data) for topic, data in log.topics.items()})
    summary["messages"] = counts
    return summary


def summarize_file(
    path: Path,
    *,
    window_s: tuple[float, float] | None = None,
    info: LogInfo | None = None,
    display: DisplayLog | None = None,
) -> dict[str, Any]:
    """The summary of a log file (keys of :func:`summarize`, plus ``topic_stats``).

    A finished file written with its statistics (``hytrack.summary``) is not read again: its
    summary is the writer's. Otherwise (a ``window_s`` of simulated time [s], a truncated
    file, ``display`` asked for) the file is streamed once, chunk by chunk, into
    :class:`logs.runstats.RunStats` (and ``display``), in constant memory.

    Raises :class:`LogReadError` for a file that cannot be read.
    """
    if info is None:
        info = _info(path)
    keys = _file_keys(
        path,
        truncated=info.truncated,
        stop_reason=info.stop_reason,
        config=info.config,
        run_metadata=info.run_metadata,
    )
    if window_s is None and info.summary is not None and display is None:
        return _ordered(keys, info.summary)
    stats = RunStats()
    result = ScanResult()
    lo = None if window_s is None else round(window_s[0] * 1e9)
    hi = None if window_s is None else round(window_s[1] * 1e9)
    try:
        for batch in scan(path, result, start_ns=lo, end_ns=hi):
            stats.feed(batch.topic, batch.log_time_ns, batch.values)
            if display is not None:
                display.feed(batch.topic, batch.log_time_ns, batch.values)
    except ScanError as e:
        raise LogReadError(str(e)) from None
    except OSError as e:
        raise LogReadError(f"cannot read {path}: {e.strerror or e}") from None
    return _ordered(keys, stats.summary())


def _info(path: Path) -> LogInfo:
    try:
        return log_info(path)
    except LogInfoError as e:
        raise LogReadError(str(e)) from None


# ---------------------------------------------------------------------------------------------
# Text
# ---------------------------------------------------------------------------------------------
def _num(x: Any, fmt: str = ".4g", unit: str = "") -> str:
    if x is None:
        return "-"
    return f"{x:{fmt}}{(' ' + unit) if unit else ''}"


def _settle(stats: dict[str, Any], unit: str) -> str:
    if stats.get("final") is None:
        return "no data"
    parts = []
    for key, value in stats.items():
        if key.startswith("t_below_"):
            thr = key.removeprefix("t_below_")
            when = "never" if value is None else f"after {value:.3f} s"
            parts.append(f"< {thr} {unit} {when}")
    return ", ".join(parts)


def _compensation_text(comp: dict[str, Any]) -> str:
    if comp["mode"] == "none":
        return "none (the law at the measured state, sampled and held)"
    share = comp["full_horizon_share"]
    text = (
        f"predictive: {100 * share:.1f} % of steps at the middle of the hold"
        f" (horizon p50 {_num(comp['horizon_ms']['p50'], '.3f', 'ms')}),"
        f" {comp['shortened_steps']} shortened, {comp['base_point_steps']} at the base point"
    )
    lat = comp["latency_estimate_ms"]
    if lat["max"]:
        text += f"; latency predicted through {_pct_ms(lat)}"
    return text


def _pct_ms(stats: dict[str, Any]) -> str:
    return ", ".join(f"{k} {_num(stats[k], '.3f', 'ms')}" for k in ("p50", "p99", "max"))


def format_outputs(outputs: dict[str, Any]) -> list[str]:
    """Lines naming the files written (``plots``, ``csv``, ``html``) and the ``notes``."""
    lines = []
    for key in ("plots", "csv", "html"):
        if outputs.get(key):
            shown = outputs[key] if isinstance(outputs[key], list) else [outputs[key]]
            lines.append(f"  {key:<12} " + ", ".join(shown))
    lines += [f"  note         {note}" for note in outputs.get("notes", [])]
    return lines


def _unusual_setup(
    tracker: dict[str, Any],
    vehicle: dict[str, Any],
    noise: dict[str, Any] | None,
    disturbance: dict[str, Any] | None = None,
) -> list[str]:
    """What sets a run apart from the paper's set-up: a baseline controller, a named tuning,
    a quad-X vehicle, measurement noise, a disturbance (nothing for the paper's own run)."""
    parts = []
    if tracker.get("kind", "hybrid") != "hybrid":
        parts.append(f"controller {tracker['kind']} (a baseline, tracker.kind)")
    if tracker.get("tuning", "paper") != "paper":
        parts.append(f"tuning {tracker['tuning']}")
    if tracker.get("estimator") == "none":
        parts.append("estimator none (the law with its model as it is)")
    if vehicle.get("actuators") == "quadx":
        lag_ms = 1e3 * float(vehicle.get("motor_time_constant_s", 0.0))
        parts.append(f"quad-X vehicle, {lag_ms:g} ms motors")
    if noise:
        units = (("position_m", "m"), ("velocity_m_s", "m/s"), ("attitude_rad", "rad"),
                 ("rate_rad_s", "rad/s"))  # fmt: skip
        given = [f"{k.split('_')[0]} {noise[k]:g} {u}" for k, u in units if noise.get(k)]
        parts.append(f"noise {', '.join(given)} (seed {noise.get('seed', '?')})")
    if disturbance:
        parts.append(_disturbance_text(disturbance))
    return parts


def _diagonal(J: Any) -> list[float] | None:
    """The diagonal of a 3x3 matrix given as rows (None if it is not one)."""
    if isinstance(J, list) and len(J) == 3 and all(isinstance(r, list) for r in J):
        return [float(J[i][i]) for i in range(3)]
    return None


def _vector(xs: Any, fmt: str = ".4g") -> str:
    return "[" + ", ".join(format(float(x), fmt) for x in xs) + "]"


def _model_text(tracker: dict[str, Any], vehicle: dict[str, Any]) -> str | None:
    """``mass 1.05 kg (x0.7 of the vehicle's 1.5 kg), ...``: the tracker's model where it is
    not the vehicle (``tracker.model_mass_kg``, ``model_inertia_kg_m2``); None where it is."""
    parts = []
    m, m_true = tracker.get("model_mass_kg"), vehicle.get("mass_kg")
    if m is not None and m_true and m != m_true:
        parts.append(f"mass {m:.4g} kg (x{m / m_true:.3g} of the vehicle's {m_true:g} kg)")
    J, J_true = (
        _diagonal(tracker.get("model_inertia_kg_m2")),
        _diagonal(vehicle.get("inertia_kg_m2")),
    )
    if J is not None and J_true is not None and J_true != J:
        factors = [a / b for a, b in zip(J, J_true, strict=True)]
        parts.append(
            f"inertia diag {_vector(J)} kg m^2 (x{_vector(factors, '.3g')} of the vehicle's"
            f" {_vector(J_true)})"
        )
    if not parts:
        return None
    return "the tracker believes " + ", ".join(parts)


def _estimate_text(est: dict[str, Any], params: dict[str, Any]) -> str:
    """Where the estimator settled, against the truth the configuration knows: the vehicle's
    mass and inertia and its constant disturbance (tracking.estimator)."""
    t, v = params.get("tracker", {}), params.get("vehicle", {})
    d = params.get("disturbance") or {}
    m = est["mass_kg"]
    text = f"from t = {est['from_s']:.3f} s: mass {m:.4g} kg (vehicle {v.get('mass_kg', '?')})"
    J_model = _diagonal(t.get("model_inertia_kg_m2")) or _diagonal(v.get("inertia_kg_m2"))
    J_true = _diagonal(v.get("inertia_kg_m2"))
    if J_model is not None and J_true is not None:
        J_est = [a * f for a, f in zip(J_model, est["inertia_factor"], strict=True)]
        text += f", inertia diag {_vector(J_est)} (vehicle {_vector(J_true)})"
    force = [m * a for a in est["accel_w_m_s2"]]
    text += f"; push m a_hat {_vector(force, '.3g')} N (vehicle's force"
    text += f" {_vector(d.get('force_w_n') or [0.0, 0.0, 0.0], '.3g')})"
    if J_model is not None:
        J_est = [a * f for a, f in zip(J_model, est["inertia_factor"], strict=True)]
        torque = [j * a for j, a in zip(J_est, est["alpha_b_rad_s2"], strict=True)]
        text += f", torque J alpha_hat {_vector(torque, '.3g')} N m (vehicle's"
        text += f" {_vector(d.get('torque_b_nm') or [0.0, 0.0, 0.0], '.3g')})"
    return text


def _disturbance_text(d: dict[str, Any]) -> str:
    """``disturbance force [0, 0.5, 0] N (world), gust 0.3 N, 0.005 N m over 2 s (seed 3)``:
    the non-zero parts of a ``[disturbance]`` table."""
    given = []
    for key, name, unit in (("force_w_n", "force", "N (world)"),
                            ("torque_b_nm", "torque", "N m (body)")):  # fmt: skip
        v = d.get(key) or [0.0, 0.0, 0.0]
        if any(v):
            given.append(f"{name} [{', '.join(f'{x:g}' for x in v)}] {unit}")
    gusts = [f"{d[k]:g} {u}" for k, u in (("gust_force_n", "N"), ("gust_torque_nm", "N m"))
             if d.get(k)]  # fmt: skip
    if gusts:
        given.append(f"gust {', '.join(gusts)} over {d.get('gust_period_s', '?'):g} s")
    return f"disturbance {', '.join(given)} (seed {d.get('seed', '?')})"


def _noisy(params: dict[str, Any]) -> bool:
    noise = params.get("noise") or {}
    return any(noise.get(k) for k in ("position_m", "velocity_m_s", "attitude_rad", "rate_rad_s"))


def _truth_lines(
    truth: dict[str, Any], params: dict[str, Any], duration_s: float | None = None
) -> list[str]:
    """The true errors (a noisy run: the errors above are of what the tracker measured) and
    the late root mean squares of the body rate and the torque: what the noise costs."""
    lines = []
    pe, we = truth.get("position_error_m"), truth.get("omega_error_rad_s")
    if pe and we and pe.get("late_max") is not None and _noisy(params):
        lines.append(
            f"  true         (/sitl/ground_truth) |p - pd| max {_num(pe['max'], unit='m')}, final"
            f" {_num(pe['final'], unit='m')}; {_settle(pe, 'm')}"
        )
        lines.append(
            f"  true late    from t = {_num(pe['late_from_s'], '.3f')} s: |p - pd| "
            f"{_num(pe['late_max'], unit='m')}, |w - w0| {_num(we['late_max'], unit='rad/s')}"
        )
    if truth.get("torque_rms_nm") is not None:
        rate = truth.get("rate_rms_true_rad_s")
        measured = truth.get("rate_rms_measured_rad_s")
        body = (
            f"body rate {_num(rate, unit='rad/s')} (measured {_num(measured, unit='rad/s')})"
            if rate is not None
            else f"body rate {_num(measured, unit='rad/s')} (measured)"
        )
        window = LATE_WINDOW_S
        if duration_s is not None and duration_s < window:  # a log shorter than the window
            window = duration_s
        lines.append(
            f"  late rms     over the last {window:g} s: {body}, commanded torque"
            f" {_num(truth['torque_rms_nm'], unit='N m')}"
        )
    return lines


def format_summary(summary: dict[str, Any], *, topics: bool = False) -> str:
    """A readable multi-line text of a :func:`summarize` result.

    With ``topics``, the per-topic statistics table (``summary["topic_stats"]``) follows.
    """
    params = summary.get("params")
    lines = _header_lines(summary)
    lines += _jump_lines(summary["jumps"])
    lines += _error_lines(summary, params or {})
    lines += _flight_lines(summary)
    lines += format_outputs(summary)
    if topics and summary.get("topic_stats"):
        lines.append("  topics")
        lines.append(format_topic_stats(summary["topic_stats"]))
    return "\n".join(lines)


def _header_lines(summary: dict[str, Any]) -> list[str]:
    """The file, the run's span and state, the selection, the versions and the setup."""
    lines: list[str] = [f"hytrack review: {summary.get('file', '?')}"]
    if summary["truncated"]:
        state = "TRUNCATED: " + str(summary.get("stop_reason"))
    elif summary.get("ended_early"):
        state = "ENDED EARLY (truncated run, complete file): " + str(summary["ended_early"])
    else:
        state = "complete"
    lines.append(
        f"  run          {_num(summary['duration_s'], '.3f', 's')} of simulated time"
        f" (t = {_num(summary['t_start_s'], '.3f')} .. {_num(summary['t_end_s'], '.3f')} s),"
        f" {state}"
    )
    sel = summary.get("selection_s")
    if sel is not None:
        lines.append(
            f"  selection    t in [{sel['from']:g}, {sel['to']:g}] s of the log's"
            f" [{sel['log_t_start_s']:g}, {sel['log_t_end_s']:g}] s (--from/--to): every figure"
            " below is of this window"
        )
    versions = summary.get("versions") or {}
    if versions:
        shown = {k: v for k, v in versions.items() if k != "merged_from"}
        lines.append("  versions     " + ", ".join(f"{k} {v}" for k, v in shown.items()))
    params = summary.get("params")
    if params:
        # The figures a reader compares runs by; --json has the whole configuration.
        t, v = params.get("tracker", {}), params.get("vehicle", {})
        keys = [("kp", t), ("kv", t), ("k", t), ("K", t), ("delta", t), ("jump_rule", t)]
        gains = ", ".join(f"{k} {src[k]}" for k, src in keys if k in src)
        gamma = t.get("Gamma")
        if isinstance(gamma, list) and gamma and isinstance(gamma[0], list):
            gains += f", Gamma diag {[row[i] for i, row in enumerate(gamma)]}"
        lines.append(f"  scenario     {params.get('scenario', '?')}; {gains}")
        lines.append(
            f"  rates        controller {t.get('rate_hz', '?')} Hz, physics"
            f" {v.get('physics_rate_hz', '?')} Hz; mass {v.get('mass_kg', '?')} kg"
        )
        unusual = _unusual_setup(t, v, params.get("noise"), params.get("disturbance"))
        if unusual:
            lines.append("  setup        " + "; ".join(unusual))
        model = _model_text(t, v)
        if model:
            lines.append("  model        " + model)
    else:
        lines.append("  params       (no config_json in the log)")

    return lines


def _jump_lines(jumps: list[dict[str, Any]]) -> list[str]:
    """The jumps of the hybrid logic (the first 20)."""
    lines: list[str] = []
    lines.append(f"  jumps        {len(jumps)}")
    for j in jumps[:20]:
        lines.append(
            f"    t = {_num(j['t_s'], '.4f')} s  h {j['h_before']} -> {j['h_after']}"
            f"  V2 {_num(j['V2_before'])} -> {_num(j['V2_after'])}"
            f"  eta1 {_num(j['eta1'])}  ({j['rule']})"
        )
    if len(jumps) > 20:
        lines.append(f"    ... {len(jumps) - 20} more")

    return lines


def _error_lines(summary: dict[str, Any], params: dict[str, Any]) -> list[str]:
    """The tracking errors (measured, then true), the compensation, the estimate, the rotors."""
    lines: list[str] = []
    pe, we = summary["position_error_m"], summary["omega_error_rad_s"]
    lines.append(
        f"  |p - pd|     initial {_num(pe['initial'], unit='m')}, max {_num(pe['max'], unit='m')}"
        f", final {_num(pe['final'], unit='m')}; {_settle(pe, 'm')}"
    )
    lines.append(
        f"  |w - w0|     initial {_num(we['initial'], unit='rad/s')}, max "
        f"{_num(we['max'], unit='rad/s')}, final {_num(we['final'], unit='rad/s')}; "
        f"{_settle(we, 'rad/s')}"
    )
    if pe.get("late_max") is not None:
        lines.append(
            f"  late max     from t = {_num(pe['late_from_s'], '.3f')} s: |p - pd| "
            f"{_num(pe['late_max'], unit='m')}, |w - w0| {_num(we['late_max'], unit='rad/s')}"
        )
    lines.extend(_truth_lines(summary.get("truth") or {}, params, summary.get("duration_s")))
    comp = summary.get("compensation")
    if comp is not None:
        lines.append("  compensation " + _compensation_text(comp))
    estimate = summary.get("estimate")
    if estimate is not None and params.get("tracker", {}).get("estimator") != "none":
        lines.append("  estimate     " + _estimate_text(estimate, params))
    rotors = summary.get("rotors")
    if rotors:
        shares = ", ".join(f"{100 * x:.1f}" for x in rotors["saturated_share"])
        lines.append(
            f"  rotors       saturated in % of {rotors['periods']} periods: rotors 1-4 {shares};"
            f" mixer gave up yaw {100 * rotors['yaw_reduced_share']:.1f} %, moved thrust"
            f" {100 * rotors['thrust_moved_share']:.1f} %, scaled roll/pitch"
            f" {100 * rotors['roll_pitch_reduced_share']:.1f} %"
        )
    return lines


def _flight_lines(summary: dict[str, Any]) -> list[str]:
    """The paper's e3 claim, thrust, height loss, the errors over time, timing, link events
    and message counts."""
    lines: list[str] = []
    lines.append(f"  max|e3.w0|   {_num(summary['max_abs_e3_omega0'], unit='rad/s')}")
    th = summary["thrust_n"]
    lines.append(
        f"  thrust       commanded {_num(th['min'], unit='N')} .. {_num(th['max'], unit='N')},"
        f" applied {_num(th['applied_min'], unit='N')} .. {_num(th['applied_max'], unit='N')},"
        f" saturated at {th['saturated_steps']} steps"
    )
    when = summary.get("height_loss_t_s")
    lines.append(
        f"  height loss  {_num(summary['height_loss_m'], unit='m')}"
        + ("" if when is None else f" (at t = {when:.3f} s)")
    )
    if summary["series"]:
        lines.append("  errors over time")
        lines.append("       t [s]     |p - pd| [m]   |w - w0| [rad/s]")
        for row in summary["series"]:
            lines.append(
                f"    {row['t_logged_s']:8.3f}   {_num(row['position_error_m'], '12.4e')}"
                f"   {_num(row['omega_error_rad_s'], '12.4e')}"
            )
    timing = summary.get("timing")
    if timing is not None:
        lat, jit = timing["latency_ms"], timing["jitter_ms"]
        lines.append(
            f"  latency      {_pct_ms(lat)} ({lat['count']} commands; state sent -> command"
            " applied, wall time)"
        )
        lines.append(f"  |jitter|     {_pct_ms(jit)} ({jit['count']} controller ticks)")
    events = summary.get("link_events")
    if events:
        lines.append("  link events  " + ", ".join(f"{k} {v}" for k, v in events.items()))
    lines.append("  messages     " + ", ".join(f"{k} {v}" for k, v in summary["messages"].items()))
    return lines


def _cell(x: Any, fmt: str) -> str:
    """``x`` formatted with ``fmt`` (width first, e.g. ``"10.2f"``), or ``-`` at that width."""
    width = int(fmt.split(".")[0])
    return f"{'-':>{width}}" if x is None else f"{x:{fmt}}"


def format_topic_stats(stats: dict[str, dict[str, Any]]) -> str:
    """A fixed-width text table of a summary's ``topic_stats`` (one line per topic; the
    statistics are :class:`logs.runstats.RunStats`')."""
    header = (
        f"  {'topic':<20} {'count':>7} {'rate [Hz]':>10} {'first [s]':>10} {'last [s]':>10}"
        f" {'max gap [s]':>12} {'at [s]':>9} {'gaps > ' + f'{GAP_FACTOR:g}' + 'x median':>17}"
    )
    lines = [header]
    for name, s in stats.items():
        lines.append(
            f"  {name:<20} {s['count']:>7d} {_cell(s['rate_hz'], '10.2f')}"
            f" {_cell(s['first_s'], '10.3f')} {_cell(s['last_s'], '10.3f')}"
            f" {_cell(s['max_gap_s'], '12.4f')} {_cell(s['max_gap_at_s'], '9.3f')}"
            f" {s['gaps']:>17d}"
        )
    return "\n".join(lines)
