"""The result store of a sweep: one directory, one result document per state point.

``DIR/<hash>.json`` is the result document of the point whose scene hashes to ``<hash>``
(:func:`scene_hash`), written atomically; ``DIR/<hash>.ck`` its checkpoint while it runs (EDMD);
``DIR/<hash>.lock`` is held (``flock``) by the process computing it, so that two sweeps sharing a
store never compute the same point at once.  A crashed process releases its lock.

A document that cannot be used — not JSON (truncated, garbage), JSON that is not a result document
(``null``, ``42``, a missing field) or the document of another point (its scene, without the keys
its method derives, :func:`hybridshear.methods.point_scene`, does not hash to its key) — is *bad*:
it is never deleted, but moved aside to ``DIR/quarantine/`` (with a ``.why`` file giving the
reason) before its point is computed again.
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import hashlib
import json
import os
import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from hybridshear.io.atomic import clean_stale_temps
from hybridshear.io.result import validate_result, write_result
from hybridshear.methods import point_scene

#: characters of the hex SHA-256 digest used as the key
HASH_CHARS = 16


def canonical(scene: dict[str, Any]) -> str:
    """Canonical JSON text of a scene dict (sorted keys, floats as their shortest repr)."""
    def norm(v):
        if isinstance(v, bool) or v is None or isinstance(v, str):
            return v
        if isinstance(v, int):
            return v
        if isinstance(v, float):
            return float(v)
        if isinstance(v, (list, tuple)):
            return [norm(x) for x in v]
        if isinstance(v, dict):
            return {str(k): norm(x) for k, x in v.items()}
        return str(v)
    return json.dumps(norm(dict(scene)), sort_keys=True, separators=(",", ":"))


def scene_hash(scene: dict[str, Any]) -> str:
    """Key of a state point: the first 16 hex digits of SHA-256 of :func:`canonical` (the dict
    includes ``method``, so the same φ, e_n … under two methods are two points)."""
    return hashlib.sha256(canonical(scene).encode()).hexdigest()[:HASH_CHARS]


#: the folder (inside the store) where bad documents are moved
QUARANTINE = "quarantine"


class StoreError(OSError):
    """A store that cannot be used (not writable); the message names the folder."""


@dataclass(frozen=True)
class BadDocument:
    """A result document of the store that cannot be used, and why."""

    key: str
    path: Path
    kind: str   #: "unreadable", "not a result document", "another point"
    why: str

    def line(self) -> str:
        return f"{self.path}: {self.why}"


def _inspect(path: Path, key: str) -> tuple[dict[str, Any] | None, BadDocument | None]:
    """(document, None) for a usable document, (None, BadDocument) otherwise; (None, None) if the
    file is absent."""
    try:
        text = path.read_bytes()
    except FileNotFoundError:
        return None, None
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError, LookupError) as exc:  # LookupError:
        # json guesses UTF-16/32 from leading NUL bytes and may name a codec that cannot decode
        what = "empty" if not text.strip() else "not JSON (truncated or garbage)"
        return None, BadDocument(key, path, "unreadable", f"{what}: {exc}")
    if not isinstance(doc, dict):
        return None, BadDocument(key, path, "not a result document",
                                 f"holds {json.dumps(doc)[:40]} instead of a result document")
    try:
        validate_result(doc)
    except (ValueError, TypeError, KeyError) as exc:
        return None, BadDocument(key, path, "not a result document",
                                 f"not a valid result document ({exc})")
    try:
        own = scene_hash(point_scene(doc["scene"]))
    except (TypeError, ValueError) as exc:  # pragma: no cover - validate_result checked the type
        return None, BadDocument(key, path, "not a result document", f"scene unreadable ({exc})")
    if own != key:
        return None, BadDocument(key, path, "another point",
                                 f"holds the document of point {own}, not {key} (its scene does "
                                 "not hash to its file name)")
    return doc, None


class Store:
    """A directory of result documents keyed by scene hash.

    Parameters
    ----------
    root : path
        The store directory (created on first write).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def result_path(self, key: str) -> Path:
        return self.root / f"{key}.json"

    def checkpoint_path(self, key: str) -> Path:
        return self.root / f"{key}.ck"

    def lock_path(self, key: str) -> Path:
        return self.root / f"{key}.lock"

    @property
    def quarantine_dir(self) -> Path:
        return self.root / QUARANTINE

    def inspect(self, key: str) -> tuple[dict[str, Any] | None, BadDocument | None]:
        """(document, None), (None, BadDocument) or (None, None) when there is no document."""
        return _inspect(self.result_path(key), key)

    def read(self, key: str) -> dict[str, Any] | None:
        """The result document of ``key``, or None if absent or bad (see :meth:`inspect`)."""
        return self.inspect(key)[0]

    def status(self, key: str) -> str:
        """``ok`` / ``warning`` / ``failed`` (a finished document), ``bad`` (a document that cannot
        be used), ``partial`` (a checkpoint only) or ``new``."""
        doc, bad = self.inspect(key)
        if doc is not None:
            return doc["status"]
        if bad is not None:
            return "bad"
        return "partial" if self.checkpoint_path(key).exists() else "new"

    def quarantine(self, key: str, bad: BadDocument | None = None) -> Path | None:
        """Move the bad document of ``key`` to ``DIR/quarantine/`` (never delete it); return its
        new path, or None if there was nothing bad to move."""
        if bad is None:
            _, bad = self.inspect(key)
            if bad is None:
                return None
        q = self.quarantine_dir
        q.mkdir(parents=True, exist_ok=True)
        stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        dest = q / f"{key}.{stamp}.{secrets.token_hex(2)}.json"
        try:
            os.rename(bad.path, dest)
        except FileNotFoundError:
            return None
        (q / (dest.name[:-5] + ".why")).write_text(bad.why + "\n")
        return dest

    def write(self, key: str, doc: dict[str, Any]) -> None:
        """Write the result document of ``key`` atomically (a bad document there is moved aside
        first, not overwritten)."""
        self.root.mkdir(parents=True, exist_ok=True)
        _, bad = self.inspect(key)
        if bad is not None:
            self.quarantine(key, bad)
        write_result(self.result_path(key), doc)
        # a checkpoint temporary of a worker killed mid-write is of no use once the point is done
        clean_stale_temps(self.checkpoint_path(key))

    def check_writable(self) -> None:
        """Raise :class:`StoreError` (one line naming the folder) if the store cannot be written."""
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            probe = self.root / f".write-test.{os.getpid()}.{secrets.token_hex(4)}"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as exc:
            raise StoreError(exc.errno, f"store {self.root}: cannot be written "
                             f"({exc.strerror or exc})") from None

    def keys(self) -> list[str]:
        """Keys with a result document (usable or bad), sorted."""
        if not self.root.is_dir():
            return []
        return sorted(p.stem for p in self.root.glob("*.json") if not p.name.startswith("."))

    def scan(self) -> tuple[list[tuple[str, dict[str, Any]]], list[BadDocument]]:
        """(key, document) of every usable document, and the bad ones."""
        good, bad = [], []
        for k in self.keys():
            doc, b = self.inspect(k)
            if doc is not None:
                good.append((k, doc))
            elif b is not None:
                bad.append(b)
        return good, bad

    def documents(self) -> Iterator[tuple[str, dict[str, Any]]]:
        """(key, document) of every usable result document (bad ones: :meth:`scan`)."""
        yield from self.scan()[0]

    @contextlib.contextmanager
    def lock(self, key: str) -> Iterator[bool]:
        """Try to take the point's lock without waiting; yield True if taken."""
        self.root.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.lock_path(key), os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                yield False
                return
            try:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()} {os.uname().nodename}\n".encode())
                yield True
            finally:
                fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)
