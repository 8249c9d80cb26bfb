"""Atomic file output: a file appears complete, or not at all.

Every output of bladerepair goes through :func:`atomic_write`: the data go to a hidden temporary
file in the target's folder, are flushed and fsynced, and the temporary file is renamed onto the
target with :func:`os.replace` (atomic on POSIX and on Windows within one volume). If anything
goes wrong, KeyboardInterrupt included, the temporary file is deleted and a previous target is
left as it was. So an interrupted run never leaves a half-written file (contract, section 2).

An output that would land on an input file is refused: pass the inputs as ``protected=``.

A run that writes several files stages them all with :func:`staged_outputs` and commits them
together at its end, so that an interrupted run (an exception, SIGINT, SIGTERM) leaves either
all the previous outputs or all the new ones, never a mix of the two.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import socket
import stat
import sys
import tempfile
import threading
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from bladerepair.errors import InputError

__all__ = [
    "Interrupted",
    "OutputSet",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_not_protected",
    "json_safe",
    "pause_point",
    "staged_outputs",
]

PathLike = str | os.PathLike


def _read_umask() -> int:
    # os.umask can only be read by setting it; do it once, at import, before any threads run.
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def _same_file(a: Path, b: Path) -> bool:
    """True if ``a`` and ``b`` name the same file (hard links and symlinks included)."""
    try:
        return a.samefile(b)
    except OSError:  # one of them does not exist (yet): compare the resolved names
        return a.resolve() == b.resolve()


def check_not_protected(path: PathLike, protected: Iterable[PathLike] = ()) -> None:
    """Raise InputError if ``path`` is one of the ``protected`` files.

    Parameters
    ----------
    path : str or path-like
        The file about to be written.
    protected : iterable of str or path-like
        Files that must never be overwritten, typically the inputs of the run.

    Raises
    ------
    InputError
        ``<path>: refusing to overwrite the input file <p>; write the output elsewhere``.
    """
    target = Path(path)
    for p in protected:
        if _same_file(target, Path(p)):
            raise InputError(
                f"{os.fspath(path)}: refusing to overwrite the input file {os.fspath(p)}; "
                "write the output to another file or folder"
            )


@contextlib.contextmanager
def atomic_write(
    path: PathLike,
    mode: str = "w",
    *,
    encoding: str = "utf-8",
    newline: str | None = "\n",
    protected: Iterable[PathLike] = (),
) -> Iterator[IO[Any]]:
    """Open a temporary file that replaces ``path`` when the ``with`` block succeeds.

    Parameters
    ----------
    path : str or path-like
        The target file. Its folder must exist.
    mode : {"w", "wb"}
        Text or binary.
    encoding : str
        Text encoding (text mode only).
    newline : str or None
        As for :func:`open` (text mode only). The default writes ``\\n`` on every platform.
    protected : iterable of str or path-like
        Files that ``path`` must not be (the inputs of the run).

    Yields
    ------
    file object
        Open on a temporary file ``.<name>.<random>.tmp`` in the target's folder.

    Raises
    ------
    InputError
        If ``path`` is a protected file, or the temporary file cannot be created (the folder
        is missing or not writable): bad output options are the user's to fix.

    Notes
    -----
    The target keeps its permission bits if it exists; a new file gets those of :func:`open`
    (0o666 less the umask), not the 0o600 of :func:`tempfile.mkstemp`.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
    >>> with atomic_write(target) as f:
    ...     _ = f.write("hello\\n")
    >>> target.read_text()
    'hello\\n'
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    check_not_protected(target, protected)
    folder = target.parent
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise InputError(
            f"{os.fspath(path)}: cannot write here ({exc.strerror or exc}); "
            "check that the folder exists and is writable"
        ) from None
    tmp = Path(tmp_name)
    file = None
    try:
        try:
            permissions = stat.S_IMODE(target.stat().st_mode)
        except OSError:
            permissions = 0o666 & ~_UMASK
        if hasattr(os, "fchmod"):
            os.fchmod(fd, permissions)
        if mode == "wb":
            file = os.fdopen(fd, "wb")
        else:
            file = os.fdopen(fd, "w", encoding=encoding, newline=newline)
        with file:
            yield file
            file.flush()
            os.fsync(file.fileno())
        tmp.replace(target)  # os.replace: atomic, and over an existing target on Windows too
    except BaseException:
        if file is None:  # fdopen never took the descriptor over
            with contextlib.suppress(OSError):
                os.close(fd)
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_folder(folder)


