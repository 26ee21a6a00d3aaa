"""Command-line interface: ``fuzzy-impedance run | scenario | reproduce | bench``.

``main()`` only parses, loads the scenario, calls the library, writes files.
Every user error ends with one line on stderr naming the key or file and what
is allowed, and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .scenario import ScenarioError

EXIT_USAGE = 2


class UsageError(Exception):
    """A user error reported as one line with exit status 2."""


def _parser():
    ap = argparse.ArgumentParser(prog="fuzzy-impedance",
                                 description="Fuzzy sliding-mode impedance control with a fuzzy "
                                             "adaptive outer loop on a 3-DOF PUMA 560.")
    sub = ap.add_subparsers(dest="command", required=True)

    def scenario_args(p):
        p.add_argument("scenario", nargs="?", help="scenario TOML file (default: the paper's set-up)")
        p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                       help="override a scenario key, VALUE parsed as TOML (repeatable)")

    r = sub.add_parser("run", help="simulate one scenario, write metrics, time series and plots")
    scenario_args(r)
    r.add_argument("--controller", help="controller name (overrides controller.name)")
    r.add_argument("--out", help="output folder (default: runs/<controller>-N, the next free N)")
    r.add_argument("--overwrite", action="store_true",
                   help="allow writing into a non-empty output folder")

    s = sub.add_parser("scenario", help="print the resolved scenario or its reference")
    scenario_args(s)
    g = s.add_mutually_exclusive_group()
    g.add_argument("--show", action="store_true", help="print the resolved scenario as TOML (default)")
    g.add_argument("--docs", action="store_true", help="print the scenario reference (docs/scenario.md)")

    rp = sub.add_parser("reproduce", help="the paper's section 4 for every controller, with figures")
    scenario_args(rp)
    rp.add_argument("--out", default=None, help="output folder (default: runs/reproduce-N)")
    rp.add_argument("--overwrite", action="store_true")
    rp.add_argument("--duration", type=float, default=None, help="override duration_s")

    rb = sub.add_parser("robustness", help="mismatch angle x plant seed table for the paper's controllers")
    scenario_args(rb)
    rb.add_argument("--angles", default="0,5,10,15,20,25", help="mismatch angles, deg (comma list)")
    rb.add_argument("--seeds", default="1,2,3,4,5", help="plant seeds (comma list)")
    rb.add_argument("--out", default=None, help="output folder (default: runs/robustness-N)")
    rb.add_argument("--overwrite", action="store_true")

    b = sub.add_parser("bench", help="speed benchmarks against the reference tools")
    b.add_argument("--quick", action="store_true", help="tiny sizes (a smoke test)")
    b.add_argument("--out", default=None, help="where to write results.json "
                   "(default: benchmarks/results.json when run from the project root, else ./bench-results.json)")
    return ap


def output_dir(requested, stem, overwrite=False):
    """Create and return the output folder; never silently overwrite results.

    Without ``requested`` the next free ``runs/<stem>-N`` is used. A requested
    folder that already holds files is refused unless ``overwrite``.
    """
    if requested is None:
        base = Path("runs")
        n = 1
        while (base / f"{stem}-{n}").exists():
            n += 1
        path = base / f"{stem}-{n}"
    else:
        path = Path(requested)
        if path.exists() and not path.is_dir():
            raise UsageError(f"--out {path}: exists and is not a folder; allowed: a new or empty folder")
        if path.is_dir() and any(path.iterdir()) and not overwrite:
            raise UsageError(f"--out {path}: folder is not empty; allowed: a new or empty folder, "
                             "or --overwrite")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"--out {path}: cannot write there ({exc.strerror}); allowed: a writable folder") from None
    return path


def _table(rows, cols):
    head = ["controller"] + [c for c, _ in cols]
    body = [[r["controller"]] + [fmt.format(r[c]) for c, fmt in cols] for r in rows]
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    line = lambda cells: "  ".join(c.rjust(w) for c, w in zip(cells, widths))  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(b) for b in body])


SUMMARY_COLS = [("force_rms_error_N", "{:.3f}"), ("force_max_error_N", "{:.2f}"),
                ("position_rms_error_mm", "{:.3f}"), ("position_max_error_mm", "{:.2f}"),
                ("max_abs_torque_Nm", "{:.1f}"), ("contact_lost_s", "{:.3f}"),
                ("torque_saturated_s", "{:.3f}"), ("realtime_factor", "{:.0f}")]


def write_json(path, obj):
    Path(path).write_text(json.dumps(obj, indent=2, sort_keys=False) + "\n")


def cmd_run(args):
    from . import metrics, plots, scenario
    from .simulate import simulate

    overrides = list(args.overrides)
    if args.controller:
        overrides.append(f"controller.name={args.controller}")
    sc = scenario.load(args.scenario, overrides)
    out = output_dir(args.out, sc["controller.name"], args.overwrite)
    res = simulate(sc)
    m = metrics.compute(res)
    write_json(out / "metrics.json", m)
    res.to_csv(out / "timeseries.csv")
    plots.run_figures(res, out)
    print(_table([m], SUMMARY_COLS))
    print(f"wrote {out}/metrics.json, timeseries.csv, force.png, position_error.png, torques.png")
    return 0


def cmd_scenario(args):
    from . import scenario

    if args.docs:
        sys.stdout.write(scenario.schema_markdown())
        return 0
    sys.stdout.write(scenario.load(args.scenario, args.overrides).to_toml())
    return 0


def cmd_reproduce(args):
    from . import reproduce, scenario

    overrides = list(args.overrides)
    if args.duration is not None:
        overrides.append(f"duration_s={args.duration!r}")
    sc = scenario.load(args.scenario, overrides)
    out = output_dir(args.out, "reproduce", args.overwrite)
    rows = reproduce.reproduce(sc, out, progress=sys.stderr.isatty())
    print(_table(rows, SUMMARY_COLS[:-1] + [("chattering_Nm_per_step", "{:.3f}")]))
    print(f"wrote {out}/results.md, results.json and the figures")
    return 0


def _numbers(text, what, kind):
    try:
        return [kind(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--{what} {text!r}: expected a comma-separated list of numbers") from None


def cmd_robustness(args):
    import csv

    from . import experiments, scenario

    angles = _numbers(args.angles, "angles", float)
    seeds = _numbers(args.seeds, "seeds", int)
    sc = scenario.load(args.scenario, args.overrides)
    for a in angles:  # validate every angle before running anything
        scenario.load(None, [f"environment.mismatch_deg={a!r}"], base=sc.data)
    out = output_dir(args.out, "robustness", args.overwrite)
    rows = experiments.robustness(sc, angles, seeds)
    (out / "robustness.md").write_text(experiments.markdown(rows))
    write_json(out / "robustness.json", {"rows": rows, "scenario": sc.to_dict()})
    with open(out / "robustness.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    sys.stdout.write(experiments.markdown(rows))
    print(f"wrote {out}/robustness.md, robustness.csv, robustness.json")
    return 0


def cmd_bench(args):
    try:
        from benchmarks.suite import main as bench_main
    except ImportError:
        raise UsageError("bench: the benchmarks package is not importable; run from the project "
                         "root (python -m benchmarks)") from None
    return bench_main(quick=args.quick, out=args.out)


def main(argv=None):
    args = _parser().parse_args(argv)
    try:
        return {"run": cmd_run, "scenario": cmd_scenario, "reproduce": cmd_reproduce,
                "robustness": cmd_robustness, "bench": cmd_bench}[args.command](args)
    except (ScenarioError, UsageError) as exc:
        print(f"fuzzy-impedance: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("fuzzy-impedance: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
