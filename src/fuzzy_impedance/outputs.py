"""Output folders and files: atomic, honest, never silently overwritten.

A run (``run``, ``reproduce``, ``robustness``) is written into a hidden
temporary folder beside its target (``runs/.fsmc+fac.partial-1a2b3c4d``) and
renamed into place only when every file is complete, so a folder under a final
name is always whole: an interrupted, refused or failed run leaves nothing
under a final name (and removes the folders it created). A diverged or
interrupted run is renamed into place too, and says so in its ``metrics.json``
(``status``).

* Without ``--out`` the folder is the next free ``runs/NAME-N``, claimed by an
  atomic ``mkdir`` when the run is complete (retried with the next ``N`` on
  ``FileExistsError``): processes started together each get their own folder.
* ``--out DIR`` must be new or an empty folder; ``--overwrite`` replaces an
  earlier output folder *as a whole* (the old folder is renamed aside and
  deleted after the new one is in place; no old figure survives beside new
  metrics, and no symbolic link inside it, nor ``DIR`` itself if it is a link,
  is followed). ``--overwrite`` only replaces folders this tool wrote (they
  hold the marker file :data:`MARKER`) or that hold nothing but this tool's
  file names: it never deletes a user's own files.
* Every OS error (disk full, unwritable folder, over-long name) becomes an
  :class:`OutputError`: one line naming the path, exit status 2 at the CLI.

JSON is strict everywhere (:func:`dumps_json`): a NaN or an infinity is written
``null``.
"""

from __future__ import annotations

import errno
import json
import math
import os
import re
import secrets
import shutil
import signal
from contextlib import contextmanager
from pathlib import Path

MARKER = ".fuzzy-impedance.json"
"""A small file in every output folder: which tool, command and version wrote it."""

NAME_MAX = 255
"""Longest file or folder name, bytes (Linux, macOS, Windows)."""
PATH_MAX = 4096
"""Longest path, bytes (Linux)."""

_OWN_FILES = re.compile(r"^(metrics\.json|timeseries\.csv|results\.(json|md)|robustness\.(md|csv|json)"
                        r"|compare\.(md|json)|report\.html|animation\.(gif|mp4)"
                        r"|runs\.(parquet|csv|jsonl|partial\.jsonl)|summary\.(md|json)|study\.json|faults\.(md|csv|json)"
                        r"|[A-Za-z0-9_+-]+\.(png|svg))$")
"""Names of the files this tool writes (a folder of only these may be overwritten)."""


class OutputError(Exception):
    """An output folder or file cannot be used; the message is one line naming it."""


def _quote(text, limit=60):
    s = str(text)
    return repr(s if len(s) <= limit else s[:limit] + "...")


def check_name(path, what="--out"):
    """Refuse a path the file system cannot hold (empty, a name or path too long)."""
    s = os.fspath(path)
    if not s.strip():
        raise OutputError(f"{what} {_quote(s)}: empty; allowed: a folder path")
    if len(os.fsencode(s)) > PATH_MAX:
        raise OutputError(f"{what} {_quote(s)}: a path of {len(os.fsencode(s))} bytes; allowed: at most "
                          f"{PATH_MAX} bytes")
    for part in Path(s).parts:
        n = len(os.fsencode(part))
        if n > NAME_MAX:
            raise OutputError(f"{what} {_quote(s)}: a folder name of {n} bytes; allowed: at most "
                              f"{NAME_MAX} bytes per name")


def _oserror(path, exc, what="cannot write there"):
    reason = exc.strerror or type(exc).__name__
    return OutputError(f"{path}: {what} ({reason}); allowed: a writable folder with free space")


