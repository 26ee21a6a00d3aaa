"""Studies: the study file, sampling, executors (serial, local pool, Dask LocalCluster),
resuming, dead workers, the summary, the CLI."""

import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from fuzzy_impedance import study
from fuzzy_impedance.study import execute, summary
from fuzzy_impedance.study.spec import StudyError

QUICK = {"duration_s": 0.3}


def spec_of(vary=None, samples=3, controllers=("impedance", "fsmc+fac"), **extra):
    st = {"controllers": list(controllers), "samples": samples, "seed": 5, "set": dict(QUICK),
          "vary": vary if vary is not None else {"environment.mismatch_deg": {"uniform": [-15, 15]},
                                                 "plant.seed": {"integers": [1, 1000]}}}
    st.update(extra)
    return study.parse({"study": st})


# ---- the study file and its samples -----------------------------------------------------
def test_every_distribution_stays_in_its_support_and_is_reproducible():
    vary = {"environment.mismatch_deg": {"uniform": [-20, 20]},
            "environment.damping_Ns_per_m": {"normal": [10, 30], "bounds": [0, 40]},
            "environment.nominal_stiffness": {"loguniform": [1000, 20000]},
            "plant.seed": {"integers": [3, 7]},
            "environment.friction_mu": {"choice": [0.05, 0.1, 0.2]},
            "task.path_length_m": {"grid": [0.05, 0.1]},
            "environment.stiffness": {"scale": {"uniform": [0.5, 2]}},
            "task.force": {"choice": {"low": [[0, 10]], "high": [[0, 30]]}}}
    spec = spec_of(vary, samples=200)
    assert spec.n_samples == 400 and spec.n_runs == 800
    rows = spec.sample_table()
    lab = pd.DataFrame([r[0] for r in rows])
    assert lab["environment.mismatch_deg"].between(-20, 20).all()
    assert lab["environment.damping_Ns_per_m"].between(0, 40).all()
    assert lab["environment.nominal_stiffness"].between(1000, 20000).all()
    assert set(lab["plant.seed"]) == {3, 4, 5, 6, 7}
    assert set(lab["environment.friction_mu"]) == {0.05, 0.1, 0.2}
    assert set(lab["task.force"]) == {"low", "high"}
    # the grid is the outer loop: the first 200 samples at 0.05, the next at 0.1
    assert (lab["task.path_length_m"][:200] == 0.05).all() and (lab["task.path_length_m"][200:] == 0.1).all()
    # a scale multiplies the schedule's values, not its times
    base = spec.base["environment.stiffness"]
    f = lab["environment.stiffness*scale"][0]
    over = dict(rows[0][1])
    assert over["environment.stiffness"] == [[t, k * f] for t, k in base]
    assert over["task.force"] in ([[0.0, 10.0]], [[0, 10]], [[0, 30]], [[0.0, 30.0]])
    # the same study, the same samples; the log-uniform's median near the geometric mean
    assert spec_of(vary, samples=200).sample_table() == rows
    assert 2500 < lab["environment.nominal_stiffness"].median() < 6500
    # a key's draws do not depend on the other keys
    alone = spec_of({"environment.mismatch_deg": {"uniform": [-20, 20]}}, samples=400)
    mine = [r[0]["environment.mismatch_deg"] for r in alone.sample_table()]
    assert mine == list(lab["environment.mismatch_deg"])


@pytest.mark.parametrize("vary, words", [
    ({"environment.mismatch_deg": {"uniform": [5, 1]}}, ['"environment.mismatch_deg"', "uniform", "low < high"]),
    ({"environment.mismatch_deg": {"uniform": [-90, 0]}}, ["environment.mismatch_deg", "-90", "-60 to 60"]),
    ({"environment.mismatch_deg": {"normal": [0, 5]}}, ["bounds", "(missing)"]),
    ({"environment.mismatch_deg": {"gauss": [0, 5]}}, ["'gauss'", "uniform, normal"]),
    ({"environment.mismatch": {"uniform": [0, 5]}}, ["environment.mismatch", "unknown scenario key"]),
    ({"environment.friction_mu": {"scale": {"uniform": [1, 2]}}}, ["scale", "schedule key"]),
    ({"plant.seed": {"uniform": [1, 5]}}, ["plant.seed", "integer"]),
    ({"controller.name": {"choice": ["fac"]}}, ["study.controllers"]),
    ({"environment.mismatch_deg": 5}, ["environment.mismatch_deg", "one distribution"]),
])
def test_a_bad_vary_entry_is_one_line_naming_it(vary, words):
    with pytest.raises(StudyError) as e:
        spec_of(vary)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("study: ")
    for w in words:
        assert w in msg, (w, msg)


@pytest.mark.parametrize("extra, words", [
    ({"controllers": ["impedance", "nope"]}, ["study.controllers", "'nope'", "fsmc+fac"]),
    ({"samples": 0}, ["study.samples", "1 to 1000000"]),
    ({"reference": "fac"}, ["study.reference", "'fac'"]),
    ({"set": {"duration_s": -1}}, ["duration_s", "-1"]),
    ({"samplez": 3}, ["study.samplez", "unknown key"]),
])
def test_bad_study_keys_are_one_line(extra, words):
    with pytest.raises(StudyError) as e:
        spec_of(**extra)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


