"""Output (and input) paths checked before a run starts, so that a bad path costs no computation.

:func:`check_paths` is the one check every command calls with its path flags.  It refuses, in one
line naming the flag and the path: a file output that is a directory, a folder output that is a
file, two outputs (or an output and an input) that are the same file, an output in a folder that
cannot be written, a special file (device, FIFO) where a regular file is needed, ``-`` where
standard output makes no sense, a symlink loop, and an input file that is missing or unreadable.
:func:`check_h5md_target` refuses to overwrite an H5MD file of another scene.
"""
from __future__ import annotations

import errno
import json
import os
import stat
from pathlib import Path
from typing import Any, Iterable, Mapping

from hybridshear.io.atomic import is_special, is_stdout

PathLike = str | os.PathLike | None


def _error(msg: str) -> Exception:
    from hybridshear.errors import InputError
    return InputError(msg)


def _stat(flag: str, path: str, follow: bool = True) -> os.stat_result | None:
    """``os.stat`` of ``path``, None if absent; any other OS error is one line naming the path."""
    try:
        return os.stat(path, follow_symlinks=follow)
    except FileNotFoundError:  # (a dangling symlink too: writing creates its target)
        return None
    except OSError as exc:
        why = {errno.ELOOP: "is a symlink loop", errno.ENOTDIR: "has a file as a parent folder",
               errno.EACCES: "cannot be looked up (permission denied)",
               errno.ENAMETOOLONG: "is too long"}.get(exc.errno, exc.strerror or str(exc))
        raise _error(f"{flag} {path}: {why}") from None


def _writable_folder(flag: str, path: str, folder: Path) -> None:
    """The nearest existing ancestor of ``folder`` (missing folders are created) must be a writable
    directory."""
    f = folder
    while True:
        st = _stat(flag, str(f))
        if st is not None:
            break
        if f == f.parent:
            break
        f = f.parent
    if not f.is_dir():
        raise _error(f"{flag} {path}: {f} is not a folder; allowed a path in a writable folder")
    if not os.access(f, os.W_OK | os.X_OK):
        raise _error(f"{flag} {path}: folder {f} is not writable; allowed a path in a writable "
                     "folder")


def _identity(path: str) -> tuple:
    """What makes two paths the same file: (device, inode) when it exists, else the real path."""
    try:
        st = os.stat(path)
        return ("inode", st.st_dev, st.st_ino)
    except OSError:
        return ("path", os.path.realpath(path))


