"""The content-addressed stage cache: atomic entries, checksums, corrupt entries recomputed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rsd.bench.cache import StageCache
from rsd.bench.tasks import derive_seed, task_key


def _writer(calls: list[Path], value: float = 1.0):  # type: ignore[no-untyped-def]
    def compute(out: Path) -> dict[str, list[dict[str, object]]]:
        calls.append(out)
        np.save(out / "a.npy", np.full((4, 4), value, np.float32))
        (out / "sub").mkdir(exist_ok=True)
        (out / "sub" / "b.txt").write_text("hello")
        return {"metrics": [{"value": value}]}

    return compute


def test_build_once_then_reuse(tmp_path: Path) -> None:
    cache = StageCache(tmp_path)
    calls: list[Path] = []
    rows, computed = cache.build("render", "k1", _writer(calls))
    assert computed and rows == {"metrics": [{"value": 1.0}]}
    rows2, computed2 = cache.build("render", "k1", _writer(calls))
    assert not computed2 and rows2 == rows and len(calls) == 1
    entry = cache.entry("render", "k1")
    assert sorted(p.name for p in entry.iterdir()) == [
        "a.npy",
        "manifest.json",
        "rows.json.gz",
        "sub",
    ]
    assert not [p for p in (tmp_path / "render").iterdir() if p.name.startswith(".tmp-")]


def test_truncated_file_is_detected_and_recomputed(tmp_path: Path) -> None:
    cache = StageCache(tmp_path)
    calls: list[Path] = []
    cache.build("render", "k1", _writer(calls))
    target = cache.entry("render", "k1") / "a.npy"
    target.write_bytes(target.read_bytes()[:40])  # truncated
    fresh = StageCache(tmp_path)  # a new process: nothing memoised
    assert fresh.bad_files("render", "k1") == ["a.npy"]
    assert not fresh.verify("render", "k1")
    _, computed = fresh.build("render", "k1", _writer(calls))
    assert computed and fresh.verify("render", "k1")
    assert np.load(target).shape == (4, 4)


def test_same_size_corruption_is_caught_by_checksum(tmp_path: Path) -> None:
    cache = StageCache(tmp_path)
    cache.build("render", "k1", _writer([]))
    target = cache.entry("render", "k1") / "sub" / "b.txt"
    target.write_text("jello")
    assert StageCache(tmp_path).bad_files("render", "k1") == ["sub/b.txt"]


def test_resumable_build_keeps_partial_work_and_good_files(tmp_path: Path) -> None:
    cache = StageCache(tmp_path)
    seen: list[list[str]] = []

    def compute(out: Path) -> dict[str, list[dict[str, object]]]:
        seen.append(sorted(p.name for p in out.iterdir()))
        for name in ("f0", "f1"):
            if not (out / name).exists():
                if name == "f1" and len(seen) == 1:
                    raise RuntimeError("killed half-way")
                (out / name).write_text(name)
        return {}

    with pytest.raises(RuntimeError):
        cache.build("render", "k", compute, resumable=True)
    assert not cache.entry("render", "k").exists()
    cache.build("render", "k", compute, resumable=True)
    assert seen[1] == ["f0"]  # the second attempt continued from the first one's file
    (cache.entry("render", "k") / "f1").write_text("XX")  # corrupt one frame of the finished entry
    fresh = StageCache(tmp_path)
    fresh.build("render", "k", compute, resumable=True)
    assert seen[2] == ["f0", "rows.json.gz"]  # the good frame was kept, the bad one removed
    assert (cache.entry("render", "k") / "f1").read_text() == "f1"


def test_keys_and_seeds_are_content_derived() -> None:
    a = task_key("teachers", "1", {"rate": 0.1, "frame": "f"}, {"render": "r"})
    assert a == task_key(
        "teachers", "1", {"frame": "f", "rate": 0.1}, {"render": "r"}
    )  # order-free
    assert a != task_key("teachers", "1", {"frame": "f", "rate": 0.2}, {"render": "r"})
    assert a != task_key(
        "teachers", "2", {"frame": "f", "rate": 0.1}, {"render": "r"}
    )  # code version
    assert a != task_key("teachers", "1", {"frame": "f", "rate": 0.1}, {"render": "r2"})  # an input
    assert derive_seed(0, "x", "f1") == derive_seed(0, "x", "f1") != derive_seed(0, "x", "f2")
    assert 0 <= derive_seed(1, 2, 3) < 2**31


def test_rows_are_compressed_and_old_plain_rows_still_read(tmp_path: Path) -> None:
    import gzip
    import hashlib
    import json

    cache = StageCache(tmp_path)
    rows = {
        "metrics": [
            {"frame_id": "urban/s0/f000000", "metric": "abs_rel", "value": i / 7}
            for i in range(500)
        ]
    }
    cache.build("evaluation", "k", lambda out: rows)
    entry = cache.entry("evaluation", "k")
    plain = json.dumps(rows, sort_keys=True).encode()
    packed = (entry / "rows.json.gz").read_bytes()
    assert json.loads(gzip.decompress(packed)) == rows and len(packed) < len(plain) / 5
    # An entry sealed before the rows were compressed holds rows.json: still valid, still read.
    (entry / "rows.json.gz").unlink()
    (entry / "rows.json").write_bytes(plain)
    manifest = json.loads((entry / "manifest.json").read_text())
    manifest["files"] = {
        "rows.json": {"size": len(plain), "sha256": hashlib.sha256(plain).hexdigest()}
    }
    (entry / "manifest.json").write_text(json.dumps(manifest))
    old = StageCache(tmp_path)
    assert old.verify("evaluation", "k") and old.build("evaluation", "k", lambda out: {}) == (
        rows,
        False,
    )
