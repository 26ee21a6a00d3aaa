"""Fingerprint of the default scenario's results, to prove a speed change changed nothing.

    python benchmarks/identity.py before.json   # before the change
    python benchmarks/identity.py after.json    # after it
    diff before.json after.json                 # must print nothing

For every controller: the SHA-256 of the raw log (every signal, every step, bit for
bit) and the metrics without the two timing keys.
"""

import hashlib
import json
import sys

from fuzzy_impedance import metrics, scenario
from fuzzy_impedance.controllers import CONTROLLERS
from fuzzy_impedance.simulate import simulate


def fingerprint():
    out = {}
    for name in CONTROLLERS:
        r = simulate(scenario.default(), controller=name)
        m = metrics.compute(r)
        for k in metrics.TIMING_KEYS:
            m.pop(k)
        out[name] = {"log_sha256": hashlib.sha256(r.log.tobytes()).hexdigest(), "metrics": m}
    return out


if __name__ == "__main__":
    json.dump(fingerprint(), open(sys.argv[1], "w"), indent=1, sort_keys=True)
