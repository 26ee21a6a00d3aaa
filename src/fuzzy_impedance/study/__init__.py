"""Studies: many runs of sampled scenarios, every controller on the same samples.

:func:`run` returns the runs table (a pandas DataFrame, one row per run: ``sample``,
``controller``, each varied key, ``status``, ``status_reason``, every metric), and,
given a folder, writes it there with the summary and the figures
(:func:`write`). The study file's format is in :mod:`.spec`; ``docs/studies.md`` has a
runnable example (executed by the test suite).

Runs are journalled as they finish (``runs.partial.jsonl`` in the folder, one
strict-JSON line each), so an interrupted study (Ctrl-C, a killed process, a lost
worker) continues with ``resume=True`` and ends with the same table: the table is
always built from the journal, sorted by task id.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from .. import outputs
from . import execute
from .execute import Dask, LocalPool, Serial, failed_row, run_one
from .spec import Spec, StudyError, load, parse

__all__ = ["Spec", "StudyError", "load", "parse", "run", "table", "write", "Serial", "LocalPool",
           "Dask", "run_one", "failed_row", "JOURNAL", "robustness_spec"]

JOURNAL = "runs.partial.jsonl"
"""The journal of finished runs while a study is going on (renamed ``runs.jsonl`` when
the study is complete)."""
DONE_JOURNAL = "runs.jsonl"
SPEC_FILE = "study.json"


def tasks(spec):
    """Every task ``(task id, overrides, controller)`` with its labels, in task order:
    ``task id = sample x len(controllers) + controller index``."""
    out = []
    nc = len(spec.controllers)
    for i, (labels, over) in enumerate(spec.sample_table()):
        for j, c in enumerate(spec.controllers):
            out.append(((i * nc + j, over, c), labels))
    return out


class Journal:
    """The append-only file of finished runs: one JSON line ``{"task": id, ...row}`` each."""

    def __init__(self, path):
        self.path = Path(path)
        self._fh = None

    def read(self):
        """``{task id: row}`` of the complete lines (a torn last line is cut off)."""
        rows = {}
        if not self.path.exists():
            return rows
        data = self.path.read_bytes()
        good = 0
        for line in data.splitlines(keepends=True):
            if not line.endswith(b"\n"):
                break
            try:
                rec = json.loads(line)
            except ValueError:
                break
            rows[rec.pop("task")] = rec
            good += len(line)
        if good < len(data):
            with open(self.path, "r+b") as fh:
                fh.truncate(good)
        return rows

    def append(self, tid, row):
        if self._fh is None:
            self._fh = open(self.path, "a", encoding="utf-8")
        rec = {"task": tid, **row}
        self._fh.write(json.dumps(outputs.json_ready(rec), allow_nan=False) + "\n")
        self._fh.flush()  # in the OS's hands: survives the death of this process

    def close(self):
        if self._fh is not None:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            self._fh = None


def table(spec, rows):
    """The runs table (pandas DataFrame) from ``{task id: row}``, in task order."""
    import pandas as pd

    labels = {t[0]: (t[2], lab) for t, lab in tasks(spec)}
    nc = len(spec.controllers)
    records, metric_keys = [], {}
    for tid in sorted(rows):
        ctrl, lab = labels[tid]
        row = rows[tid]
        for k in row:
            if k not in ("status", "status_reason"):
                metric_keys.setdefault(k, None)
        records.append({"sample": tid // nc, "controller": ctrl, **lab, **row})
    cols = (["sample", "controller"] + [v.column for v in spec.vary]
            + ["status", "status_reason"] + list(metric_keys))
    df = pd.DataFrame.from_records(records, columns=cols)
    return df.astype({"sample": "int64"})


def _progress(total, initial, enabled):
    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread (the pool forks)
    return tqdm(total=total, initial=initial, unit="run", desc="study", disable=not enabled,
                dynamic_ncols=True, file=sys.stderr, smoothing=0.05)


def _prepare_folder(out, spec, resume):
    """The study folder: new (or empty), or, with ``resume``, one holding this same study."""
    out = Path(out)
    outputs.check_name(out)
    marker = out / outputs.MARKER
    if out.exists() and not out.is_dir():
        raise outputs.OutputError(f"--out {out}: exists and is not a folder; allowed: a new or "
                                  "empty folder")
    names = os.listdir(out) if out.is_dir() else []
    if resume:
        if not (out / SPEC_FILE).is_file():
            raise outputs.OutputError(f"--resume {out}: no {SPEC_FILE} there; allowed: the folder of "
                                      "an interrupted study")
        try:
            old = json.loads((out / SPEC_FILE).read_text())["fingerprint"]
        except (ValueError, KeyError, OSError):
            raise outputs.OutputError(f"--resume {out}: {SPEC_FILE} is unreadable; allowed: the "
                                      "folder of an interrupted study") from None
        if old != spec.fingerprint:
            raise outputs.OutputError(f"--resume {out}: the folder holds another study (fingerprint "
                                      f"{old}, this one {spec.fingerprint}); allowed: the same study "
                                      "file and settings, or a new --out")
        if (out / DONE_JOURNAL).exists() and not (out / JOURNAL).exists():
            os.replace(out / DONE_JOURNAL, out / JOURNAL)  # complete already: rebuild its outputs
        return out
    if names:
        raise outputs.OutputError(f"--out {out}: folder is not empty; allowed: a new or empty folder, "
                                  "or --resume to continue the study in it")
    out.mkdir(parents=True, exist_ok=True)
    outputs.write_json(out / SPEC_FILE, {"fingerprint": spec.fingerprint, **spec.to_dict()})
    outputs.write_json(marker, {"tool": "fuzzy-impedance", "command": "study",
                                "status": "running"})
    return out


def _executor(executor, workers):
    """``(executor, owned)``: owned ones are closed when the study ends."""
    if executor is None:
        return execute.executor(workers), True
    if isinstance(executor, str):
        return Dask(executor), True
    if type(executor).__name__ == "Client":  # a distributed.Client (it has a .run too)
        return Dask(executor), False
    return executor, False


def run(spec, executor=None, workers=None, out=None, resume=False, progress=None):
    """Run a study; return its runs table (pandas DataFrame, task order).

    Parameters
    ----------
    spec : Spec, dict or path
        The study (a parsed :class:`Spec`, the TOML's dict, or a study file).
    executor : Serial, LocalPool, Dask, distributed.Client or str, optional
        Where to run (a string is a ``--scheduler`` value). Default: ``LocalPool(workers)``
        (``Serial()`` for ``workers=1``).
    workers : int, optional
        Local worker processes (default: every core).
    out : path, optional
        The study folder: the journal while it runs, then the table, the summary and the
        figures (:func:`write`).
    resume : bool
        Continue the interrupted study in ``out`` (the same study, else an error).
    progress : bool, optional
        A progress bar on stderr (default: when stderr is a terminal).

    Raises
    ------
    KeyboardInterrupt
        Interrupted: the journal keeps every finished run; ``resume=True`` continues.
    """
    if isinstance(spec, dict):
        spec = parse(spec)
    elif not isinstance(spec, Spec):
        spec = load(spec)
    ex, own = _executor(executor, workers)
    folder = _prepare_folder(out, spec, resume) if out is not None else None
    journal = Journal(folder / JOURNAL) if folder is not None else None
    rows = journal.read() if journal is not None else {}
    todo = [t for t, _ in tasks(spec) if t[0] not in rows]
    enabled = sys.stderr.isatty() if progress is None else progress
    bar = _progress(spec.n_runs, len(rows), enabled)
    failures = sum(r["status"] != "completed" for r in rows.values())
    t0 = time.perf_counter()
    try:
        for tid, row in ex.run(spec.base.data, todo):
            rows[tid] = row
            if journal is not None:
                journal.append(tid, row)
            failures += row["status"] != "completed"
            bar.set_postfix_str(f"{failures} not completed", refresh=False)
            bar.update()
    except KeyboardInterrupt:
        if folder is not None:
            outputs.write_json(folder / outputs.MARKER, {"tool": "fuzzy-impedance",
                                                         "command": "study", "status": "interrupted"})
        raise
    finally:
        bar.close()
        if own:
            ex.close()
        if journal is not None:
            journal.close()
    wall = time.perf_counter() - t0
    df = table(spec, rows)
    if folder is not None:
        write(spec, df, folder, wall=wall, workers=getattr(ex, "workers", None))
    return df


def write(spec, df, folder, wall=None, workers=None):
    """Write a study's outputs into ``folder``: ``runs.parquet``, ``runs.csv``,
    ``summary.json``/``summary.md`` and the figures; the journal becomes ``runs.jsonl``."""
    import io

    from . import summary

    folder = Path(folder)
    buf = io.BytesIO()
    df.to_parquet(buf, index=False, engine="pyarrow")
    outputs.write_atomic(folder / "runs.parquet", buf.getvalue())
    outputs.write_atomic(folder / "runs.csv", df.to_csv(index=False, lineterminator="\n"))
    s = summary.summarise(spec, df)
    outputs.write_json(folder / "summary.json", s)
    outputs.write_atomic(folder / "summary.md", summary.markdown(spec, s, wall=wall, workers=workers))
    summary.figures(spec, df, folder)
    if (folder / JOURNAL).exists():
        os.replace(folder / JOURNAL, folder / DONE_JOURNAL)
    outputs.write_json(folder / outputs.MARKER, {"tool": "fuzzy-impedance", "command": "study",
                                                 "status": "completed"})


def robustness_spec(base, angles, seeds, controllers=None):
    """The ``robustness`` preset: a grid over the mismatch angle x the plant seed, on the
    scenario ``base``, every registered controller (or ``controllers``)."""
    from ..controllers import registry

    return parse({"study": {
        "controllers": list(controllers or registry.names()), "samples": 1, "seed": 0,
        "reference": "impedance",
        "vary": {"environment.mismatch_deg": {"grid": [float(a) for a in angles]},
                 "plant.seed": {"grid": [int(s) for s in seeds]}}}}, "robustness", base=base)