# ---------------------------------------------------------------------------------------
# strict JSON
# ---------------------------------------------------------------------------------------
def json_ready(obj):
    """``obj`` with every non-finite float replaced by ``None`` and numpy values made plain."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    tolist = getattr(obj, "tolist", None)  # numpy scalars and arrays
    if tolist is not None:
        return json_ready(tolist())
    return obj


def dumps_json(obj):
    """Strict JSON text (``null`` for NaN and infinities), indented, newline-terminated."""
    return json.dumps(json_ready(obj), indent=2, allow_nan=False) + "\n"


# ---------------------------------------------------------------------------------------
# files
# ---------------------------------------------------------------------------------------
def write_atomic(path, data):
    """Write ``data`` (str or bytes) to ``path`` through a temporary name and a rename.

    Either the complete file is under ``path`` afterwards or nothing new is
    (an existing file is replaced only by a complete one). Raises ``OSError``
    (disk full, ...), having removed the temporary file.
    """
    path = Path(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    tmp = path.with_name(f".{path.name[:200]}.tmp-{secrets.token_hex(4)}")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if exc.filename is None or str(exc.filename) == str(tmp):
            exc.filename = str(path)
        raise


def write_json(path, obj):
    """Strict JSON (:func:`dumps_json`), written atomically."""
    write_atomic(path, dumps_json(obj))


def restrict_json_file(path):
    """Rewrite a JSON file (written by other code, perhaps with bare ``NaN``) as strict JSON."""
    path = Path(path)
    if path.is_file():
        write_json(path, json.loads(path.read_text()))


# ---------------------------------------------------------------------------------------
# folders
# ---------------------------------------------------------------------------------------
@contextmanager
def _signals_deferred():
    """Hold SIGINT and SIGTERM while a few renames complete (delivered afterwards)."""
    mask = getattr(signal, "pthread_sigmask", None)
    if mask is None:  # pragma: no cover - not POSIX
        yield
        return
    sigs = {signal.SIGINT, signal.SIGTERM}
    old = mask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        mask(signal.SIG_SETMASK, old)


def _is_link(p):
    return os.path.islink(p)


def _entries(p):
    try:
        return os.listdir(p)
    except OSError:
        return None


def _replaceable(p):
    """Whether ``--overwrite`` may replace folder ``p``: this tool's output, never a user's files."""
    names = _entries(p)
    if names is None:
        return True
    return MARKER in names or all(_OWN_FILES.match(n) for n in names)


class RunFolder:
    """The output folder of one run, built hidden and renamed into place by :meth:`commit`.

    Parameters
    ----------
    requested : str or Path or None
        ``--out``; ``None`` for the next free ``<base>/<stem>-N``.
    stem : str
        Name of the default folder (``fsmc+fac``, ``reproduce``, ...).
    overwrite : bool
        Replace an existing output folder as a whole.
    base : str or Path
        Folder of the default folders.

    Use as a context manager: ``with RunFolder(...) as rf: write into rf.path;
    final = rf.commit()``. Leaving the block without ``commit`` (an error, an
    interrupt) deletes the temporary folder and the parents it created. The
    target is checked when the object is made (nothing is created then), so a
    refused folder fails before any work.
    """

    def __init__(self, requested, stem, overwrite=False, base="runs", command="run"):
        self.stem = re.sub(r"[/\\\x00]", "_", str(stem)) or "run"
        self.overwrite = overwrite
        self.command = command
        self.requested = None if requested is None else Path(requested)
        self.base = Path(base)
        self.path = None   # the temporary folder while open
        self.final = None  # the folder after commit
        self._created = []  # parents this run created, innermost last
        self._keep = False  # a failed commit keeps the results where they are
        self._trash = None  # the folder --overwrite replaced, until it is deleted
        if self.requested is not None:
            check_name(requested)
            self._check_target(self.requested)

    # -- checks ---------------------------------------------------------------------
    def _check_target(self, p):
        if _is_link(p):
            if not self.overwrite:
                raise OutputError(f"--out {p}: is a symbolic link; allowed: a new or empty folder, or "
                                  "--overwrite (replaces the link itself, never its target)")
            return
        if p.exists() and not p.is_dir():
            raise OutputError(f"--out {p}: exists and is not a folder; allowed: a new or empty folder")
        if p.is_dir():
            here = Path.cwd().resolve()
            if p.resolve() == here or p.resolve() in here.parents:
                raise OutputError(f"--out {p}: is the current folder or one of its parents; allowed: "
                                  "a new or empty folder below it")
            names = _entries(p)
            if names is None:
                raise OutputError(f"--out {p}: cannot list the folder; allowed: a writable folder")
            if names and not self.overwrite:
                raise OutputError(f"--out {p}: folder is not empty; allowed: a new or empty folder, "
                                  "or --overwrite")
            if names and not _replaceable(p):
                raise OutputError(f"--out {p}: holds files this tool did not write (no {MARKER}); "
                                  "allowed with --overwrite: an earlier output folder of fuzzy-impedance")

    # -- life cycle -------------------------------------------------------------------
    def __enter__(self):
        self.open()
        return self

    def __exit__(self, typ, exc, tb):
        if self.final is None:
            self.discard()
        return False

    def _parent(self):
        return (self.requested.parent if self.requested is not None else self.base)

    def _make_parents(self, parent):
        missing = []
        p = parent
        while not p.exists() and not _is_link(p) and p != p.parent:
            missing.append(p)
            p = p.parent
        for q in reversed(missing):
            try:
                os.mkdir(q)
                self._created.append(q)
            except FileExistsError:
                pass

    def open(self):
        """Create the hidden temporary folder (and any missing parents)."""
        parent = self._parent()
        label = (self.requested.name if self.requested is not None else self.stem)[:100] or "out"
        for _attempt in range(20):
            tmp = parent / f".{label}.partial-{secrets.token_hex(4)}"
            try:
                self._make_parents(parent)
                os.mkdir(tmp)
                break
            except FileExistsError:
                if not parent.is_dir():
                    raise _oserror(parent, OSError(errno.ENOTDIR, "Not a directory")) from None
                continue  # a name collision (or a parent another run just removed): retry
            except FileNotFoundError:
                continue
            except OSError as exc:
                self._remove_created()
                raise _oserror(self.requested or parent, exc) from None
        else:  # pragma: no cover - 20 collisions of 32 random bits
            raise OutputError(f"{parent}: cannot create a temporary folder there")
        self.path = tmp
        return tmp

    def discard(self):
        """Delete the temporary folder and the parents this run created (if empty)."""
        if self.path is not None and not self._keep:
            shutil.rmtree(self.path, ignore_errors=True)
            self.path = None
        if not self._keep:
            self._remove_created()

    def _remove_created(self):
        for p in reversed(self._created):
            try:
                os.rmdir(p)
            except OSError:
                break
        self._created = []

    @property
    def label(self):
        """The folder as the user knows it: ``--out`` as given, or ``runs/NAME-N``."""
        if self.final is not None:
            return str(self.final)
        if self.requested is not None:
            return str(self.requested)
        return str(self.base / f"{self.stem}-N")

    def display(self, p):
        """``p`` (inside the temporary folder) as the user knows it (inside :attr:`label`)."""
        if p is None:
            return self.label
        try:
            return str(Path(self.label) / Path(p).relative_to(self.path))
        except (TypeError, ValueError):
            return str(p)

    def errors(self):
        """A context in which OS errors become one-line :class:`OutputError` naming the final path."""
        return _Writing(self)

    def write_marker(self, status):
        """Write :data:`MARKER` (tool, version, command, status) into the folder."""
        from . import __version__

        write_json(self.path / MARKER, {"tool": "fuzzy-impedance", "version": __version__,
                                        "command": self.command, "status": status})

    def commit(self):
        """Rename the finished temporary folder into place; returns the final folder.

        Raises
        ------
        OutputError
            The target appeared (or filled) during the run: the results stay in the
            temporary folder, whose name the message gives.
        """
        if self.path is None:
            raise RuntimeError("commit() of a folder that is not open")
        with _signals_deferred():  # a Ctrl-C now arrives after the folder is in place
            if self.requested is None:
                final = self._commit_next_free()
            else:
                final = self._commit_requested(self.requested)
            self.final = final
            self.path = None
            self._created = []
        trash, self._trash = self._trash, None
        if trash is not None:  # the replaced folder (or link), deleted once the new one is in place
            if _is_link(trash):
                os.unlink(trash)
            else:
                shutil.rmtree(trash, ignore_errors=True)
        return final

    def _commit_next_free(self):
        base = self.base
        try:
            taken = set(os.listdir(base))
        except OSError:
            taken = set()
        n = 1
        while True:
            name = f"{self.stem}-{n}"
            n += 1
            if name in taken:
                continue
            cand = base / name
            try:
                os.mkdir(cand)  # the atomic claim
            except FileExistsError:
                continue
            except OSError as exc:
                raise self._kept(cand, exc) from None
            try:
                os.rename(self.path, cand)  # onto the empty folder just claimed
            except OSError as exc:
                try:
                    os.rmdir(cand)
                except OSError:
                    pass
                raise self._kept(cand, exc) from None
            return cand

    def _commit_requested(self, p):
        old = None
        if _is_link(p) or (p.is_dir() and _entries(p)):
            if not self.overwrite:
                raise self._kept(p, OSError(errno.ENOTEMPTY, "filled by something else during the run"))
            if not _is_link(p) and not _replaceable(p):
                raise self._kept(p, OSError(errno.ENOTEMPTY, "now holds files this tool did not write"))
            old = p.with_name(f".{p.name[:100]}.old-{secrets.token_hex(4)}")
            try:
                os.rename(p, old)  # moves the folder (or the link itself), follows nothing
            except OSError as exc:
                raise self._kept(p, exc) from None
        try:
            os.rename(self.path, p)
        except OSError as exc:
            if old is not None:
                try:
                    os.rename(old, p)
                except OSError:
                    pass
            raise self._kept(p, exc) from None
        self._trash = old
        return p

    def _kept(self, target, exc):
        reason = exc.strerror or str(exc)
        self._keep = True
        return OutputError(f"{target}: cannot put the results there ({reason}); they are kept in "
                           f"{self.path}")


class _Writing:
    def __init__(self, folder):
        self.folder = folder

    def __enter__(self):
        return self

    def __exit__(self, typ, exc, tb):
        if isinstance(exc, OSError) and not isinstance(exc, (BlockingIOError, InterruptedError)):
            where = self.folder.display(getattr(exc, "filename", None))
            raise OutputError(f"{where}: cannot write ({exc.strerror or exc}); allowed: a writable "
                              "folder with free space") from None
        return False
