"""The fault campaign (`fuzzy-impedance faults`): statuses by their stated rules, the
table relative to the fault-free run, the files."""

import json
import subprocess
import sys

import pandas as pd
import pytest

from fuzzy_impedance import campaign, scenario


def _row(**kw):
    r = {"status": "completed", "contact_lost_s": 0.0, "force_rms_error_N": 1.0,
         "force_rms_after_recovery_N": 1.0, "torque_saturated_s": 0.0, "speed_limited_s": 0.0,
         "recovered": True, "time_to_recover_s": 0.0, "contact_breaks": 0}
    r.update(kw)
    return r


@pytest.mark.parametrize("row, expected", [
    (_row(), "survived"),
    (_row(force_rms_after_recovery_N=2.9, force_rms_error_N=5.0), "survived"),
    (_row(force_rms_after_recovery_N=3.1), "degraded"),
    (_row(contact_lost_s=0.4, time_to_recover_s=0.4, contact_breaks=1), "survived"),  # regained
    (_row(contact_lost_s=0.1, time_to_recover_s=0.05, contact_breaks=3), "degraded"),  # bouncing
    (_row(torque_saturated_s=0.002), "degraded"),
    (_row(speed_limited_s=0.002), "degraded"),
    (_row(contact_lost_s=0.6, time_to_recover_s=0.6), "contact lost"),
    (_row(contact_lost_s=0.1, time_to_recover_s=0.1, recovered=False), "contact lost"),
    (_row(status="diverged", contact_lost_s=2.0), "diverged"),
    (_row(status="failed"), "not run"),
])
def test_status_rules(row, expected):
    assert campaign.status(row, _row()) == expected


def test_every_case_is_a_valid_scenario():
    base = scenario.default()
    for name, faults in campaign.cases().items():
        scenario.load(None, [("faults", faults)], base=base.data)  # raises if not
    assert len(campaign.cases()) == 1 + 2 * len(campaign.FAULTS)


def test_cli_campaign_is_relative_to_the_fault_free_run(tmp_path):
    p = subprocess.run([sys.executable, "-m", "fuzzy_impedance", "faults", "--set", "duration_s=0.5",
                        "--controllers", "fsmc+fac", "--kinds", "force_bias,torque_scale",
                        "--out", "c", "--workers", "1"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    out = tmp_path / "c"
    rows = json.loads((out / "faults.json").read_text())["rows"]
    assert [(r["fault"], r["severity"]) for r in rows] == [
        ("force_bias", "-2 N"), ("force_bias", "+5 N"), ("torque_scale", "0.9"),
        ("torque_scale", "0.7")]
    runs = pd.read_parquet(out / "runs.parquet").set_index("faults")
    clean = runs.loc["none", "force_rms_error_N"]
    for r in rows:
        got = runs.loc[f"{r['fault']}: {r['severity']}", "force_rms_error_N"]
        assert r["force_rms_ratio"] == pytest.approx(got / clean, rel=1e-12)
        assert r["status"] in campaign.STATUSES
    assert len(pd.read_csv(out / "faults.csv")) == 4
    assert (out / "faults_force.png").is_file() and (out / "faults_torque.png").is_file()
    assert "Status rules" in (out / "faults.md").read_text()
    bad = subprocess.run([sys.executable, "-m", "fuzzy_impedance", "faults", "--kinds", "nope"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--kinds 'nope'" in bad.stderr and bad.stderr.count("\n") == 1
