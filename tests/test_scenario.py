"""Scenario loading, validation, overrides and the generated reference."""

import tomllib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzy_impedance import scenario
from fuzzy_impedance.scenario import SCHEMA, ScenarioError

ROOT = Path(__file__).resolve().parents[1]


def test_default_has_the_required_keys():
    sc = scenario.default()
    for key in ["duration_s", "control_rate_hz", "rk4_substeps", "plant.perturbation", "plant.seed",
                "plant.torque_limits", "environment.mismatch_deg", "environment.friction_mu",
                "environment.stiffness", "environment.stiffness_interpolation",
                "task.path_length_m", "task.force", "controller.name"]:
        sc[key]
    assert sc["control_rate_hz"] == 1000.0 and sc["rk4_substeps"] == 1
    assert sc["controller.Md"] == [5.0, 5.0, 5.0] and sc["controller.Kv"] == [50.0, 20.0, 20.0]


def test_toml_round_trip_is_exact():
    sc = scenario.default()
    text = sc.to_toml()
    assert tomllib.loads(text) == sc.to_dict()
    again = scenario.load(None, base=tomllib.loads(text))
    assert again.to_toml() == text


def test_file_and_overrides(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('duration_s = 2.0\n[environment]\nmismatch_deg = 5.0\n')
    sc = scenario.load(f, ["environment.mismatch_deg=20", "environment.stiffness=[[0, 3000], [2, 12000]]",
                           "controller.name=fsmc"])
    assert sc["duration_s"] == 2.0
    assert sc["environment.mismatch_deg"] == 20.0
    assert sc["environment.stiffness"] == [[0.0, 3000.0], [2.0, 12000.0]]
    assert sc["controller.name"] == "fsmc"
    assert sc["environment.friction_mu"] == scenario.default()["environment.friction_mu"]


@pytest.mark.parametrize("override, key", [
    ("environment.stifness=[[0, 1]]", "environment.stifness"),
    ("duration_s=-1", "duration_s"),
    ("duration_s=0", "duration_s"),
    ("control_rate_hz=0", "control_rate_hz"),
    ("rk4_substeps=0", "rk4_substeps"),
    ("rk4_substeps=1.5", "rk4_substeps"),
    ("environment.stiffness=[[0, 0]]", "environment.stiffness"),
    ("environment.stiffness=[[0, -100]]", "environment.stiffness"),
    ("environment.stiffness=[[1, 100], [0, 100]]", "environment.stiffness"),
    ("environment.stiffness=5000", "environment.stiffness"),
    ("environment.stiffness_interpolation=cubic", "environment.stiffness_interpolation"),
    ("plant.perturbation=[1.3, 1.1]", "plant.perturbation"),
    ("plant.torque_limits=1", "plant.torque_limits"),
    ("controller.name=pid", "controller.name"),
    ("controller.Md=[5, 0, 5]", "controller.Md"),
    ("controller.phi=[0.05, 0.05]", "controller.phi"),
    ("controller.Kv=[50, -20, 20]", "controller.Kv"),
    ("controller.fac.flc_scales=[6, 6, 0]", "controller.fac.flc_scales"),
    ("task.path_direction=[0, 0, 1]", "task.path_direction"),
    ("environment.mismatch_deg=90", "environment.mismatch_deg"),
    ("task.force=[[0, -1]]", "task.force"),
])
def test_bad_values_name_the_key(override, key):
    with pytest.raises(ScenarioError) as exc:
        scenario.load(None, [override])
    msg = str(exc.value)
    assert msg.startswith(key + ":") and "\n" not in msg


def test_malformed_and_missing_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("duration_s = = 3\n")
    with pytest.raises(ScenarioError, match="bad.toml: malformed TOML"):
        scenario.load(bad)
    with pytest.raises(ScenarioError, match="nope.toml: cannot read"):
        scenario.load(tmp_path / "nope.toml")
    unknown = tmp_path / "u.toml"
    unknown.write_text("[plant]\nmass_scale = 2\n")
    with pytest.raises(ScenarioError, match="^plant.mass_scale: unknown scenario key"):
        scenario.load(unknown)


@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6))
@settings(max_examples=60, deadline=None)
def test_mismatch_accepted_exactly_in_range(angle):
    if -60 <= angle <= 60:
        assert scenario.load(None, [f"environment.mismatch_deg={angle!r}"])["environment.mismatch_deg"] == angle
    else:
        with pytest.raises(ScenarioError, match="^environment.mismatch_deg"):
            scenario.load(None, [f"environment.mismatch_deg={angle!r}"])


def test_every_key_is_documented_and_docs_are_current():
    text = (ROOT / "docs" / "scenario.md").read_text()
    assert text == scenario.schema_markdown(), "regenerate: fuzzy-impedance scenario --docs > docs/scenario.md"
    for key in SCHEMA:
        assert f"`{key}`" in text
