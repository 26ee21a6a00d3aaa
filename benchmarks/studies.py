"""Benchmarks of studies (``fuzzy_impedance.study``): per-run overhead, wall time, scaling.

``bench_studies(sz)`` measures

1. the per-run overhead: one run of a study (``study.run_one``: the sample's scenario
   loaded and validated, built, simulated, its metrics) against the compiled loop
   alone (``res.wall_s``) of the same 10 s run, medians over ``sz["overhead_runs"]``;
2. a whole study from the command line (``fuzzy-impedance study``, a fresh
   process, start-up included): ``sz["study_runs"]`` runs of a
   ``sz["study_duration_s"]`` s scenario, 2 controllers, 2 workers;
3. the speed-up of a pool of 2 workers over a pool of 1 on the same study
   (``study.run`` in this process, kernels already compiled);
4. the same with a Dask ``LocalCluster`` of 1 and of 2 worker processes (full mode);
5. the cost against the number of runs (``sz["study_scaling"]``).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

T_OVERHEAD = 1.25      # a run inside a study costs at most 1.25x the loop alone
T_STUDY_S = 15.0       # a 1,000-run study of a 4 s scenario, 2 controllers, 2 cores
T_POOL_SPEEDUP = 1.7   # 2 workers vs 1
T_DASK_SPEEDUP = 1.6   # a 2-worker LocalCluster vs 1 worker


def _spec(runs, duration_s, seed=1):
    from fuzzy_impedance import study

    return study.parse({"study": {
        "controllers": ["impedance", "fsmc+fac"], "samples": max(1, runs // 2), "seed": seed,
        "set": {"duration_s": float(duration_s)},
        "vary": {"environment.mismatch_deg": {"uniform": [-20, 20]},
                 "plant.seed": {"integers": [1, 100000]}}}})


def _toml(runs, duration_s):
    return (f'[study]\ncontrollers = ["impedance", "fsmc+fac"]\nsamples = {max(1, runs // 2)}\n'
            f'seed = 1\n[study.set]\nduration_s = {float(duration_s)}\n[study.vary]\n'
            '"environment.mismatch_deg" = {uniform = [-20, 20]}\n'
            '"plant.seed" = {integers = [1, 100000]}\n')


def per_run_overhead(n):
    from fuzzy_impedance import scenario
    from fuzzy_impedance.simulate import build, simulate
    from fuzzy_impedance.study import run_one

    base = scenario.default().data
    whole, loop = [], []
    run_one(base, [], "fsmc+fac")  # compiled or loaded from the cache: not timed
    for i in range(n):
        over = [("environment.mismatch_deg", float(i % 20)), ("plant.seed", i + 1)]
        t0 = time.perf_counter()
        run_one(base, over, "fsmc+fac")
        whole.append(time.perf_counter() - t0)
        loop.append(simulate(build(scenario.load(None, over, base=base))).wall_s)
    w, lp = statistics.median(whole), statistics.median(loop)
    return {"runs": n, "duration_s": 10.0, "run_in_study_s": w, "loop_s": lp, "ratio": w / lp}


def cli_study(runs, duration_s, workers=2):
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "s.toml"
        f.write_text(_toml(runs, duration_s))
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "fuzzy_impedance", "study", str(f), "--out",
                            str(Path(tmp) / "out"), "--workers", str(workers)],
                           capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            raise RuntimeError(p.stderr[-2000:])
    return {"runs": runs, "duration_s": float(duration_s), "workers": workers, "wall_s": wall}


def _timed(spec, executor):
    from fuzzy_impedance import study

    t0 = time.perf_counter()
    study.run(spec, executor=executor, progress=False)
    return time.perf_counter() - t0


def pool_speedup(runs, duration_s):
    from fuzzy_impedance.study import LocalPool

    spec = _spec(runs, duration_s, seed=2)
    one = _timed(spec, LocalPool(1))
    two = _timed(spec, LocalPool(2))
    return {"runs": spec.n_runs, "duration_s": float(duration_s), "one_worker_s": one,
            "two_workers_s": two, "speedup": one / two}


def dask_speedup(runs, duration_s):
    from distributed import Client, LocalCluster

    from fuzzy_impedance.study import Dask

    spec = _spec(runs, duration_s, seed=3)
    out = {"runs": spec.n_runs, "duration_s": float(duration_s)}
    for n, key in ((1, "one_worker_s"), (2, "two_workers_s")):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cl, Client(cl) as client:
            out[key] = _timed(spec, Dask(client))
    out["speedup"] = out["one_worker_s"] / out["two_workers_s"]
    return out


def scaling(sizes, duration_s):
    from fuzzy_impedance.study import LocalPool

    rows = []
    for runs in sizes:
        spec = _spec(runs, duration_s, seed=5)
        w = _timed(spec, LocalPool(2))
        rows.append({"runs": spec.n_runs, "wall_s": w, "per_run_s": w / spec.n_runs})
    per = [r["per_run_s"] for r in rows]
    return {"duration_s": float(duration_s), "workers": 2, "rows": rows,
            "per_run_spread": max(per) / min(per)}


def bench_studies(sz):
    out = {"overhead": per_run_overhead(sz["overhead_runs"]),
           "cli_study": cli_study(sz["study_runs"], sz["study_duration_s"]),
           "pool": pool_speedup(sz["speedup_runs"], sz["study_duration_s"]),
           "scaling": scaling(sz["study_scaling"], sz["study_duration_s"])}
    if sz["dask"]:
        try:
            out["dask"] = dask_speedup(sz["speedup_runs"], sz["study_duration_s"])
        except ImportError as exc:
            out["dask"] = f"skipped: {exc}"
    else:
        out["dask"] = "skipped: full mode only (a LocalCluster takes seconds to start)"
    return out


def add_rows(rows, st, quick):
    """The studies' rows of the suite's table (targets checked at full sizes only)."""

    def check(ok):
        return None if quick else ok

    o = st["overhead"]
    rows.add(f"study: one 10 s run (load, validate, build, loop, metrics; med of {o['runs']})",
             o["run_in_study_s"])
    rows.add("  vs the loop alone (res.wall_s)", o["ratio"], unit="x", target="<= 1.25x",
             passed=check(o["ratio"] <= T_OVERHEAD))
    c = st["cli_study"]
    full = c["runs"] == 1000 and c["duration_s"] == 4.0
    rows.add(f"study CLI: {c['runs']} runs x {c['duration_s']:g} s, 2 controllers, "
             f"{c['workers']} workers, start-up incl.", c["wall_s"],
             target="<= 15 s (1,000 runs x 4 s)" if full else None,
             passed=check(c["wall_s"] <= T_STUDY_S) if full else None)
    p = st["pool"]
    rows.add(f"study: local pool, 2 workers vs 1 ({p['runs']} runs)", p["speedup"], unit="x",
             target=">= 1.7x", passed=check(p["speedup"] >= T_POOL_SPEEDUP))
    d = st["dask"]
    if isinstance(d, dict):
        rows.add(f"study: Dask LocalCluster, 2 workers vs 1 ({d['runs']} runs)", d["speedup"],
                 unit="x", target=">= 1.6x", passed=check(d["speedup"] >= T_DASK_SPEEDUP))
    sc = st["scaling"]
    for r in sc["rows"]:
        rows.add(f"  study wall per run at {r['runs']} runs (2 workers)", r["per_run_s"])
    rows.add("  spread of the cost per run across sizes (max/min)", sc["per_run_spread"],
             unit="x")