def _fsync_folder(folder: Path) -> None:
    """Make the rename durable (POSIX); a no-op where folders cannot be opened."""
    if os.name != "posix":
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: PathLike, data: bytes, *, protected: Iterable[PathLike] = ()) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    with atomic_write(path, "wb", protected=protected) as f:
        f.write(data)


def atomic_write_text(
    path: PathLike,
    text: str,
    *,
    encoding: str = "utf-8",
    protected: Iterable[PathLike] = (),
) -> None:
    """Write ``text`` to ``path`` atomically, newlines as given (see :func:`atomic_write`)."""
    with atomic_write(path, "w", encoding=encoding, protected=protected) as f:
        f.write(text)


def atomic_write_json(
    path: PathLike,
    obj: Any,
    *,
    indent: int | None = 2,
    protected: Iterable[PathLike] = (),
) -> None:
    """Write ``obj`` as strict JSON to ``path`` atomically.

    The text is made before the file is opened, so an object that cannot be written leaves
    nothing behind. NaN and infinity are refused (``allow_nan=False``): standard JSON has no
    such values. Pass ``json_safe(obj)`` to turn them (and NumPy types) into JSON first.

    Raises
    ------
    ValueError
        If ``obj`` holds a non-finite float.
    TypeError
        If ``obj`` holds something JSON cannot represent (a NumPy array, say).
    """
    text = (_LEAF(obj) if indent is None else _dumps_indented(obj, " " * indent, "")) + "\n"
    atomic_write_text(path, text, protected=protected)


#: One strict encoder for every leaf: ``json.dumps`` with arguments builds a new encoder per
#: call, which was most of the cost of a document of many small lists.
_LEAF = json.JSONEncoder(allow_nan=False, ensure_ascii=False).encode


def _dumps_indented(obj: Any, step: str, at: str) -> str:
    """``json.dumps(obj, indent=len(step))``, except that a list holding no dict is written on
    one line: the same document, readable, and made by the C encoder (Python's indenting
    encoder is pure Python: 0.16 s for the sections.json of a 40-section blade, now 0.02 s)."""
    if isinstance(obj, dict) and obj:
        inner = at + step
        items = (f"{inner}{_LEAF(str(k))}: {_dumps_indented(v, step, inner)}"
                 for k, v in obj.items())
        return "{\n" + ",\n".join(items) + f"\n{at}}}"
    if isinstance(obj, (list, tuple)) and obj:
        if not isinstance(obj[0], dict):  # a list of dicts (the usual one) is not tried
            # the one-line text unless a dict is nested in it; a text without "{" holds none,
            # which spares a Python step per number of the long lists of floats
            text = _LEAF(obj)
            if "{" not in text or not any(_holds_dict(v) for v in obj):
                return text
        inner = at + step
        return ("[\n" + ",\n".join(inner + _dumps_indented(v, step, inner) for v in obj)
                + f"\n{at}]")
    return _LEAF(obj)


def _holds_dict(obj: Any) -> bool:
    if isinstance(obj, dict):
        return True
    return isinstance(obj, (list, tuple)) and any(_holds_dict(v) for v in obj)


