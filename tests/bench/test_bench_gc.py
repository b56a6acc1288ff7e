"""``rsd bench gc``: cache entries no store refers to go, the rest stay and are reused."""

from __future__ import annotations

from pathlib import Path

from bench_toy_stages import run_toy

from rsd.cli import main


def test_gc_removes_only_unreferenced_entries(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    results = tmp_path / "results"
    run_toy(results)
    cache = results / "cache"
    kept = sorted(
        p
        for stage in cache.iterdir()
        if stage.is_dir()
        for p in stage.iterdir()
        if p.is_dir() and not p.name.startswith(".")
    )
    stage = kept[0].parent
    orphan = stage / ("0" * 16)
    (orphan / "sub").mkdir(parents=True)
    (orphan / "sub" / "x.bin").write_bytes(b"x" * 1000)
    partial = stage / ("1" * 16 + ".partial")
    partial.mkdir()
    assert main(["bench", "gc", str(results), "--dry-run"]) == 0
    assert "would remove 1 cache entry" in capsys.readouterr().out and orphan.exists()
    assert main(["bench", "gc", str(results)]) == 0
    assert "removed 1 cache entry" in capsys.readouterr().out
    assert not orphan.exists() and partial.exists()
    assert all(p.exists() for p in kept)
    again = run_toy(results)  # everything still cached: nothing recomputed
    assert sum(s.computed for s in again.stages.values()) == 0
    assert main(["bench", "gc", str(tmp_path / "nowhere")]) == 2
