"""The command line, run as a user would (subprocess)."""

import json
import subprocess
import sys
import tomllib

import pytest


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "fuzzy_impedance.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_run_writes_metrics_timeseries_and_plots(tmp_path):
    out = tmp_path / "run"
    r = cli("run", "--controller", "impedance", "--set", "duration_s=0.5", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "force_rms_error_N" in r.stdout and "impedance" in r.stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["controller"] == "impedance" and m["scenario"]["duration_s"] == 0.5
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]" and "f_n [N]" in header and "tau1 [N m]" in header
    assert len((out / "timeseries.csv").read_text().splitlines()) == 501
    for name in ("force", "position_error", "torques"):
        assert (out / f"{name}.png").stat().st_size > 1000


def test_same_scenario_same_files(tmp_path):
    outs = []
    for i in range(2):
        out = tmp_path / f"r{i}"
        assert cli("run", "--set", "duration_s=0.3", "--out", str(out)).returncode == 0
        outs.append(out)
    a, b = (json.loads((o / "metrics.json").read_text()) for o in outs)
    for k in ("wall_s", "realtime_factor"):
        a.pop(k), b.pop(k)
    assert a == b
    assert (outs[0] / "timeseries.csv").read_bytes() == (outs[1] / "timeseries.csv").read_bytes()


def test_scenario_show_round_trips(tmp_path):
    r = cli("scenario", "--show", "--set", "environment.mismatch_deg=20")
    assert r.returncode == 0
    d = tomllib.loads(r.stdout)
    assert d["environment"]["mismatch_deg"] == 20.0
    f = tmp_path / "s.toml"
    f.write_text(r.stdout)
    assert cli("scenario", str(f)).stdout == r.stdout


@pytest.mark.parametrize("args, needle", [
    (["run", "--set", "environment.stiffness=[[0, -5]]"], "environment.stiffness"),
    (["run", "--set", "bogus.key=1"], "bogus.key"),
    (["run", "--set", "duration_s=0"], "duration_s"),
    (["run", "--set", "control_rate_hz=-5"], "control_rate_hz"),
    (["run", "--set", "controller.Md=[5, 5]"], "controller.Md"),
    (["run", "--set", "task.start=[3.0, 0.0, 0.3]"], "task.start"),
    (["run", "--controller", "pid"], "controller.name"),
    (["run", "missing.toml"], "missing.toml"),
])
def test_bad_input_one_line_exit_2(args, needle, tmp_path):
    r = cli(*args, "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr


def test_malformed_toml(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[plant\nseed = 1\n")
    r = cli("run", str(f), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "bad.toml" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_output_folder_never_overwritten_silently(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "metrics.json").write_text("mine")
    r = cli("run", "--set", "duration_s=0.1", "--out", str(out))
    assert r.returncode == 2 and "not empty" in r.stderr
    assert (out / "metrics.json").read_text() == "mine"
    # a folder that cannot be created (a file is in the way)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = cli("run", "--set", "duration_s=0.1", "--out", str(blocker / "sub"))
    assert r.returncode == 2 and "cannot write" in r.stderr


def test_default_out_picks_a_fresh_folder(tmp_path):
    for _ in range(2):
        assert cli("run", "--set", "duration_s=0.1", cwd=tmp_path).returncode == 0
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["fsmc+fac-1", "fsmc+fac-2"]
