"""Run configuration: defaults, TOML round trip, and refusal of bad values by name."""

from __future__ import annotations

from pathlib import Path

import pytest

from base import quat
from base.errors import ConfigError
from runtime.config import build, load


def test_paper_defaults_are_section_v() -> None:
    c = load(None)
    t = c.tracker
    assert (t.kp, t.kv, t.k) == (1.0, 2.0, 2.0)
    assert t.Gamma == ((20.0, 0, 0), (0, 20.0, 0), (0, 0, 20.0))
    assert 0 < t.delta < 4 * t.k
    assert t.rate_hz == 250.0 and c.vehicle.physics_rate_hz == 1000.0 and c.substeps == 4
    assert c.initial.p_w == (2.0, 0.0, 1.0) and c.initial.v_w == (0.0, 0.0, 0.0)
    assert c.initial.omega_b == (0.0, 0.0, 0.0) and c.initial.h == 1
    assert c.initial.q_wb[0] < 0  # -q0(0), q0 taken with eta >= 0
    assert c.duration_s == 20.0 and c.n_steps == 5000


def test_resolved_config_reloads_to_the_same_run(tmp_path: Path) -> None:
    c = load(None, scenario="hover", duration_s=3.0)
    path = tmp_path / "run.toml"
    path.write_text(c.to_toml())
    again = load(path)
    assert again.to_dict() == c.to_dict()


def test_initial_table_overrides_scenario_defaults() -> None:
    c = build({"initial": {"p": [0.0, 0.0, 5.0], "q": "q0", "h": -1}})
    assert c.initial.p_w == (0.0, 0.0, 5.0) and c.initial.h == -1
    assert c.initial.q_wb[0] > 0
    c = build({"initial": {"q": [0.0, 1.0, 0.0, 0.0]}})
    assert c.initial.q_wb == (0.0, 1.0, 0.0, 0.0)
    c = build({"initial": {"q": [0.0, -1.0, 0.0, 0.0]}})
    assert c.initial.q_wb == quat.negate((0.0, 1.0, 0.0, 0.0))  # the sign is kept


BAD = [
    ({"tracker": {"delta": 8.0}}, "tracker.delta"),
    ({"tracker": {"delta": 0.0}}, "tracker.delta"),
    ({"tracker": {"K": 9.81}}, "tracker.K"),
    ({"tracker": {"K": -1.0}}, "tracker.K"),
    ({"tracker": {"kp": 0.0}}, "tracker.kp"),
    ({"tracker": {"b": 2.0}}, "tracker.b"),
    ({"tracker": {"a": 3.0}}, "tracker.a"),
    ({"tracker": {"Gamma": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}}, "tracker.Gamma"),
    ({"tracker": {"Gamma": [1.0, -1.0, 1.0]}}, "tracker.Gamma"),
    ({"tracker": {"jump_rule": "sometimes"}}, "tracker.jump_rule"),
    ({"tracker": {"rate_hz": 0.0}}, "tracker.rate_hz"),
    ({"tracker": {"rate_hz": 300.0}}, "vehicle.physics_rate_hz"),
    ({"tracker": {"rate_hz": 300.0}, "vehicle": {"physics_rate_hz": 3000.0}}, "tracker.rate_hz"),
    ({"tracker": {"gain": 1.0}}, "tracker.gain"),
    ({"vehicle": {"mass_kg": -1.5}}, "vehicle.mass_kg"),
    ({"vehicle": {"inertia_kg_m2": [1.0, -1.0, 1.0]}}, "vehicle.inertia_kg_m2"),
    ({"vehicle": {"gravity_m_s2": 3.0}}, "tracker.K"),  # K = 5 breaks Assumption 2
    ({"reference": {"kind": "spiral"}}, "reference.kind"),
    ({"reference": {"nu0_rad_s": -0.9}}, "reference.nu0_rad_s"),
    ({"initial": {"q": [1.0, 1.0, 0.0, 0.0]}}, "initial.q"),
    ({"initial": {"q": "minus q0"}}, "initial.q"),
    ({"initial": {"h": 0}}, "initial.h"),
    ({"initial": {"p": [1.0, 2.0]}}, "initial.p"),
    ({"initial": {"v": [1.0, float("nan"), 0.0]}}, "initial.v"),
    ({"initial": {"spin": 1}}, "initial.spin"),
    ({"initial": {"omega": [2000.0, 0.0, 0.0]}}, "initial.omega"),  # beyond the wire's range
    ({"initial": {"v": [0.0, 0.0, -1e4]}}, "initial.v"),
    ({"initial": {"p_offset": [0.0, 2e6, 0.0]}}, "initial.p_offset"),
    ({"sim": {"duration_s": -1.0}}, "sim.duration_s"),
    ({"scenario": "moon"}, "scenario"),
    ({"trackers": {}}, "config.trackers"),
]


@pytest.mark.parametrize(("table", "parameter"), BAD, ids=[p for _, p in BAD])
def test_bad_values_are_refused_naming_the_parameter(table: dict, parameter: str) -> None:
    with pytest.raises(ConfigError) as info:
        build(table)
    assert str(info.value).startswith(parameter)
    assert info.value.parameter.startswith(parameter)


def test_range_is_in_the_message() -> None:
    with pytest.raises(ConfigError, match=r"\(0, 8\)"):
        build({"tracker": {"delta": 9.0}})
    with pytest.raises(ConfigError, match="Assumption 2"):
        build({"tracker": {"K": 9.9}})


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not found"):
        load(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[tracker\nK = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load(bad)
