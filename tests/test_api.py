"""The documented Python API: public names, pandas views, notebook display, import cost."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fuzzy_impedance as fi
from fuzzy_impedance import metrics

pd = pytest.importorskip("pandas")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def runs():
    sc = fi.load_scenario(None, ["duration_s=0.3"])
    return {name: fi.simulate(sc, controller=name) for name in ("fsmc+fac", "impedance")}


# ---------------------------------------------------------------------------------------
# public names
# ---------------------------------------------------------------------------------------
def test_all_names_resolve():
    for name in fi.__all__:
        assert getattr(fi, name) is not None, name
    ns = {}
    exec("from fuzzy_impedance import *", ns)
    assert set(fi.__all__) <= set(ns)
    assert fi.load_scenario is fi.scenario.load and fi.default_scenario is fi.scenario.default
    assert fi.robots is fi.robot.names and fi.load_robot is fi.robot.load
    assert fi.build is fi.system.build and fi.metrics is metrics
    assert fi.Controller is fi.controllers.Controller and fi.CONTROLLERS is fi.controllers.CONTROLLERS
    assert issubclass(fi.ScenarioError, ValueError)
    assert "fsmc+fac" in fi.CONTROLLERS and "panda" in fi.robots()
    assert isinstance(fi.__version__, str)
    with pytest.raises(AttributeError):
        fi.no_such_name  # noqa: B018


def test_simulate_is_the_module_and_callable(runs):
    import fuzzy_impedance.simulate as sim_module
    from fuzzy_impedance import simulate
    from fuzzy_impedance.simulate import simulate as sim_function

    assert simulate is sim_module is fi.simulate
    assert callable(simulate) and simulate.CHUNK_STEPS > 0 and simulate.simulate is sim_function
    sc = fi.load_scenario(None, ["duration_s=0.3"])
    assert np.array_equal(fi.simulate(sc).log, runs["fsmc+fac"].log)
    import inspect
    assert "controller" in inspect.signature(fi.simulate).parameters


def _fresh_python(code):
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_import_is_cheap():
    loaded = json.loads(_fresh_python(
        "import sys, json, fuzzy_impedance\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"))
    for heavy in ("matplotlib", "pandas", "numba", "numpy"):
        assert heavy not in loaded, heavy


def test_simulate_submodule_imported_first_stays_callable():
    # the simulator's module imported by another module before anyone touches fi.simulate
    out = _fresh_python(
        "import fuzzy_impedance as fi\n"
        "from fuzzy_impedance.simulate import build\n"
        "from fuzzy_impedance import experiments\n"
        "print(callable(fi.simulate), fi.simulate.build is build)")
    assert out == "True True"


# ---------------------------------------------------------------------------------------
# Result: pandas, repr, HTML
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["fsmc+fac", "impedance"])
def test_to_pandas_is_the_log(runs, name):
    res = runs[name]
    df = res.to_pandas()
    cols = res.columns()
    assert cols[0] == "t [s]"
    assert df.shape == (res.log.shape[0], res.log.shape[1] - 1)
    assert list(df.columns) == cols[1:]
    assert df.index.name == "t"
    assert np.array_equal(df.index.to_numpy(), res.t)
    assert np.array_equal(df.to_numpy(), res.log[:, 1:])
    assert np.array_equal(df["f_n [N]"].to_numpy(), res["f_n"])
    assert np.array_equal(df[["q1 [rad]", "q2 [rad]", "q3 [rad]"]].to_numpy(), res["q"])
    df.iloc[0, 0] = 1e9  # a copy: the result is untouched
    assert res.log[0, 1] != 1e9
    assert ("C11 [-]" in df.columns) == (name == "fsmc+fac")


def test_to_pandas_matches_the_csv(runs, tmp_path):
    res = runs["fsmc+fac"]
    res.to_csv(tmp_path / "ts.csv")
    back = pd.read_csv(tmp_path / "ts.csv", index_col="t [s]")
    df = res.to_pandas()
    assert list(back.columns) == list(df.columns)
    assert np.allclose(back.to_numpy(), df.to_numpy(), rtol=1e-9, atol=1e-12)


def test_repr_and_html(runs):
    res = runs["fsmc+fac"]
    r = repr(res)
    assert len(r) < 200 and "fsmc+fac" in r and "completed" in r and "300/300" in r
    html = res._repr_html_()
    m = metrics.compute(res)
    assert html.startswith("<table") and html.endswith("</table>")
    assert "fsmc+fac" in html and "completed" in html and "300 / 300" in html
    assert f"{m['force_rms_error_N']:.3f}" in html
    assert f"{m['position_rms_error_mm']:.3f}" in html
    assert "force RMS error [N]" in html and "path RMS error [mm]" in html
    assert "<script" not in html and "http" not in html
    assert "impedance" in runs["impedance"]._repr_html_()


def test_repr_html_of_an_empty_run(runs):
    import copy

    res = copy.copy(runs["impedance"])
    res.log = res.log[:0]
    res.status = "interrupted"
    html = res._repr_html_()
    assert "interrupted" in html and "0 / 300" in html
    assert res.to_pandas().shape == (0, res.log.shape[1] - 1)


# ---------------------------------------------------------------------------------------
# metrics as a row
# ---------------------------------------------------------------------------------------
def test_metrics_row(runs):
    res = runs["fsmc+fac"]
    m = metrics.compute(res)
    row = metrics.as_row(res, mismatch_deg=15.0)
    assert row.shape[0] == 1
    cols = list(row.columns)
    assert cols[0] == "mismatch_deg"
    assert "scenario" not in cols and "torque_rms_Nm" not in cols and "final_centres" not in cols
    n = res["tau"].shape[1]
    assert [c for c in cols if c.startswith("torque_rms_Nm")] == [f"torque_rms_Nm_{i}" for i in
                                                                 range(1, n + 1)]
    assert [c for c in cols if c.startswith("final_centres")] == [f"final_centres_C{i}{j}" for i in
                                                                 (1, 2, 3) for j in (1, 2, 3)]
    assert f"perturbation_factors_mass_{n}" in cols and f"perturbation_factors_inertia_{n}" in cols
    for key, value in m.items():
        if key == "scenario":
            continue
        if isinstance(value, list):
            for i, v in enumerate(value):
                assert row[f"{key}_{i + 1}"].iloc[0] == v
        elif isinstance(value, dict):
            continue
        elif value is None:
            assert row[key].iloc[0] is None or pd.isna(row[key].iloc[0])
        else:
            assert row[key].iloc[0] == value, key
    # final_centres_Cij is the CSV's Cij: both the paper's names (Table 3)
    for name in ("C11", "C12", "C32", "C33"):
        assert row[f"final_centres_{name}"].iloc[0] == res.to_pandas()[f"{name} [-]"].iloc[-1]
    # a dict from compute gives the same row; several rows stack
    assert metrics.as_row(m).equals(metrics.as_row(res))
    table = pd.concat([metrics.as_row(r) for r in runs.values()], ignore_index=True)
    assert list(table["controller"]) == list(runs)
    assert table["final_centres_C11"].isna().tolist() == [False, True]  # impedance: no FAC


def test_flatten_keeps_scalars():
    flat = metrics.flatten({"a": 1.0, "v": [1, 2], "d": {"x": [3]}, "scenario": {"k": 1},
                            "s": None, "e": []})
    assert flat == {"a": 1.0, "v_1": 1, "v_2": 2, "d_x_1": 3, "s": None}


# ---------------------------------------------------------------------------------------
# docs/outputs.md defines every metric and every column
# ---------------------------------------------------------------------------------------
def _section(text, heading):
    start = text.index(heading)
    end = text.find("\n## ", start + len(heading))
    return text[start:end if end > 0 else None]


def test_outputs_doc_defines_every_metric_and_column(runs):
    doc = (ROOT / "docs" / "outputs.md").read_text(encoding="utf-8")
    metrics_part = _section(doc, "## `metrics.json`")
    for key in metrics.compute(runs["fsmc+fac"]):
        assert f"| `{key}` |" in metrics_part, key
    csv_part = _section(doc, "## `timeseries.csv`")
    documented = set(re.findall(r"^\| `([A-Za-z_]+?)(?:1|11)?[` ]", csv_part, re.M))
    for name in runs["fsmc+fac"].names():
        assert name in documented or (name == "centres" and "C" in documented), name
    for code in (0, 2, 3, 130, 143):
        assert f"\n| {code} |" in _section(doc, "## Exit status"), code
