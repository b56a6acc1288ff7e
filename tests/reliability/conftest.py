"""Fixtures of the reliability tests: a full and a read-only file system (tiny tmpfs mounts).

Mounting needs root (and a kernel that lets this container mount tmpfs); elsewhere the tests
that need a real full or read-only file system are skipped, and the monkeypatched variants of
the same checks still run.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # _net, _fs

from _fs import fill


def _mount(target: Path, options: str) -> bool:
    if os.geteuid() != 0:
        return False
    target.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(target)],
        capture_output=True,
        check=False,
    )
    return done.returncode == 0


def _umount(target: Path) -> None:
    subprocess.run(["umount", "-l", str(target)], capture_output=True, check=False)


@pytest.fixture
def full_disk(tmp_path: Path) -> Iterator[Path]:
    """A folder on a 64 KiB tmpfs filled to the last byte."""
    mnt = tmp_path / "full"
    if not _mount(mnt, "size=64k"):
        pytest.skip("needs root and tmpfs mounts (a real full file system)")
    try:
        fill(mnt)
        with pytest.raises(OSError) as info:
            (mnt / "probe").write_bytes(b"x")
        assert info.value.errno == errno.ENOSPC
        (mnt / "probe").unlink(missing_ok=True)
        yield mnt
    finally:
        _umount(mnt)


@pytest.fixture
def small_fs(tmp_path: Path) -> Iterator[Path]:
    """A folder on an empty 1 MiB tmpfs (fill it with :func:`fill`)."""
    mnt = tmp_path / "small"
    if not _mount(mnt, "size=1m"):
        pytest.skip("needs root and tmpfs mounts (a real full file system)")
    try:
        yield mnt
    finally:
        _umount(mnt)


@pytest.fixture
def readonly_fs(tmp_path: Path) -> Iterator[Path]:
    """A folder on a read-only tmpfs."""
    mnt = tmp_path / "ro"
    if not _mount(mnt, "size=64k,ro"):
        pytest.skip("needs root and tmpfs mounts (a real read-only file system)")
    try:
        yield mnt
    finally:
        _umount(mnt)