# ---- executors: the same table whatever runs it ------------------------------------------
@pytest.fixture(scope="module")
def small():
    spec = spec_of(samples=4)
    return spec, study.run(spec, workers=1, progress=False)


def test_serial_table_has_one_row_per_run_and_the_paired_samples(small):
    spec, df = small
    assert len(df) == spec.n_runs == 8
    assert list(df.columns[:6]) == ["sample", "controller", "environment.mismatch_deg",
                                    "plant.seed", "status", "status_reason"]
    assert (df["status"] == "completed").all()
    # paired: both controllers saw the same scenario
    for _, g in df.groupby("sample"):
        assert g["environment.mismatch_deg"].nunique() == 1
        assert g["perturbation_factors_mass_1"].nunique() == 1
    # each row is the run of that scenario
    from fuzzy_impedance import metrics, scenario
    from fuzzy_impedance.simulate import simulate

    r = df.iloc[3]
    sc = scenario.load(None, [("duration_s", 0.3), ("environment.mismatch_deg", r["environment.mismatch_deg"]),
                              ("plant.seed", int(r["plant.seed"]))])
    m = metrics.compute(simulate(sc, controller=r["controller"]))
    assert m["force_rms_error_N"] == r["force_rms_error_N"]


def test_local_pool_gives_the_same_table_as_serial(small, tmp_path):
    spec, df = small
    pooled = study.run(spec, workers=2, out=tmp_path / "s", progress=False)
    pd.testing.assert_frame_equal(pooled, df)
    back = pd.read_parquet(tmp_path / "s" / "runs.parquet")
    pd.testing.assert_frame_equal(back, df)
    for name in ("runs.csv", "runs.jsonl", "summary.md", "summary.json", "distributions.png",
                 "metrics_vs_keys.png", "failures.png", "study.json"):
        assert (tmp_path / "s" / name).is_file(), name
    assert not (tmp_path / "s" / study.JOURNAL).exists()
    json.loads((tmp_path / "s" / "summary.json").read_text())  # strict JSON


def test_dask_local_cluster_gives_the_same_table(small, tmp_path):
    distributed = pytest.importorskip("distributed")
    spec, df = small
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        got = study.run(spec, executor=client, out=tmp_path / "d", progress=False)
    pd.testing.assert_frame_equal(got, df)
    serial_dir = tmp_path / "serial"
    study.write(spec, df, serial_dir.mkdir() or serial_dir)
    assert (tmp_path / "d" / "runs.parquet").read_bytes() == (serial_dir / "runs.parquet").read_bytes()


class _Interrupting:
    """An executor that is interrupted (as by Ctrl-C) after ``n`` runs."""

    workers = 1

    def __init__(self, n):
        self.n = n

    def run(self, base, tasks):
        for i, row in enumerate(execute.Serial().run(base, tasks)):
            if i == self.n:
                raise KeyboardInterrupt
            yield row


def test_an_interrupted_study_resumes_to_the_same_table(small, tmp_path):
    spec, df = small
    out = tmp_path / "r"
    with pytest.raises(KeyboardInterrupt):
        study.run(spec, executor=_Interrupting(3), out=out, progress=False)
    assert len((out / study.JOURNAL).read_text().splitlines()) == 3
    assert json.loads((out / ".fuzzy-impedance.json").read_text())["status"] == "interrupted"
    with open(out / study.JOURNAL, "a") as fh:  # a line torn by a killed process
        fh.write('{"task": 7, "status": "compl')
    with pytest.raises(study.outputs.OutputError, match="not empty"):
        study.run(spec, workers=1, out=out, progress=False)
    with pytest.raises(study.outputs.OutputError, match="another study"):
        study.run(spec_of(samples=5), workers=1, out=out, resume=True, progress=False)
    again = study.run(spec, workers=2, out=out, resume=True, progress=False)
    pd.testing.assert_frame_equal(again, df)
    lines = (out / "runs.jsonl").read_text().splitlines()
    assert len(lines) == spec.n_runs and all(json.loads(x) for x in lines)


