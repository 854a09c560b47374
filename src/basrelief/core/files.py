"""Writing files so that a reader never sees half of one: atomic files and folders, JSON.

Every output of basrelief goes through :func:`atomic_path` or :func:`atomic_dir`: a failed run
(a bad photo, a full disk, Ctrl-C) leaves nothing behind, and a finished one appears whole.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
from pathlib import Path
from typing import Iterator

import numpy as np

from .errors import OutputError


def as_path(path, error) -> Path:
    """``path`` as a Path, refusing names no file system takes (the OS raises ValueError for a NUL)."""
    path = Path(path)
    if "\x00" in str(path):
        raise error(f"{str(path)!r}: a file name cannot hold a NUL character")
    return path


def _file_in_the_way(folder: Path) -> Path | None:
    """The nearest existing ancestor of ``folder`` (itself included) when it is a file, not a folder."""
    for p in (folder, *folder.parents):
        if p.exists():
            return None if p.is_dir() else p
    return None


def _temp_name(folder: Path, prefix: str, suffix: str, make) -> Path:
    """Create a fresh ``folder/prefix<random>suffix`` with ``make`` (which must fail if it exists).

    Not ``tempfile.mkstemp``/``mkdtemp``: their 0600/0700 modes would become the outputs' modes
    once renamed into place, and a user's files should follow the user's umask like any other.
    """
    for _ in range(100):
        tmp = folder / f"{prefix}{secrets.token_hex(4)}{suffix}"
        try:
            make(tmp)
            return tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name in {folder}")


def _missing_folders(folder: Path) -> list[Path]:
    """The folders ``mkdir(parents=True)`` will create for ``folder``, deepest first."""
    return [p for p in (folder, *folder.parents) if not p.exists()]


def _remove_folders(created: list[Path]) -> None:
    """Undo ``mkdir(parents=True)`` after a failure, so a failed run leaves no empty folders behind."""
    for p in created:
        try:
            p.rmdir()
        except OSError:
            return


def _create_file(p: Path) -> None:
    os.close(os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))


def check_writable(path: str | os.PathLike, folder: bool) -> None:
    """Raise :class:`OutputError` now, before any work, when ``path`` (an output folder with ``folder``, else a file)
    cannot be written: a file where a folder must be, or a folder where a file must be, or a place that refuses a
    new entry (``/proc``, a read-only mount, no permission).

    The test is the one that counts: a probe folder is made and removed in the nearest folder that exists (the
    folders still missing are made only by the write itself, so a refused run leaves none behind)."""
    path = as_path(path, OutputError)
    if path.exists() and path.is_dir() != folder:
        raise OutputError(f"{path}: is a {'file' if folder else 'folder'}, the output must be a "
                          f"{'folder' if folder else 'file'}")
    parent = path.parent if str(path.parent) else Path(".")
    blocker = _file_in_the_way(parent)
    if blocker is not None:
        raise OutputError(f"{blocker}: is a file, not a folder, so {path} cannot be written")
    nearest = next(p for p in (parent, *parent.parents, Path(".")) if p.exists())
    try:
        probe = _temp_name(nearest, ".basrelief-probe-", "", lambda p: p.mkdir(0o700))
        probe.rmdir()
    except OSError as exc:
        raise OutputError(f"{path}: cannot write there ({nearest} refuses a new entry: {exc.strerror or exc})") from None


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``, on error removed.

    A reader never sees a half-written file, and a failure leaves nothing behind.
    """
    path = as_path(path, OutputError)
    folder = path.parent if str(path.parent) else Path(".")
    blocker = _file_in_the_way(folder)
    if blocker is not None:
        raise OutputError(f"{blocker}: is a file, not a folder")
    if path.is_dir():
        raise OutputError(f"{path}: is a folder, cannot write a file there")
    created = _missing_folders(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp_path = _temp_name(folder, f".{path.name}.", ".part" + path.suffix, _create_file)
    except OSError as exc:
        _remove_folders(created)
        raise OutputError(f"{folder}: cannot write there ({exc.strerror or exc})") from None
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except OSError as exc:  # disk full, quota, a read-only mount...: the output's fault, not a bug
        tmp_path.unlink(missing_ok=True)
        _remove_folders(created)
        raise OutputError(f"{path}: cannot write it ({exc.strerror or exc})") from None
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        _remove_folders(created)
        raise


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike, replaces: tuple[str, ...] = ()) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; on success its files are moved into ``path``.

    Used for a command's output folder, so a failed run leaves no partial folder behind. An
    existing folder is kept and its files of the same name are replaced one by one; the files named in
    ``replaces`` that this run did not write are removed (they belong to an earlier run), others stay.
    """
    path = as_path(path, OutputError)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path}: is a file, the output must be a folder")
    parent = path.parent if str(path.parent) else Path(".")
    blocker = _file_in_the_way(parent)
    if blocker is not None:
        raise OutputError(f"{blocker}: is a file, not a folder")
    created = _missing_folders(parent)
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = _temp_name(parent, f".{path.name}.", ".part", lambda p: p.mkdir(0o777))
    except OSError as exc:
        _remove_folders(created)
        raise OutputError(f"{parent}: cannot write there ({exc.strerror or exc})") from None
    done = False
    try:
        yield tmp
        if not path.exists():
            os.replace(tmp, path)
        else:
            written = {f.name for f in tmp.iterdir()}
            for name in set(replaces) - written:
                (path / name).unlink(missing_ok=True)
            for f in tmp.iterdir():
                os.replace(f, path / f.name)
            tmp.rmdir()
        done = True
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        if not done:
            _remove_folders(created)


def write_json(path: str | os.PathLike, obj) -> Path:
    """Write ``obj`` as indented JSON, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")
    return Path(path)


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"cannot write {type(o).__name__} as JSON")