def json_safe(obj: Any) -> Any:
    """A copy of ``obj`` that :func:`json.dumps` writes as strict JSON.

    NumPy arrays become (nested) lists, NumPy scalars Python numbers, tuples lists, paths strings,
    and non-finite floats (NaN, +-inf) ``None`` (JSON ``null``, the contract's "could not be
    determined"). Mapping keys become strings.

    Parameters
    ----------
    obj : any
        Nested dicts, lists, tuples, NumPy arrays and scalars, str, int, float, bool, None.

    Returns
    -------
    any
        The same structure in plain Python types.

    Raises
    ------
    TypeError
        For anything else (complex numbers, arbitrary objects).

    Examples
    --------
    >>> json_safe({"a": np.array([1.0, np.nan]), "b": np.int64(3), 4: (np.inf,)})
    {'a': [1.0, None], 'b': 3, '4': [None]}
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, float):  # Python float and np.float64
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind == "f":
            finite = np.isfinite(obj)
            if finite.all():
                return obj.tolist()
            out = obj.astype(object)
            out[~finite] = None
            return out.tolist()
        if obj.dtype.kind in "biu":
            return obj.tolist()
        return [json_safe(x) for x in obj.tolist()]
    if isinstance(obj, np.generic):
        return json_safe(obj.item())
    if isinstance(obj, Mapping):
        return {_json_key(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(x) for x in obj]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"json_safe: cannot represent {type(obj).__name__} in JSON")


def _json_key(key: Any) -> str:
    if isinstance(key, str):
        return key
    if isinstance(key, np.generic):
        key = key.item()
    if isinstance(key, (bool, int, float)) or key is None:
        return json.dumps(key) if not isinstance(key, float) or math.isfinite(key) else "null"
    raise TypeError(f"json_safe: cannot use a {type(key).__name__} as a JSON key")


# --- a run's outputs, staged and committed together -----------------------------------------------

#: Name prefix of the hidden folder in DIR that a run stages its outputs in:
#: ``DIR/.bladerepair-staging-<pid>@<host>@<random>``.
STAGING_PREFIX = ".bladerepair-staging-"

#: A staging folder left by a killed run (SIGKILL, a power cut) is removed by the next run in
#: the same folder when its process is gone (same host), or when it is older than this (s).
STAGING_MAX_AGE = 24 * 3600.0
#: The commit's journal in the staging folder: what the commit renames and removes, written
#: before the first rename, so that a run killed mid-commit (SIGKILL, power loss) is finished by
#: the next run in the folder (:meth:`OutputSet._remove_leftovers`).
JOURNAL = ".commit.json"

#: The signals that stop a staged run cleanly (the default action of each ends the process).
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                     if hasattr(signal, name))

#: Test hook: a comma-separated list of stage names at which :func:`pause_point` pauses.
PAUSE_ENV = "BLADEREPAIR_TEST_PAUSE"
#: How long a pause lasts (s, default 60).
PAUSE_SECONDS_ENV = "BLADEREPAIR_TEST_PAUSE_SECONDS"
#: What :func:`pause_point` prints on stderr, followed by the stage name.
PAUSE_MARKER = "bladerepair-test-pause:"

_ACTIVE: set[Path] = set()  # staging folders of the runs of this process


def pause_point(stage: str) -> None:
    """Test hook: pause at ``stage`` when the environment asks for it, else do nothing.

    With ``BLADEREPAIR_TEST_PAUSE=after_sections`` (a comma-separated list of stages) a run
    prints ``bladerepair-test-pause: after_sections`` on stderr when it reaches that stage and
    sleeps ``BLADEREPAIR_TEST_PAUSE_SECONDS`` (default 60), so that a test can send a signal at
    a known moment. A signal ends the sleep (as it would end any work at that point), except
    where the run defers signals (its commit).
    """
    wanted = os.environ.get(PAUSE_ENV)
    if not wanted or stage not in {w.strip() for w in wanted.split(",")}:
        return
    try:
        seconds = float(os.environ.get(PAUSE_SECONDS_ENV, "60"))
    except ValueError:
        seconds = 60.0
    print(f"{PAUSE_MARKER} {stage}", file=sys.stderr, flush=True)
    time.sleep(seconds)


class Interrupted(KeyboardInterrupt):  # noqa: N818 - a KeyboardInterrupt, named as what happened
    """A staged run stopped by a signal (SIGINT, SIGTERM, SIGHUP).

    A :class:`KeyboardInterrupt`, so that all the code that cleans up after Ctrl-C cleans up after
    a SIGTERM too, and the command line's exit code 130 serves SIGINT.

    Attributes
    ----------
    signum : int
    exit_code : int
        ``128 + signum``, what a shell reports for a process ended by the signal.
    """

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        try:
            name = signal.Signals(self.signum).name
        except ValueError:
            name = f"signal {self.signum}"
        super().__init__(f"interrupted by {name}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def _host() -> str:
    return socket.gethostname().replace("@", "_") or "localhost"


def _pid_alive(pid: int) -> bool:
    if os.name != "posix":  # os.kill(pid, 0) would terminate the process on Windows
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # PermissionError: someone else's live process
        return True
    return True


def _lexists(path: Path) -> bool:
    return os.path.lexists(path)


class OutputSet:
    """The output files of one run, staged in a hidden folder and committed together.

    Use it through :func:`staged_outputs`. While the ``with`` block runs, every output is written
    to :meth:`path` (``DIR/.bladerepair-staging-.../<name>``), atomically as usual, and ``DIR``
    itself is not touched. When the block ends normally the staged files are renamed into
    ``DIR`` one after the other with SIGINT, SIGTERM and SIGHUP deferred, and the outputs of the
    previous run that this run did not make again (``supersedes``) are removed; if one rename
    fails, the ones done are undone. When the block raises, or a signal arrives before the
    commit, the staging folder is removed and ``DIR`` keeps exactly what it held before (a
    folder the set created is removed again if empty). So ``DIR`` holds either all the previous
    outputs or all the new ones. A process killed outright (SIGKILL, a power cut) during the
    commit's milliseconds leaves a mix, and the commit's journal (:data:`JOURNAL`, written before
    the first rename): the next set entered in ``DIR`` first finishes that commit, so the mix
    lasts only until then.

    Signals: in the main thread the set turns SIGINT, SIGTERM and SIGHUP into
    :class:`Interrupted` for the length of the block (signals that are ignored stay ignored).
    After cleaning up it prints one line on stderr (``interrupted: previous outputs in DIR left
    unchanged``) and then lets the signal have its previous effect: a ``KeyboardInterrupt`` for
    SIGINT (the command line exits 130), the default action (the process ends by the signal, exit
    status 128 + n in a shell) for SIGTERM and SIGHUP, or the previous Python handler. A signal
    during the commit waits for it: the outputs are then the complete new ones.

    Attributes
    ----------
    out_dir : Path
    staging : Path or None
        The staging folder while the block runs.
    files : tuple of Path
        The files committed into ``out_dir`` (empty until the commit).
    committed : bool
    """

    def __init__(self, out_dir: PathLike, *, names: Iterable[str] = (),
                 protected: Iterable[PathLike] = (), supersedes: Iterable[str] = (),
                 announce: bool = True) -> None:
        self.out_dir = Path(out_dir)
        self.protected = tuple(protected)
        self.names = tuple(names)
        self.supersedes = tuple(supersedes)
        self.announce = announce
        self.staging: Path | None = None
        self.files: tuple[Path, ...] = ()
        self.committed = False
        self._created: list[Path] = []
        self._previous: dict[int, Any] = {}
        self._installed = False
        self._deferring = False
        self._pending: int | None = None

    # -- during the run ----------------------------------------------------------------------------

    def path(self, name: str) -> Path:
        """Where to write the output ``name`` (a plain file name) during the run.

        Raises
        ------
        InputError
            ``DIR/name`` is a protected (input) file.
        """
        name = os.fspath(name)
        if (not name or Path(name).name != name or name in (".", "..")
                or name.startswith(".")):
            raise ValueError(f"an output must be a plain, visible file name, got {name!r}")
        check_not_protected(self.out_dir / name, self.protected)
        if self.staging is None:
            raise RuntimeError("the output set is not open (use it in a with block)")
        return self.staging / name

    def target(self, name: str) -> Path:
        """Where the output ``name`` lands when the set is committed (``DIR/name``)."""
        return self.out_dir / name

    @staticmethod
    def checkpoint(stage: str) -> None:
        """A named stage of the run (the test hook :func:`pause_point`)."""
        pause_point(stage)

    # -- the context manager -----------------------------------------------------------------------

    def __enter__(self) -> OutputSet:
        out = self.out_dir
        if out.exists() and not out.is_dir():
            raise InputError(f"{os.fspath(out)}: exists and is not a folder; give a folder "
                             "for the outputs")
        for name in self.names:  # refuse before any work is done
            check_not_protected(out / name, self.protected)
        self._install_handlers()
        try:
            self._make_folder()
            self._remove_leftovers()
            try:
                staging = tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}@{_host()}@",
                                           dir=out)
            except OSError as exc:
                raise InputError(f"{os.fspath(out)}: cannot write here ({exc.strerror or exc}); "
                                 "check that the folder is writable") from None
            self.staging = Path(staging)
            _ACTIVE.add(self.staging)
        except BaseException:
            self._deferring = True
            self._remove_staging()
            self._remove_created()
            self._restore_handlers()
            raise
        try:
            pause_point("start")
        except BaseException as exc:  # a signal during the pause: as in the block
            self.__exit__(type(exc), exc, exc.__traceback__)
            raise
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        self._deferring = True  # a signal from now on waits for the commit or the clean-up
        if exc_type is None:
            try:
                self._commit()
            except BaseException:
                self._remove_staging()
                self._remove_created()
                self._restore_handlers()
                raise
            self._remove_staging()
            self._restore_handlers()
            if self._pending is not None:
                self._say(f"interrupted after the run had finished: the new outputs in "
                          f"{os.fspath(self.out_dir)} are complete")
                self._deliver(self._pending, None)
            return False
        had_previous = self._has_previous()
        self._remove_staging()
        self._remove_created()
        self._restore_handlers()
        if issubclass(exc_type, KeyboardInterrupt):
            if had_previous:
                self._say(f"interrupted: previous outputs in {os.fspath(self.out_dir)} left "
                          "unchanged")
            else:
                self._say(f"interrupted: nothing written to {os.fspath(self.out_dir)}")
            signum = exc.signum if isinstance(exc, Interrupted) else None
            if signum is not None:
                self._deliver(signum, exc)
        return False

    # -- the parts ---------------------------------------------------------------------------------

    def _say(self, line: str) -> None:
        if self.announce:
            with contextlib.suppress(Exception):
                print(line, file=sys.stderr, flush=True)

    def _on_signal(self, signum, frame) -> None:  # noqa: ARG002 - the signal module's API
        if self._deferring:
            if self._pending is None:
                self._pending = signum
            return
        raise Interrupted(signum)

    def _install_handlers(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return  # only the main thread may set handlers; its own stay in force
        for signum in STOP_SIGNALS:
            try:
                previous = signal.getsignal(signum)
                if previous is None or previous is signal.SIG_IGN:
                    continue  # set outside Python (cannot be put back), or ignored: leave it
                signal.signal(signum, self._on_signal)
            except (OSError, ValueError, RuntimeError):
                continue
            self._previous[signum] = previous
        self._installed = True

    def _restore_handlers(self) -> None:
        if not self._installed:
            return
        self._installed = False
        for signum, previous in self._previous.items():
            with contextlib.suppress(OSError, ValueError, RuntimeError):
                signal.signal(signum, previous)

    def _deliver(self, signum: int, exc: BaseException | None) -> None:
        """Give the signal its previous effect, now that the folder is in order."""
        if signum not in self._previous:  # not a signal this set was handling
            return
        previous = self._previous[signum]
        if previous is signal.SIG_DFL:
            for stream in (sys.stdout, sys.stderr):
                with contextlib.suppress(Exception):
                    stream.flush()
            os.kill(os.getpid(), signum)  # its default action ends the process
            time.sleep(0.05)
            raise SystemExit(128 + signum)  # only if the signal is blocked
        if previous is signal.default_int_handler:
            if exc is None:
                raise Interrupted(signum)
            return  # the KeyboardInterrupt goes on up
        if callable(previous):
            previous(signum, None)

    def _make_folder(self) -> None:
        out = self.out_dir
        missing = []
        p = out
        while not p.exists() and p != p.parent:
            missing.append(p)
            p = p.parent
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{os.fspath(out)}: cannot create the output folder "
                             f"({exc.strerror or exc})") from None
        self._created = missing  # deepest first

    def _remove_created(self) -> None:
        for folder in self._created:
            try:
                folder.rmdir()  # only when empty
            except OSError:
                break
        self._created = []

    def _remove_staging(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            _ACTIVE.discard(self.staging)
            self.staging = None

    def _remove_leftovers(self) -> None:
        """Remove the staging folders of runs that were killed (SIGKILL, a crash)."""
        host, now = _host(), time.time()
        try:
            entries = list(os.scandir(self.out_dir))
        except OSError:
            return
        for entry in entries:
            if not entry.name.startswith(STAGING_PREFIX):
                continue
            try:
                if not entry.is_dir(follow_symlinks=False):
                    continue
                age = now - entry.stat(follow_symlinks=False).st_mtime
            except OSError:
                continue
            pid, _, rest = entry.name[len(STAGING_PREFIX):].partition("@")
            where = rest.partition("@")[0]
            path = Path(entry.path)
            if where == host and pid.isdigit():
                dead = (not _pid_alive(int(pid)) or
                        (int(pid) == os.getpid() and path not in _ACTIVE))
            else:
                dead = False
            if dead or age > STAGING_MAX_AGE:
                if _lexists(path / JOURNAL):
                    self._finish_commit(path)
                shutil.rmtree(path, ignore_errors=True)

    def _finish_commit(self, staging: Path) -> None:
        """Roll forward the commit of a run killed in it: the renames its journal lists that did
        not happen yet, then the removals; the folder then holds that run's whole set."""
        try:
            journal = json.loads((staging / JOURNAL).read_text(encoding="utf-8"))
            rename, remove = list(journal["rename"]), list(journal["remove"])
        except (OSError, ValueError, KeyError, TypeError):
            return  # a journal that cannot be read: the folder is left as it is
        out = self.out_dir
        for name in rename:
            if _lexists(staging / name):
                with contextlib.suppress(OSError):
                    (staging / name).replace(out / name)
        for name in remove:
            with contextlib.suppress(OSError):
                if _lexists(out / name):
                    (out / name).unlink()
        _fsync_folder(out)
        if self.announce:
            self._say(f"finished the outputs of a run killed while committing them in "
                      f"{os.fspath(out)}: they are that run's complete set")

    def _has_previous(self) -> bool:
        names = set(self.names) | set(self.supersedes)
        return any(_lexists(self.out_dir / n) for n in names)

    def _commit(self) -> None:
        staging, out = self.staging, self.out_dir
        assert staging is not None
        names = sorted(p.name for p in staging.iterdir()
                       if not p.name.startswith(".") and p.is_file() and not p.is_symlink())
        for name in names:
            check_not_protected(out / name, self.protected)
        stale = []
        for name in self.supersedes:
            target = out / name
            if name in names or not (target.is_symlink() or target.is_file()):
                continue
            try:
                check_not_protected(target, self.protected)
            except InputError:
                continue  # an input named like an output is never removed
            stale.append(name)
        backup = staging / ".previous"
        backup.mkdir()
        atomic_write_json(staging / JOURNAL, {"rename": names, "remove": stale}, indent=None)
        staged = set(names)
        done: list[tuple[str, bool]] = []
        try:
            for i, name in enumerate(names + stale):
                target = out / name
                had = _lexists(target)
                if had:
                    mode = os.lstat(target).st_mode
                    try:  # keep the previous file until the commit is through
                        os.link(target, backup / name, follow_symlinks=False)
                    except (OSError, NotImplementedError):
                        target.replace(backup / name)
                    if name in staged and stat.S_ISREG(mode):
                        (staging / name).chmod(stat.S_IMODE(mode))
                done.append((name, had))
                if name in staged:
                    (staging / name).replace(target)
                elif _lexists(target):
                    target.unlink()
                if i == 0:
                    pause_point("commit")
        except BaseException:
            for name, had in reversed(done):  # undo: the previous outputs, as they were
                target = out / name
                with contextlib.suppress(OSError):
                    if had and _lexists(backup / name):
                        (backup / name).replace(target)
                    elif not had and name in staged:
                        target.unlink()
            with contextlib.suppress(OSError):
                (staging / JOURNAL).unlink()
            raise
        _fsync_folder(out)
        self.files = tuple(out / name for name in names)
        self.committed = True