@pytest.mark.parametrize("size", [1, 3])
def test_a_dying_worker_loses_only_its_run(small, tmp_path, monkeypatch, size):
    spec, df = small
    import collections

    monkeypatch.setattr(execute, "batches", lambda tasks, workers: collections.deque(
        tasks[i:i + size] for i in range(0, len(tasks), size)))
    flag = tmp_path / "died-once"
    real = execute.run_one

    def fragile(base, overrides, controller):  # inherited by the forked workers
        seed = dict(overrides).get("plant.seed")
        if controller == "fsmc+fac" and seed == df.loc[5, "plant.seed"]:
            if os.environ.get("FI_TEST_ALWAYS") or not flag.exists():
                flag.touch()
                os._exit(1)
        return real(base, overrides, controller)

    monkeypatch.setattr(execute, "run_one", fragile)
    once = study.run(spec, workers=2, progress=False)
    pd.testing.assert_frame_equal(once, df)  # died once, retried, nothing lost
    monkeypatch.setenv("FI_TEST_ALWAYS", "1")
    always = study.run(spec, workers=2, progress=False)
    assert always.loc[5, "status"] == "failed" and "died twice" in always.loc[5, "status_reason"]
    others = always.drop(index=5)
    assert (others["status"] == "completed").all()
    assert np.array_equal(others["force_rms_error_N"], df.drop(index=5)["force_rms_error_N"])


# ---- the summary --------------------------------------------------------------------------
def test_summary_statistics_and_paired_differences():
    spec = spec_of(samples=50)
    rng = np.random.default_rng(0)
    a = rng.gamma(2.0, 1.0, 50)
    b = a * 0.5
    rows = []
    for i in range(50):
        rows.append({"sample": i, "controller": "impedance", "status": "completed",
                     "force_rms_error_N": a[i], "contact_lost_s": 0.0, "torque_saturated_s": 0.0})
        rows.append({"sample": i, "controller": "fsmc+fac",
                     "status": "diverged" if i < 5 else "completed", "force_rms_error_N": b[i],
                     "contact_lost_s": 0.1 if i == 10 else 0.0,
                     "torque_saturated_s": 0.01 if i in (11, 12) else 0.0})
    s = summary.summarise(spec, pd.DataFrame(rows))
    st = s["per_controller"]["impedance"]["metrics"]["force_rms_error_N"]
    assert st["median"] == pytest.approx(np.median(a)) and st["mean"] == pytest.approx(a.mean())
    assert st["mean_ci95_low"] < a.mean() < st["mean_ci95_high"]
    half = a.std() / np.sqrt(50)
    assert st["mean_ci95_high"] - st["mean_ci95_low"] == pytest.approx(2 * 1.96 * half, rel=0.25)
    fr = s["per_controller"]["fsmc+fac"]["failure_rates"]
    assert fr == {"runs": 50, "completed": 0.9, "diverged": 0.1, "contact_lost": 0.02,
                  "saturated": 0.04, "not_run": 0.0}
    d = s["paired_differences"]["fsmc+fac"]["force_rms_error_N"]
    assert d["pairs"] == 45 and d["better_fraction"] == 1.0
    assert d["mean"] == pytest.approx(np.mean(b[5:] - a[5:]))
    assert "fsmc+fac" in summary.markdown(spec, s)


# ---- the command line ------------------------------------------------------------------
def _cli(args, cwd):
    return subprocess.run([sys.executable, "-m", "fuzzy_impedance", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_cli_study_and_its_errors(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[study]\ncontrollers = ["impedance", "fsmc+fac"]\nsamples = 2\nseed = 1\n'
                 '[study.set]\nduration_s = 0.3\n'
                 '[study.vary]\n"environment.mismatch_deg" = {grid = [-10, 10]}\n')
    p = _cli(["study", str(f), "--out", "o", "--workers", "1"], tmp_path)
    assert p.returncode == 0, p.stderr
    assert "8 runs (8 completed)" in p.stdout and "Paired differences" in p.stdout
    assert len(pd.read_csv(tmp_path / "o" / "runs.csv")) == 8
    again = _cli(["study", str(f), "--out", "o"], tmp_path)
    assert again.returncode == 2 and "--out o: folder is not empty" in again.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text('[study]\nsamples = 2\n[study.vary]\n"environment.mismatch_deg" = {uniform = [0, 99]}\n')
    p = _cli(["study", str(bad)], tmp_path)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr
    assert str(bad) in p.stderr and "environment.mismatch_deg" in p.stderr and "99" in p.stderr
    p = _cli(["study", str(f), "--scheduler", "local:x"], tmp_path)
    assert p.returncode == 2 and "local:N" in p.stderr
    assert not (tmp_path / "runs").exists()  # nothing made for refused input


def test_robustness_is_a_study_preset(tmp_path):
    p = _cli(["robustness", "--angles", "0,10", "--seeds", "2", "--set", "duration_s=0.3",
              "--controllers", "impedance,fsmc+fac", "--out", "rb", "--workers", "2"], tmp_path)
    assert p.returncode == 0, p.stderr
    rows = json.loads((tmp_path / "rb" / "robustness.json").read_text())["rows"]
    assert [(r["mismatch_deg"], r["seed"]) for r in rows] == [(0.0, 2), (10.0, 2)]
    runs = pd.read_parquet(tmp_path / "rb" / "runs.parquet")
    got = runs[(runs["controller"] == "fsmc+fac")]["force_rms_error_N"].tolist()
    assert got == [r["fsmc+fac.force_rms_N"] for r in rows]
    assert (tmp_path / "rb" / "summary.md").is_file() and (tmp_path / "rb" / "robustness.md").is_file()
