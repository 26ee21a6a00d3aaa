"""Fingerprint of the default scenario's results, to prove a change changed nothing.

    python benchmarks/identity.py before.json   # before the change
    python benchmarks/identity.py after.json    # after it
    diff before.json after.json                 # must print nothing
    python benchmarks/identity.py --check       # against identity_reference.json

``identity_reference.json`` was taken with the code before the block redesign
(commit 4c59e09) and regenerated once since, for the paper's five controllers, when
issue 11 made the bumpless start and the dead zone's integral action the defaults
(docs/paper-notes.md); ``tests/test_reference.py`` checks it.

For every registered controller: the SHA-256 of every logged signal (its
columns, every step, bit for bit) and the metrics without the timing keys.
A signal is fingerprinted by name, so a refactor that reorders the log's
columns changes nothing here, and one that changes any value does.
"""

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from fuzzy_impedance import metrics, scenario
from fuzzy_impedance.controllers import CONTROLLERS
from fuzzy_impedance.simulate import simulate

METRIC_KEYS = ("force_rms_error_N", "force_max_error_N", "position_rms_error_mm",
               "position_max_error_mm", "torque_rms_Nm", "max_abs_torque_Nm",
               "chattering_Nm_per_step", "contact_lost_s", "torque_saturated_s")


def fingerprint(controllers=None):
    out = {}
    for name in controllers or CONTROLLERS:
        r = simulate(scenario.default(), controller=name)
        m = metrics.compute(r)
        out[name] = {
            "signals": {s.name: hashlib.sha256(np.ascontiguousarray(r[s.name]).tobytes()).hexdigest()
                        for s in r.signals},
            "metrics": {k: m[k] for k in METRIC_KEYS},
        }
    return out


REFERENCE = Path(__file__).with_name("identity_reference.json")


def differences(reference=None, controllers=None):
    """What differs from the reference fingerprint, as a list of lines (empty: identical).

    A signal the reference has and a controller no longer logs is reported as absent
    only if the controller still has the block that declares it (the pre-redesign
    log carried ``u_fac`` and ``p_learn`` for every controller, zero without an outer
    loop; a controller without the FAC no longer logs them).
    """
    ref = json.loads((reference or REFERENCE).read_text())
    now = fingerprint(controllers or list(ref))
    out = []
    for c, r in ref.items():
        if c not in now:
            continue
        sig = now[c]["signals"]
        for name, h in r["signals"].items():
            if name not in sig:
                if "centres" in sig:
                    out.append(f"{c}: {name} not logged")
            elif sig[name] != h:
                out.append(f"{c}: {name} differs")
        for k, v in r["metrics"].items():
            if now[c]["metrics"][k] != v:
                out.append(f"{c}: metric {k} {now[c]['metrics'][k]!r} != {v!r}")
    return out


if __name__ == "__main__":
    if sys.argv[1:] == ["--check"]:
        diff = differences()
        print("\n".join(diff) or "identical to identity_reference.json")
        sys.exit(1 if diff else 0)
    with open(sys.argv[1], "w") as f:
        json.dump(fingerprint(), f, indent=1, sort_keys=True)
