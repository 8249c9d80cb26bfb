"""Atomic file output: a file appears complete, or not at all.

Every output of bladerepair goes through :func:`atomic_write`: the data go to a hidden temporary
file in the target's folder, are flushed and fsynced, and the temporary file is renamed onto the
target with :func:`os.replace` (atomic on POSIX and on Windows within one volume). If anything
goes wrong, KeyboardInterrupt included, the temporary file is deleted and a previous target is
left as it was. So an interrupted run never leaves a half-written file (contract, section 2).

An output that would land on an input file is refused: pass the inputs as ``protected=``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from bladerepair.errors import InputError

__all__ = [
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_not_protected",
    "json_safe",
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
    text = json.dumps(obj, indent=indent, allow_nan=False, ensure_ascii=False) + "\n"
    atomic_write_text(path, text, protected=protected)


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
            out = obj.astype(object)
            out[~np.isfinite(obj)] = None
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
