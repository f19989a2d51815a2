"""``hytrack sweep``: seeded starts, the grid, the rows against the batch, the files it writes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from base import quat
from base.errors import ConfigError
from hytrack.batch import fly_batch
from hytrack.cli import main
from hytrack.sweep import report
from hytrack.sweep import run as sweep_run
from hytrack.sweep.command import sweep
from hytrack.sweep.run import SCHEMA, fly_task, run
from hytrack.sweep.spec import SweepSpec, Task, noise_seed
from hytrack.sweep.starts import (
    START_KINDS,
    StartDistribution,
    parse_starts,
    reference_start,
    starts,
)
from runtime.config import build

CONFIG = build({}, duration_s=1.0)


def _table(path: Path) -> dict[str, np.ndarray]:
    t = pq.read_table(path)
    return {n: t.column(n).to_numpy(zero_copy_only=False) for n in t.column_names}


def _same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for name in a:
        x, y = a[name], b[name]
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), name
        else:
            assert np.array_equal(x, y), name


def test_a_trial_starts_the_same_whatever_chunk_it_is_drawn_in() -> None:
    dist = StartDistribution()
    x_all, h_all, k_all = starts(7, 0, 300, CONFIG, dist)
    x_mid, h_mid, k_mid = starts(7, 123, 50, CONFIG, dist)
    assert np.array_equal(x_all[123:173], x_mid)
    assert np.array_equal(h_all[123:173], h_mid) and np.array_equal(k_all[123:173], k_mid)
    other, _, _ = starts(8, 0, 300, CONFIG, dist)
    assert not np.array_equal(other, x_all)


def test_the_starts_follow_their_distribution() -> None:
    dist = StartDistribution(share_antipodal=0.2, share_inverted=0.3, spread_rad=0.0)
    x, h, kinds = starts(3, 0, 4000, CONFIG, dist)
    ref = reference_start(CONFIG)
    q_ref = ref[6:10]
    shares = np.bincount(kinds, minlength=3) / len(kinds)
    assert shares == pytest.approx([0.5, 0.2, 0.3], abs=0.03)
    assert np.allclose(np.linalg.norm(x[:, 6:10], axis=1), 1.0, atol=1e-12)
    assert set(np.unique(h)) == {-1.0, 1.0} and abs(h.mean()) < 0.05
    uniform = kinds == 0
    assert np.all(np.abs(x[uniform, 0:3] - ref[0:3]) <= 5.0)
    assert np.all(np.abs(x[uniform, 3:6]) <= 3.0) and np.all(np.abs(x[uniform, 10:13]) <= 6.0)
    # uniform on S^3: each component's mean near zero, its mean square near 1/4
    assert np.abs(x[uniform, 6:10].mean(axis=0)).max() < 0.05
    assert np.mean(x[uniform, 6:10] ** 2, axis=0) == pytest.approx([0.25] * 4, abs=0.02)
    for i in np.flatnonzero(kinds != 0)[:50]:
        q1 = quat.multiply(tuple(x[i, 6:10]), quat.inverse(q_ref))
        assert x[i, 0:6] == pytest.approx(ref[0:6]) and not np.any(x[i, 10:13])
        if START_KINDS[kinds[i]] == "antipodal":
            assert q1[0] == pytest.approx(-1.0, abs=1e-12)  # q = -q_ref
        else:
            assert q1[0] == pytest.approx(0.0, abs=1e-12)  # a half turn: eta1 = 0
            assert quat.rotate(tuple(x[i, 6:10]), (0, 0, 1))[2] < -0.95  # upside down
    fixed = starts(3, 0, 100, CONFIG, StartDistribution(h0=1))[1]
    assert np.all(fixed == 1.0)


def test_q_ref_gives_the_reference_acceleration() -> None:
    ref = reference_start(CONFIG)
    pd_dd = CONFIG.reference.at(0.0)[2]
    up = np.array([pd_dd[0], pd_dd[1], pd_dd[2] + CONFIG.tracker.gravity_m_s2])
    axis = quat.rotate(ref[6:10], (0.0, 0.0, 1.0))
    assert np.allclose(axis, up / np.linalg.norm(up), atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"controllers": ()}, "--controllers"),
        ({"controllers": ("hybrid", "hybrid")}, "--controllers"),
        ({"controllers": ("pid",)}, "tracker.kind"),
        ({"trials": 0}, "--trials"),
        ({"trials": 2**21}, "--trials"),
        ({"noise_levels_rad": (-0.1,)}, "--noise-levels"),
        ({"seed": -1}, "--seed"),
        ({"chunk": 0}, "--chunk"),
        ({"success_position_m": 0.0}, "--success-position"),
        ({"model_mass_factors": ()}, "--model-error-levels"),
        ({"model_mass_factors": (0.0,)}, "--model-error-levels"),
        ({"model_mass_factors": (0.7, 0.7)}, "--model-error-levels"),
    ],
)
def test_a_bad_sweep_is_refused_naming_the_parameter(kwargs: dict, parameter: str) -> None:
    with pytest.raises(ConfigError, match=rf"^{parameter}"):
        SweepSpec(**kwargs)


def test_bad_starts_are_refused_naming_the_key() -> None:
    with pytest.raises(ConfigError, match=r"starts\.share_antipodal"):
        StartDistribution(share_antipodal=1.5)
    with pytest.raises(ConfigError, match=r"share_antipodal \+ starts.share_inverted"):
        StartDistribution(share_antipodal=0.6, share_inverted=0.6)
    with pytest.raises(ConfigError, match="--starts"):
        parse_starts("antipodal=lots")
    with pytest.raises(ConfigError, match="--starts"):
        parse_starts("sideways=1")
    assert parse_starts("antipodal=0.5,h0=-1") == {"share_antipodal": 0.5, "h0": -1}


def test_a_row_is_the_batch_flight_of_its_start() -> None:
    """No second copy of the math: a task's row is :func:`fly_batch` of the same start."""
    spec = SweepSpec(
        controllers=("discontinuous",),
        trials=6,
        noise_levels_rad=(0.01,),
        seed=5,
        overrides={"duration_s": 1.0},
    )
    batch = fly_task(spec, Task(0, "discontinuous", 0.01, 2, 4), threads=1)
    rows = batch.to_pydict()
    config = spec.run_config("discontinuous", 0.01)
    x0s, h0s, _ = starts(5, 2, 4, config, spec.starts)
    seeds = np.array([noise_seed(5, t) for t in range(2, 6)], dtype=float)
    direct = fly_batch(config, x0s, h0s, quantize_wire=True, noise_seeds=seeds)
    assert rows["trial"] == [2, 3, 4, 5]
    assert rows["final_position_error_m"] == list(direct.position_error_m)
    assert rows["switches"] == list(direct.jumps.astype(int))
    assert rows["net_turn_rad"] == list(direct.net_turn_rad)
    assert rows["start_q_w"] == list(x0s[:, 6])
    assert batch.schema.equals(SCHEMA)