def staged_outputs(out_dir: PathLike, *, names: Iterable[str] = (),
                   protected: Iterable[PathLike] = (), supersedes: Iterable[str] = (),
                   announce: bool = True) -> OutputSet:
    """Stage the outputs of a run in ``out_dir`` and commit them together (see :class:`OutputSet`).

    Parameters
    ----------
    out_dir : path-like
        The output folder, created if needed (and removed again if the run fails and it is
        empty).
    names : iterable of str
        The outputs the run will write: each is checked against ``protected`` before the run
        starts, so an input named like an output is refused before any work is done.
    protected : iterable of path-like
        Input files, never overwritten nor removed.
    supersedes : iterable of str
        Outputs of a previous run in ``out_dir`` that belong to the set: those this run does not
        write again are removed at the commit (a ``surface.step`` left from a run with a surface
        by a run without one), so that the folder never mixes two runs' outputs.
    announce : bool
        Print the one-line message of an interruption on stderr.

    Returns
    -------
    OutputSet
        A context manager; write each output to ``outputs.path(name)``.

    Raises
    ------
    InputError
        ``out_dir`` is a file, cannot be created or written, or one of ``names`` in it is a
        protected file.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> with staged_outputs(folder, names=["a.txt"]) as outputs:
    ...     atomic_write_text(outputs.path("a.txt"), "new\\n")
    ...     (folder / "a.txt").exists()       # not before the commit
    False
    >>> (folder / "a.txt").read_text(), sorted(p.name for p in folder.iterdir())
    ('new\\n', ['a.txt'])
    """
    return OutputSet(out_dir, names=names, protected=protected, supersedes=supersedes,
                     announce=announce)