def check_paths(files: Mapping[str, PathLike] | None = None, *,
                text: Iterable[str] = (), stdout: Iterable[str] = (),
                dirs: Mapping[str, PathLike] | None = None,
                inputs: Mapping[str, PathLike] | None = None,
                same_ok: Iterable[tuple[str, str]] = ()) -> None:
    """Refuse unusable paths before any work, raising ``InputError`` with one line.

    Parameters
    ----------
    files : mapping flag → path
        Output files (``{"--json": ns.json, "--h5md": ns.h5md}``); None or "" are skipped.
    text : iterable of flags
        File outputs written as one text stream: these may be a device or a FIFO (written in
        place).  The others must be regular files (they are replaced atomically or reopened).
    stdout : iterable of flags
        File outputs for which ``-`` means standard output.
    dirs : mapping flag → path
        Output folders (created if missing).
    inputs : mapping flag → path
        Input files that must exist and be readable regular files.
    same_ok : iterable of (flag, flag)
        Pairs allowed to name the same file (``("--checkpoint", "--resume")``).
    """
    files = {k: str(v) for k, v in (files or {}).items() if v not in (None, "")}
    dirs = {k: str(v) for k, v in (dirs or {}).items() if v not in (None, "")}
    inputs = {k: str(v) for k, v in (inputs or {}).items() if v not in (None, "")}
    text, stdout = set(text), set(stdout)
    allowed = {frozenset(p) for p in same_ok}
    seen: dict[tuple, str] = {}

    def claim(flag: str, path: str) -> None:
        ident = _identity(path)
        other = seen.get(ident)
        if other is not None and frozenset((flag, other)) not in allowed:
            raise _error(f"{other} and {flag} name the same file {path}; allowed different "
                         "paths")
        seen.setdefault(ident, flag)

    for flag, path in inputs.items():
        st = _stat(flag, path)
        if st is None:
            raise _error(f"{flag} {path}: no such file")
        if stat.S_ISDIR(st.st_mode):
            raise _error(f"{flag} {path}: is a directory; allowed a file")
        if not os.access(path, os.R_OK):
            raise _error(f"{flag} {path}: cannot be read (permission denied)")
        claim(flag, path)
    for flag, path in files.items():
        if is_stdout(path):
            if flag not in stdout:
                raise _error(f"{flag} -: standard output is not allowed here; allowed a file path")
            continue
        st = _stat(flag, path)
        if st is not None and stat.S_ISDIR(st.st_mode):
            raise _error(f"{flag} {path}: is a directory; allowed a file path")
        if is_special(path):
            if flag not in text or (st is not None and stat.S_ISSOCK(st.st_mode)):
                raise _error(f"{flag} {path}: is not a regular file (a device or FIFO); allowed "
                             "a regular file path")
            if st is None:
                raise _error(f"{flag} {path}: does not exist under /dev or /proc; allowed an "
                             "existing device or a regular file path")
            if not os.access(path, os.W_OK):
                raise _error(f"{flag} {path}: cannot be written (permission denied)")
            continue  # written in place; two outputs on /dev/null do not collide
        target = Path(os.path.realpath(path))
        _writable_folder(flag, path, target.parent)
        claim(flag, path)
    for flag, path in dirs.items():
        if is_stdout(path):
            raise _error(f"{flag} -: standard output is not a folder; allowed a folder path")
        st = _stat(flag, path)
        if st is not None and not stat.S_ISDIR(st.st_mode):
            kind = ("a file" if stat.S_ISREG(st.st_mode)
                    else "not a folder (a FIFO, device or socket)")
            raise _error(f"{flag} {path}: is {kind}; allowed a folder")
        target = Path(os.path.realpath(path))
        if st is not None:
            if not os.access(target, os.W_OK | os.X_OK):
                raise _error(f"{flag} {path}: folder is not writable; allowed a writable folder")
        else:
            _writable_folder(flag, path, target.parent)
        claim(flag, path)


def _comparable(scene: Mapping[str, Any]) -> dict[str, Any]:
    from hybridshear.io.h5md import RESUMABLE_KEYS, _json_default
    d = json.loads(json.dumps(dict(scene), sort_keys=True, default=_json_default))
    return {k: v for k, v in d.items() if k not in RESUMABLE_KEYS}


def check_h5md_target(path: PathLike, scene: Mapping[str, Any], *, overwrite: bool = False,
                      flag: str = "--h5md") -> None:
    """Refuse to overwrite an existing file at ``path`` unless it is an H5MD trajectory of the same
    scene (run lengths aside) or ``overwrite`` is given.

    Call it before a fresh run that would create ``path`` (a resumed run appends instead).
    """
    if path in (None, "") or overwrite:
        return
    path = str(path)
    st = _stat(flag, path)
    if st is None or not stat.S_ISREG(st.st_mode):
        return  # a new file (a directory or device is refused by check_paths)
    hint = "give --overwrite to replace it, or another path"
    try:
        import h5py
        with h5py.File(path, "r") as f:
            par = f["parameters/hybridshear"].attrs
            old = json.loads(par["scene"])
    except (OSError, KeyError, ValueError, TypeError, RuntimeError):  # RuntimeError: damaged
        raise _error(f"{flag} {path}: exists and is not a hybridshear H5MD trajectory; "
                     f"{hint}") from None
    a, b = _comparable(old), _comparable(scene)
    diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    if diff:
        k = diff[0]
        raise _error(f"{flag} {path}: holds a trajectory of another scene ({k}={a.get(k)!r} "
                     f"there, {b.get(k)!r} here); {hint}")
