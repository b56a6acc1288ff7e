"""Atomic writes for every format: a full disk, a read-only file system, a folder in the way.

Each write either leaves the complete file at the target or leaves the target as it was (no
0-byte file, no temporary file), and a file-system failure is one RsdOutputError naming the path
and the cause. JSON is strict (NaN -> null).
"""

from __future__ import annotations

import errno
import json
from pathlib import Path

import numpy as np
import pytest
from _fs import fill

import rsd.io as io
import rsd.io.depth
from rsd._validate import RsdError, RsdInputError, RsdOutputError
from rsd.results.writer import ResultsStore

DEPTH = np.full((16, 24), 7.5, dtype=np.float32)
WRITERS = {
    "exr": lambda p: io.write_depth(p.with_suffix(".exr"), DEPTH),
    "png": lambda p: io.write_depth(p.with_suffix(".png"), DEPTH),
    "npy": lambda p: io.write_depth(p.with_suffix(".npy"), DEPTH),
    "rgb": lambda p: io.write_rgb(p.with_suffix(".png"), np.zeros((16, 24, 3), np.uint8)),
    "labels": lambda p: io.write_labels(p.with_suffix(".png"), np.zeros((16, 24), np.uint8)),
    "json": lambda p: io.write_json_atomic(p.with_suffix(".json"), {"a": list(range(4000))}),
    "bytes": lambda p: io.write_bytes_atomic(p.with_suffix(".svg"), b"<svg/>" * 2000),
}


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name != "filler")


@pytest.mark.parametrize("kind", sorted(WRITERS))
def test_full_disk_is_one_clear_error_and_leaves_nothing(full_disk: Path, kind: str) -> None:
    with pytest.raises(RsdOutputError, match=r"cannot write: disk full") as info:
        WRITERS[kind](full_disk / "x")
    assert str(full_disk) in str(info.value)
    assert _leftovers(full_disk) == []  # no 0-byte target, no .tmp


@pytest.mark.parametrize("kind", sorted(WRITERS))
def test_read_only_file_system_is_one_clear_error(readonly_fs: Path, kind: str) -> None:
    with pytest.raises(RsdOutputError, match=r"read-only file system"):
        WRITERS[kind](readonly_fs / "x")


def test_exr_writer_failing_silently_is_caught(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The OpenEXR binding returns normally and leaves 0 bytes when the disk fills up.
    monkeypatch.setattr(rsd.io.depth, "_write_exr", lambda tmp, depth: tmp.write_bytes(b""))
    target = tmp_path / "d.exr"
    with pytest.raises(RsdOutputError, match=r"d\.exr: cannot write"):
        io.write_depth(target, DEPTH)
    assert _leftovers(tmp_path) == []
    # A truncated file (not empty) is caught by the read-back.
    monkeypatch.setattr(
        rsd.io.depth, "_write_exr", lambda tmp, depth: tmp.write_bytes(b"v/1\x01\x02\x00" * 3)
    )
    with pytest.raises(RsdOutputError, match=r"incomplete file"):
        io.write_depth(target, DEPTH)
    assert _leftovers(tmp_path) == []


def test_enospc_from_the_writer_becomes_disk_full(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def full(tmp: Path, depth: np.ndarray) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    old = tmp_path / "d.npy"
    io.write_depth(old, DEPTH * 0 + 1)
    monkeypatch.setattr(rsd.io.depth, "_write_npy", full)
    with pytest.raises(RsdOutputError, match=r"d\.npy: cannot write: disk full"):
        io.write_depth(old, DEPTH)
    np.testing.assert_array_equal(io.read_depth(old), 1.0)  # the old file is intact
    assert _leftovers(tmp_path) == ["d.npy"]


def test_target_is_a_folder_or_below_a_file(tmp_path: Path) -> None:
    (tmp_path / "dir.exr").mkdir()
    with pytest.raises(RsdOutputError, match=r"dir\.exr: cannot write: is a folder"):
        io.write_depth(tmp_path / "dir.exr", DEPTH)
    (tmp_path / "file").write_text("x")
    with pytest.raises(RsdOutputError, match=r"cannot write: .*(not a folder|file)"):
        io.write_json_atomic(tmp_path / "file" / "x.json", {})
    assert isinstance(RsdOutputError("x"), RsdError) and isinstance(RsdOutputError("x"), OSError)


def test_json_is_strict(tmp_path: Path) -> None:
    path = io.write_json_atomic(tmp_path / "m.json", {
        "nan": float("nan"), "inf": np.float32("inf"), "arr": np.array([1.0, np.nan]), "ok": 2.5,
    })  # fmt: skip
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text

    def refuse(name: str) -> None:
        raise AssertionError(f"non-strict JSON token {name}")

    assert json.loads(text, parse_constant=refuse) == {
        "nan": None,
        "inf": None,
        "arr": [1.0, None],
        "ok": 2.5,
    }
    with pytest.raises(RsdInputError, match="cannot write as JSON"):
        io.write_json_atomic(tmp_path / "bad.json", {"x": object()})
    assert not (tmp_path / "bad.json").exists()


def test_empty_maps_are_refused_on_read_and_write(tmp_path: Path) -> None:
    for ext in (".exr", ".png", ".npy"):
        with pytest.raises(RsdInputError, match="non-empty depth map"):
            io.write_depth(tmp_path / f"e{ext}", np.zeros((0, 0), np.float32))
    np.save(tmp_path / "e.npy", np.zeros((0, 0), np.float32))
    with pytest.raises(RsdInputError, match="non-empty depth map"):
        io.read_depth(tmp_path / "e.npy")
    with pytest.raises(RsdInputError, match="non-empty image"):
        io.write_rgb(tmp_path / "e.png", np.zeros((0, 4, 3), np.uint8))


def test_store_on_a_full_disk_says_disk_full(small_fs: Path) -> None:
    with ResultsStore(small_fs / "r") as store:
        fill(small_fs)
        task = {
            "key": "k",
            "stage": "evaluation",
            "label": "x" * 20000,
            "status": "done",
            "run_id": "r",
            "finished_at": "2026-01-01T00:00:00+00:00",
        }
        with pytest.raises(RsdOutputError, match=r"results\.sqlite: cannot write: disk full"):
            for i in range(50):
                store.write_task({**task, "key": f"k{i}"})


def test_store_on_a_read_only_file_system(readonly_fs: Path) -> None:
    with pytest.raises(RsdOutputError, match=r"read-only file system"):
        ResultsStore(readonly_fs / "r")