def test_each_trial_draws_its_own_noise_and_gusts() -> None:
    for kind, table in (("noise", {"attitude_rad": 0.01}), ("disturbance", {"gust_force_n": 1.0})):
        config = build({}, duration_s=0.2, **{kind: table})
        start = [*reference_start(config)[:6], 1, 0, 0, 0, 0, 0, 0]
        x0s, h0s = np.repeat(np.array([start]), 3, axis=0), np.ones(3)
        name = "noise_seeds" if kind == "noise" else "gust_seeds"
        r = fly_batch(config, x0s, h0s, **{name: np.array([4.0, 4.0, 5.0])})
        assert r.final_state[0].tolist() == r.final_state[1].tolist(), kind
        assert r.final_state[0].tolist() != r.final_state[2].tolist(), kind
        with pytest.raises(ValueError, match=name):
            fly_batch(config, x0s, h0s, **{name: np.array([0.5, 1.0, 2.0])})


def test_the_rows_do_not_depend_on_the_chunks(tmp_path: Path) -> None:
    common = {
        "controllers": ("hybrid", "continuous"),
        "trials": 7,
        "noise_levels_rad": (0.0, 0.01),
        "overrides": {"duration_s": 0.5},
    }
    run(SweepSpec(**common, chunk=7), tmp_path / "a")
    run(SweepSpec(**common, chunk=3), tmp_path / "b", threads=1)
    a, b = _table(tmp_path / "a" / "trials.parquet"), _table(tmp_path / "b" / "trials.parquet")
    _same(a, b)
    assert len(a["trial"]) == 28
    assert list(a["controller"][:7]) == ["hybrid"] * 7 and list(a["trial"][:7]) == list(range(7))
    assert set(a["attitude_noise_rad"][14:]) == {0.01}
    assert not (tmp_path / "a" / "trials.parquet.partial").exists()


