"""Content-addressed stage cache: ``CACHE/<stage>/<key>/``, one folder per task.

A task's key is a hash of its stage, the stage's code version and its inputs (see
:func:`rsd.bench.tasks.task_key`), so an entry never goes stale: a change to anything a task
depends on gives it a new key. An entry holds the task's output files, its result rows
(``rows.json.gz``: gzip-compressed JSON, a tenth of the plain size for the thousands of metric rows
of a fused pseudo-label task; entries written before hold a plain ``rows.json``) and a ``manifest.json`` listing every file with its size and SHA-256; the manifest
is written last and the folder appears by one ``rename``, so an entry is complete or absent.
:meth:`StageCache.verify` re-checks sizes and checksums, which catches a truncated or altered file
(a corrupt EXR, say) so the entry is recomputed instead of read.

Resumable stages (rendering a drive, training a student) build in ``<key>.partial/``, which
survives a kill: the next attempt continues from the files already there.
"""

from __future__ import annotations

import fcntl
import gzip
import hashlib
import json
import os
import shutil
import socket
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rsd._validate import RsdInputError

__all__ = ["MANIFEST", "ROWS", "StageCache"]

MANIFEST = "manifest.json"
ROWS = "rows.json.gz"
_PLAIN_ROWS = "rows.json"  # entries written before the rows were compressed
_TMP_PREFIX = ".tmp-"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class StageCache:
    """The stage cache rooted at ``root`` (default ``RESULTS/cache``; may be shared by runs)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self._verified: dict[Path, float] = {}

    def entry(self, stage: str, key: str) -> Path:
        """The folder of one task's outputs (it may not exist)."""
        return self.root / stage / key

    # -- reading ----------------------------------------------------------------------------
    def manifest(self, stage: str, key: str) -> dict[str, Any] | None:
        path = self.entry(stage, key) / MANIFEST
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) and isinstance(data.get("files"), dict) else None

    def bad_files(self, stage: str, key: str) -> list[str] | None:
        """Files of the entry whose size or checksum differs from the manifest.

        Returns None when the entry has no readable manifest (absent or unfinished).
        """
        manifest = self.manifest(stage, key)
        if manifest is None:
            return None
        folder = self.entry(stage, key)
        bad = []
        for rel, info in manifest["files"].items():
            path = folder / rel
            try:
                if path.stat().st_size != info["size"] or _sha256(path) != info["sha256"]:
                    bad.append(rel)
            except OSError:
                bad.append(rel)
        return bad

    def verify(self, stage: str, key: str) -> bool:
        """True when the entry exists and every file matches its manifest (memoised per process)."""
        folder = self.entry(stage, key)
        try:
            stamp = (folder / MANIFEST).stat().st_mtime
        except OSError:
            return False
        if self._verified.get(folder) == stamp:
            return True
        if self.bad_files(stage, key) != []:
            return False
        self._verified[folder] = stamp
        return True

    def rows(self, stage: str, key: str) -> dict[str, list[dict[str, Any]]]:
        """The result rows stored with a (verified) entry."""
        path = self.entry(stage, key) / ROWS
        try:
            if path.is_file():
                data = json.loads(gzip.decompress(path.read_bytes()).decode("utf-8"))
            else:
                path = path.with_name(_PLAIN_ROWS)
                data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise RsdInputError(f"{path}: unreadable cached rows ({exc})") from exc
        return dict(data)

    # -- writing ----------------------------------------------------------------------------
    @contextmanager
    def _entry_lock(self, stage: str, key: str) -> Iterator[None]:
        """Serialise builders of one entry (runs sharing a cache); released if the process dies."""
        lock_dir = self.root / stage / ".locks"
        lock_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock_dir / key, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)

    def build(
        self,
        stage: str,
        key: str,
        compute: Callable[[Path], dict[str, list[dict[str, Any]]]],
        *,
        resumable: bool = False,
        info: dict[str, Any] | None = None,
    ) -> tuple[dict[str, list[dict[str, Any]]], bool]:
        """Return the entry's rows, computing it first when it is missing or corrupt.

        ``compute(folder)`` writes the outputs into ``folder`` and returns the rows. Returns
        ``(rows, computed)``; ``computed`` is False when a valid entry was already there.
        """
        final = self.entry(stage, key)
        with self._entry_lock(stage, key):
            if self.verify(stage, key):
                return self.rows(stage, key), False
            if resumable:
                work = final.with_name(f"{key}.partial")
                if final.exists():  # corrupt: keep the good files, drop the bad ones
                    self._salvage(stage, key, work)
                work.mkdir(parents=True, exist_ok=True)
            else:
                name = f"{_TMP_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:8]}-{key}-{socket.gethostname()}"
                work = final.with_name(name)
                shutil.rmtree(work, ignore_errors=True)
                work.mkdir(parents=True)
                if final.exists():
                    shutil.rmtree(final)
            try:
                rows = compute(work)
                self._seal(work, stage, key, rows, info or {})
            except BaseException:
                if not resumable:
                    shutil.rmtree(work, ignore_errors=True)
                raise
            os.replace(work, final)
            self._verified.pop(final, None)
            return rows, True

    def _salvage(self, stage: str, key: str, work: Path) -> None:
        bad = self.bad_files(stage, key) or []
        final = self.entry(stage, key)
        for rel in bad:
            (final / rel).unlink(missing_ok=True)
        (final / MANIFEST).unlink(missing_ok=True)
        if work.exists():
            shutil.rmtree(work)
        os.replace(final, work)

    def _seal(
        self,
        work: Path,
        stage: str,
        key: str,
        rows: dict[str, list[dict[str, Any]]],
        info: dict[str, Any],
    ) -> None:
        blob = json.dumps(rows, sort_keys=True).encode("utf-8")
        (work / ROWS).write_bytes(
            gzip.compress(blob, compresslevel=6, mtime=0)
        )  # mtime 0: same rows, same bytes
        (work / _PLAIN_ROWS).unlink(missing_ok=True)  # a resumed entry's older plain rows
        files = {}
        for path in sorted(work.rglob("*")):
            if path.is_file() and path.name != MANIFEST:
                rel = path.relative_to(work).as_posix()
                files[rel] = {"size": path.stat().st_size, "sha256": _sha256(path)}
        manifest = {"stage": stage, "key": key, "info": info, "files": files}
        tmp = work / f"{MANIFEST}.tmp"
        tmp.write_text(json.dumps(manifest, sort_keys=True, indent=1), encoding="utf-8")
        os.replace(tmp, work / MANIFEST)

    def clean_stale(self) -> int:
        """Remove temporary build folders left by dead processes on this host; returns how many."""
        host = socket.gethostname()
        removed = 0
        if not self.root.is_dir():
            return 0
        for stage_dir in self.root.iterdir():
            if not stage_dir.is_dir():
                continue
            for tmp in stage_dir.glob(f"{_TMP_PREFIX}*"):
                parts = tmp.name[len(_TMP_PREFIX) :].split("-", 3)
                if len(parts) != 4 or parts[3] != host or not parts[0].isdigit():
                    continue
                if not _alive(int(parts[0])):
                    shutil.rmtree(tmp, ignore_errors=True)
                    removed += 1
        return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
