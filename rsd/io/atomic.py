"""Atomic writes: a temporary file in the target folder, fsync, a check, a rename.

The temporary file is flushed to disk (``fsync``), checked (non-empty, and a ``verify`` read-back
for writers that report no error when the disk fills up, such as OpenEXR) and renamed onto the
target (``os.replace``, atomic on POSIX), so a reader never sees half a file and a failed write
leaves the target as it was; missing parent folders are created. A write that fails for a reason
of the file system (disk full, read-only, no permission, the target is a folder) raises
:class:`~rsd._validate.RsdOutputError` naming the path and the cause.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from rsd._validate import RsdInputError, RsdOutputError, output_error
from rsd.io.paths import PathLike, _path


def _free_bytes(folder: Path) -> int | None:
    try:
        st = os.statvfs(folder)
    except (OSError, AttributeError):
        return None
    return st.f_bavail * st.f_frsize


def _fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (POSIX; a no-op where folders cannot be opened)."""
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


def _check_written(
    tmp: Path, path: Path, verify: Callable[[Path], None] | None, *, nonempty: bool
) -> None:
    """fsync ``tmp`` and check it is not empty (and passes ``verify``); raise RsdOutputError."""
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
        size = os.fstat(fh.fileno()).st_size
    try:
        if nonempty and size == 0:
            raise RsdInputError("the writer produced an empty file")
        if verify is not None:
            verify(tmp)
    except RsdInputError as exc:
        free = _free_bytes(tmp.parent)
        full = free is not None and free < max(4096, size)
        cause = "disk full (no space left on the device)" if full else f"incomplete file ({exc})"
        raise RsdOutputError(f"{path}: cannot write: {cause}") from exc


@contextlib.contextmanager
def _atomic_target(
    path: Path, *, verify: Callable[[Path], None] | None = None, nonempty: bool = True
) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it onto ``path`` if the block succeeds.

    The block writes the temporary file; it is then flushed to disk (``fsync``), checked to be
    non-empty and to pass ``verify`` (a read-back, for writers that fail silently, e.g. OpenEXR
    on a full disk), and renamed onto ``path``. On any failure the temporary file is removed and
    ``path`` is left as it was. An ``OSError`` (disk full, read-only file system, no permission,
    ``path`` is a folder) becomes :class:`~rsd._validate.RsdOutputError` naming the path and cause.
    """
    try:
        if path.is_dir():
            raise RsdOutputError(f"{path}: cannot write: is a folder, expected a file")
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except RsdOutputError:
        raise
    except FileExistsError as exc:  # mkdir: a parent path exists as a file
        raise output_error(
            path, NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR))
        ) from exc
    except OSError as exc:
        raise output_error(path, exc) from exc
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        _check_written(tmp, path, verify, nonempty=nonempty)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; outputs are ordinary data files
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError) and not isinstance(exc, RsdOutputError):
            raise output_error(path, exc) from exc
        raise
    _fsync_dir(path.parent)


def write_bytes_atomic(path: PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename).

    Raises
    ------
    RsdOutputError
        Disk full, read-only file system, no permission, or ``path`` is a folder.
    """
    p = _path(path)
    with _atomic_target(p, nonempty=bool(data)) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
    return p