def test_the_unwinding_shows_in_the_rows_of_antipodal_starts(tmp_path: Path) -> None:
    """From ``q = -q_ref`` with ``h(0) = +1``, on the reference: the continuous law turns the
    error quaternion a full turn (to ``+1``); the hybrid law jumps and does not."""
    spec = SweepSpec(
        controllers=("hybrid", "continuous"),
        trials=4,
        starts=StartDistribution(share_antipodal=1.0, share_inverted=0.0, h0=1),
        overrides={"duration_s": 8.0},
    )
    run(spec, tmp_path)
    rows = _table(tmp_path / "trials.parquet")
    hybrid, continuous = rows["controller"] == "hybrid", rows["controller"] == "continuous"
    assert np.all(np.degrees(rows["net_turn_rad"][continuous]) > 300.0)
    assert np.all(np.degrees(rows["net_turn_rad"][hybrid]) < 30.0)
    assert np.all(rows["switches"][hybrid] == 1) and np.all(rows["switches"][continuous] == 0)
    assert np.all(rows["height_loss_m"][continuous] > rows["height_loss_m"][hybrid])
    assert np.all(rows["success"])


def test_the_command_writes_rows_summary_claims_figures_and_report(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    code = main(
        ["sweep", "--controllers", "hybrid,geometric", "--trials", "6", "--duration", "1",
         "--noise-levels", "0,0.01", "--out", str(out), "--quiet", "--seed", "3"]
    )  # fmt: skip
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["flights"] == 24 and summary["engine"] == "in-process"
    assert [(c["attitude_noise_rad"], c["controller"]) for c in summary["cells"]] == [
        (0.0, "hybrid"), (0.0, "geometric"), (0.01, "hybrid"), (0.01, "geometric"),
    ]  # fmt: skip
    rows = _table(out / "trials.parquet")
    first = summary["cells"][0]
    mask = (rows["controller"] == "hybrid") & (rows["attitude_noise_rad"] == 0.0)
    assert first["success_rate"] == rows["success"][mask].mean()
    assert first["switches_mean"] == rows["switches"][mask].mean()
    assert first["unwound_share"] is not None
    assert summary["cells"][1]["unwound_share"] is None  # geometric: no quaternion state
    claims = (out / "claims.md").read_text().splitlines()
    assert claims[0] == report.CLAIMS_HEADER and len(claims) == 2 + 4
    page = (out / "report.html").read_text()
    for name in ("success", "settling", "switches", "unwinding"):
        png = out / "figures" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f'src="figures/{name}.png"' in page


def test_a_sweep_over_model_errors_flies_each_model_and_draws_the_failure_boundary(
    tmp_path: Path,
) -> None:
    """``--model-error-levels``: each cell's tracker believes that factor of the vehicle's mass
    (and the inertia of ``--model-error``); the vehicle stays the same."""
    from hytrack.sweep.replay import trial_config

    out = tmp_path / "sweep"
    code = main(
        ["sweep", "--controllers", "hybrid,geometric", "--trials", "4", "--duration", "1",
         "--model-error-levels", "0.7,1", "--model-error", "inertia=1.2", "--out", str(out),
         "--quiet", "--seed", "3"]
    )  # fmt: skip
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [(c["model_mass_factor"], c["controller"]) for c in summary["cells"]] == [
        (0.7, "hybrid"), (0.7, "geometric"), (1.0, "hybrid"), (1.0, "geometric"),
    ]  # fmt: skip
    rows = _table(out / "trials.parquet")
    assert sorted(set(rows["model_mass_factor"])) == [0.7, 1.0]
    light = trial_config(out, 1, "hybrid", 0.0, 0.7)
    assert light.tracker.model_mass_kg == pytest.approx(0.7 * light.vehicle.mass_kg)
    assert light.tracker.model_inertia_kg_m2[0][0] == pytest.approx(
        1.2 * light.vehicle.inertia_kg_m2[0][0]
    )
    assert trial_config(out, 1, "hybrid", 0.0, 1.0).tracker.model_mass_kg == pytest.approx(
        light.vehicle.mass_kg
    )
    mask = (rows["model_mass_factor"] == 0.7) & (rows["controller"] == "geometric")
    assert summary["cells"][1]["success_rate"] == rows["success"][mask].mean()
    assert "| model mass |" in (out / "claims.md").read_text()
    page = (out / "report.html").read_text()
    assert (out / "figures" / "failure_boundary.png").read_bytes()[:4] == b"\x89PNG"
    assert 'src="figures/failure_boundary.png"' in page
    with pytest.raises(ConfigError, match="--model-error-level"):
        trial_config(out, 1, "hybrid", 0.0, 1.3)


def test_the_command_refuses_an_unknown_controller(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "--controllers", "hybrid,pid", "--trials", "2"]) == 2
    assert "--controllers" in capsys.readouterr().err


