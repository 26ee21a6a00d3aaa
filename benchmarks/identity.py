"""Fingerprint of the default scenario's results, to prove a change changed nothing.

    python benchmarks/identity.py before.json   # before the change
    python benchmarks/identity.py after.json    # after it
    diff before.json after.json                 # must print nothing
    python benchmarks/identity.py --check       # against identity_reference.json

``identity_reference.json`` was taken with the code before the block redesign
(commit 4c59e09) and regenerated since: once when issue 11 made the bumpless start the
default (docs/paper-notes.md), once when issue 10 added the guards (their four signals,
and the samples below; every value the reference had was unchanged: checked to 1e-9
against the old reference's metrics and bit for bit against the commit before on one
host); ``tests/test_reference.py`` checks it.

For every registered controller: the SHA-256 of every logged signal (its
columns, every step, bit for bit), every 250th row of it (``samples``) and the
metrics without the timing keys. A signal is fingerprinted by name, so a refactor
that reorders the log's columns changes nothing here, and one that changes any value
does.

Bit for bit holds on one machine. Another host can give other last bits: the same
commit (51c179f) measured up to 1e-13 relative differences in the metrics on an AMD EPYC
host against the host that recorded the reference (likely cause, not proven: the C
library's CPU-dependent ``exp``/``sin``/``pow`` variants, which numba calls). ``--check`` therefore passes when every hash is
equal (*identical*) or, failing that, when every sample and metric agrees to
:data:`RTOL` relative (*identical to 1e-9, not bit for bit*), and says which;
``--check --exact`` demands the bits. A change of results is far above 1e-9 (a joint-speed
guard acting for 7 periods of the default impedance run moved its force RMS by 2.5e-5
relative and its peak torque from 124 to 96 N m).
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


SAMPLE_EVERY = 250
RTOL = 1e-9


def fingerprint(controllers=None):
    out = {}
    for name in controllers or CONTROLLERS:
        r = simulate(scenario.default(), controller=name)
        m = metrics.compute(r)
        out[name] = {
            "signals": {s.name: hashlib.sha256(np.ascontiguousarray(r[s.name]).tobytes()).hexdigest()
                        for s in r.signals},
            "samples": {s.name: np.asarray(r[s.name])[::SAMPLE_EVERY].tolist() for s in r.signals},
            "metrics": {k: m[k] for k in METRIC_KEYS},
        }
    return out


def _close(a, b):
    """``a`` and ``b`` (numbers or nested lists) agree to RTOL relative to the larger
    magnitude of ``b`` (so values crossing zero compare at the signal's scale)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        return False
    scale = float(np.max(np.abs(b))) if b.size else 0.0
    return bool(np.all(np.abs(a - b) <= RTOL * scale))


REFERENCE = Path(__file__).with_name("identity_reference.json")


def differences(reference=None, controllers=None, exact=False, bits=None):
    """What differs from the reference fingerprint, as a list of lines (empty: identical,
    bit for bit with ``exact``, else to :data:`RTOL`; ``bits``, a list, receives the
    signals and metrics that differ only in the last bits).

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
                if exact or not _close(now[c]["samples"][name], r["samples"][name]):
                    out.append(f"{c}: {name} differs")
                elif bits is not None:
                    bits.append(f"{c}: {name}")
        for k, v in r["metrics"].items():
            w = now[c]["metrics"][k]
            if w != v:
                if exact or not _close(w, v):
                    out.append(f"{c}: metric {k} {w!r} != {v!r}")
                elif bits is not None:
                    bits.append(f"{c}: metric {k}")
    return out


if __name__ == "__main__":
    if sys.argv[1:2] == ["--check"]:
        last_bits = []
        diff = differences(exact=sys.argv[2:] == ["--exact"], bits=last_bits)
        if diff:
            print("\n".join(diff))
        elif last_bits:
            print(f"identical to identity_reference.json to {RTOL:g} relative, not bit for bit: "
                  f"{len(last_bits)} signals and metrics differ in the last bits (another CPU or "
                  "C library than the reference's)")
        else:
            print("identical to identity_reference.json, bit for bit")
        sys.exit(1 if diff else 0)
    with open(sys.argv[1], "w") as f:
        json.dump(fingerprint(), f, indent=1, sort_keys=True)