def test_a_stopped_sweep_leaves_no_finished_file(tmp_path: Path) -> None:
    spec = SweepSpec(trials=8, chunk=2, overrides={"duration_s": 0.2})
    finished: list[int] = []

    def stop(count: int) -> None:
        finished.append(count)
        if len(finished) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run(spec, tmp_path, on_task=stop)
    assert not (tmp_path / "trials.parquet").exists()
    partial = pq.read_table(tmp_path / "trials.parquet.partial")  # what was written: readable
    trials = partial.column("trial").to_pylist()
    assert trials == list(range(len(trials))) and len(trials) in (0, 2, 4)  # whole tasks, in order


def _column(field: pa.Field, trials: np.ndarray) -> pa.Array:
    if field.name == "trial":
        return pa.array(trials, field.type)
    if pa.types.is_string(field.type):
        return pa.array(["x"] * len(trials), field.type)
    return pa.array(np.zeros(len(trials))).cast(field.type)


def _rows(first: int, count: int) -> pa.RecordBatch:
    """``count`` rows of the sweep's schema, trials ``first`` on (the other columns zero)."""
    trials = np.arange(first, first + count)
    return pa.RecordBatch.from_arrays([_column(f, trials) for f in SCHEMA], schema=SCHEMA)


def test_the_rows_are_written_in_task_order_in_row_groups_of_the_set_size(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Parquet keeps each row group's metadata until the footer: a row group per task would
    make a long sweep's memory grow with its trials (hytrack.sweep.run.ROW_GROUP_ROWS)."""
    monkeypatch.setattr(sweep_run, "ROW_GROUP_ROWS", 5)
    writer = sweep_run._OrderedWriter(tmp_path / "trials.parquet")
    for index in (1, 0, 3, 2, 5, 4, 6):  # tasks of 2 rows, finishing out of order
        writer.put(index, _rows(2 * index, 2))
    writer.close(complete=True)
    file = pq.ParquetFile(tmp_path / "trials.parquet")
    assert [file.metadata.row_group(i).num_rows for i in range(file.num_row_groups)] == [6, 6, 2]
    assert file.read().column("trial").to_pylist() == list(range(14))


def test_a_stopped_writer_keeps_every_task_taken_in_order(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sweep_run, "ROW_GROUP_ROWS", 100)
    writer = sweep_run._OrderedWriter(tmp_path / "trials.parquet")
    for index in (0, 1, 3):  # task 2 never came: task 3 waits for it
        writer.put(index, _rows(2 * index, 2))
    writer.close(complete=False)
    assert not (tmp_path / "trials.parquet").exists()
    partial = pq.read_table(tmp_path / "trials.parquet.partial")
    assert partial.column("trial").to_pylist() == [0, 1, 2, 3]


def test_summary_of_an_empty_cell_has_no_figures() -> None:
    cols = {name: np.array([]) for name in report._COLUMNS}
    cell = report.cell_summary(cols, np.array([], dtype=bool))
    assert cell["trials"] == 0 and cell["success_rate"] is None
    assert "| - |" in report.claims_table([{"controller": "x", "attitude_noise_rad": 0.0, **cell}])


def test_sweep_returns_what_it_writes(tmp_path: Path) -> None:
    summary = sweep(SweepSpec(trials=3, overrides={"duration_s": 0.2}), tmp_path, progress=False)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary


def test_a_row_flies_again_from_its_configuration(tmp_path: Path) -> None:
    """``hytrack config --sweep DIR --trial N``: the in-process simulation through the wire of
    that configuration (which a lockstep pair equals) is the row's flight, bit for bit."""
    from hytrack.sweep.replay import trial_config
    from runtime.config import load
    from runtime.sim import simulate
    from tracking.reference import evaluate as reference_at

    spec = SweepSpec(
        controllers=("hybrid", "discontinuous"),
        trials=3,
        noise_levels_rad=(0.0, 0.02),
        seed=9,
        overrides={"duration_s": 1.0, "disturbance": {"gust_force_n": 0.5, "gust_period_s": 0.5}},
    )
    sweep(spec, tmp_path, progress=False)
    rows = _table(tmp_path / "trials.parquet")
    (tmp_path / "trial.toml").write_text(trial_config(tmp_path, 2, "discontinuous", 0.02).to_toml())
    config = load(tmp_path / "trial.toml")
    last: list[float] = []
    switches: list[bool] = []

    def watch(k: int, t: float, d: object) -> None:
        last.append(d.position_error_m)  # type: ignore[attr-defined]
        switches.append(d.jumped)  # type: ignore[attr-defined]

    simulate(config, on_step=watch, quantize_wire=True)
    i = int(np.flatnonzero(
        (rows["trial"] == 2) & (rows["controller"] == "discontinuous")
        & (rows["attitude_noise_rad"] == 0.02)
    )[0])  # fmt: skip
    assert config.noise.seed == rows["noise_seed"][i] and config.tracker.kind == "discontinuous"
    assert config.disturbance.seed == rows["noise_seed"][i]  # the trial's own gusts
    # with noise the row is judged on the true state: the vehicle's at the end
    end = simulate(config, quantize_wire=True)
    pd = reference_at(config.reference.kind, config.reference.coeffs(), config.duration_s)[0]
    true_error = float(np.linalg.norm(np.subtract(end.final_state.p_w, pd)))
    assert true_error == rows["final_position_error_m"][i] and last[-1] != true_error
    assert sum(switches) == rows["switches"][i]
    with pytest.raises(ConfigError, match="--noise-level"):
        trial_config(tmp_path, 2, "discontinuous", 0.5)
    with pytest.raises(ConfigError, match="--controller"):
        trial_config(tmp_path, 2, "geometric")


def test_a_sweep_reads_back_as_it_was_recorded() -> None:
    spec = SweepSpec(
        controllers=("hybrid", "geometric"),
        trials=5,
        noise_levels_rad=(0.0, 0.01),
        starts=StartDistribution(share_antipodal=0.3, h0=-1),
        success_omega_rad_s=0.2,
        overrides={"duration_s": 1.0, "noise": {"rate_rad_s": 0.01}},
    )
    assert SweepSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec


def test_every_run_option_reaches_the_configuration() -> None:
    """``hytrack sweep`` and ``hytrack config --sweep`` take the run options through
    ``RUN_OPTIONS``: an option missing there would be silently ignored."""
    import argparse

    from hytrack.cli import RUN_OPTIONS, _add_run_arguments

    parser = argparse.ArgumentParser()
    _add_run_arguments(parser, controller=False)
    dests = {a.dest for a in parser._actions} - {"help", "config"}
    assert dests == set(RUN_OPTIONS)
