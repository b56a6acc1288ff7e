"""Performance benchmark of a suite's real-KITTI part at full KITTI resolution (1242×375).

Writes (untimed) a KITTI-layout fixture with ``rsd.testing.write_kitti_root``: the first
N_test frames of ``eigen_benchmark`` and the first N_train frames of ``eigen_train`` (on the
cameras of the suite's ``[kitti] train_sides``, by default the left one) at 1242×375, with both teachers' predictions as ``.npy``. One fixture serves every size
(the largest N_test and N_train); a size picks its frames with the suite's ``[kitti] frames`` and
``train_frames``. The suite is ``tests/bench/suites/tiny_kitti.toml``'s synthetic part (two tiny
drives at 64×24: negligible, the same at every size) with the calibration methods ``baseline,
mse, masked_mse, ransac, masked_ransac`` in depth space at the paper's parameters, a
``[student]`` (preset ``quick``, label sources ``baseline`` and ``masked_ransac``, 1 epoch, batch 4,
input 128×416, ``max_frames`` = the largest N_train so no size is subsampled) and the ``[kitti]``
table with ``train_split = "eigen_train"``.

Each size runs in its own ``rsd bench run --kitti ROOT --workers 2`` process (a fresh results
directory; :func:`bench.perf_bench.run_bench`). Reported per size:

* wall time and peak memory (RSS summed over the runner and its workers, sampled every 0.1 s; also
  its anonymous part, which leaves out pages of memory-mapped files: the students' resized frames
  are memory-mapped, and the pages they touch count as resident until the kernel drops them), the
  ratio largest / smallest size of the peak and its growth in MiB per 100 KITTI frames: memory
  should stay flat as the number of KITTI frames grows;
* per stage, from the KITTI tasks only (the ``tasks`` rows whose label starts with ``kitti``):
  tasks, summed task seconds and frames / summed task seconds, where the frames of a stage are
  ``teachers``, ``pseudo_labels``: every KITTI frame (evaluation + training), ``evaluation``: the
  evaluation frames, ``student``: the training frames × students (frames trained on per task
  second, one epoch; a task also scores the evaluation frames); for ``pseudo_labels`` also frames
  per second of its wall span (first KITTI label task start to last end, ±1 s: the store keeps
  finish times in whole seconds);
* the KITTI students' training time (``students.train_s`` of the ``kitti:`` rows);
* the cache's disk use of the KITTI tasks (``RESULTS/cache/<stage>/<key>``): teachers, pseudo-labels
  and evaluation per KITTI frame, the student's run folder (model, checkpoints) per student.

Prints a table and writes JSON with the commit, versions, CPU count, threads and the load average
before and after (other processes on the machine slow the figures; the load says how much).

Usage::

    python bench/perf_kitti.py [--sizes 20x50,20x200,20x800] [--json bench/results/perf_kitti.json] [--keep DIR]

The default sizes take about 6 minutes on 2 idle cores and need about 8 GB of disk (fixture 5 MB and
results about 4 MB per KITTI frame; each size's results are removed once measured unless ``--keep``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sqlite3
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.perf_bench import _as_toml, run_bench  # noqa: E402

KITTI_SIZE = (1242, 375)  # (W, H)
METHODS = ["baseline", "mse", "masked_mse", "ransac", "masked_ransac"]
LABEL_SOURCES = ["baseline", "masked_ransac"]
STAGES = ("teachers", "pseudo_labels", "evaluation", "student")


def parse_sizes(text: str) -> list[tuple[int, int]]:
    """``"20x50,20x200"`` -> ``[(20, 50), (20, 200)]`` (evaluation frames × training frames)."""
    sizes = []
    for part in text.split(","):
        test, _, train = part.strip().lower().partition("x")
        sizes.append((int(test), int(train)))
    if len(sizes) < 2 or any(t < 1 or n < 1 for t, n in sizes):
        raise SystemExit(f"--sizes {text!r}: expected at least two TESTxTRAIN sizes, each >= 1")
    return sizes


def write_fixture(root: Path, n_test: int, n_train: int, train_sides: str) -> dict[str, Any]:
    """The KITTI-layout fixture at full resolution; returns what it holds and how long it took.

    Training frames are the first ``n_train`` of ``eigen_train`` on the cameras the suite trains on
    (``[kitti] train_sides``): the split names each frame once per camera."""
    from rsd.datasets.kitti import read_split
    from rsd.testing import write_kitti_root

    test = read_split("eigen_benchmark")[:n_test]
    train = [f for f in read_split("eigen_train") if f.side in train_sides][:n_train]
    start = time.perf_counter()
    write_kitti_root(root, [*test, *train], size=KITTI_SIZE)
    seconds = time.perf_counter() - start
    size = sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    return {
        "test_frames": len(test),
        "train_frames": len(train),
        "train_sides": train_sides,
        "size": list(KITTI_SIZE),
        "write_s": seconds,
        "disk_mib": size / 2**20,
    }


def kitti_suite(folder: Path, n_test: int, n_train: int, max_train: int) -> tuple[Path, str]:
    """tiny_kitti's synthetic part plus the benchmark's calibration, student and [kitti] tables.

    Returns the suite file and the cameras its students train on (``[kitti] train_sides``; both
    for a version of rsd without that key)."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    from rsd.bench.suite import suite_from_dict

    data = tomllib.loads((ROOT / "tests" / "bench" / "suites" / "tiny_kitti.toml").read_text())
    data["suite"]["name"] = f"perf_kitti_{n_test}x{n_train}"
    data["suite"]["description"] = (
        "bench/perf_kitti.py: tiny synthetic part + full-resolution KITTI fixture"
    )
    data["calibration"] = {
        "methods": METHODS, "spaces": ["depth"],
        "params": {"iterations": 1000, "sample_size": 50, "threshold": 0.1, "low": 10, "high": 90},
    }  # fmt: skip
    data["student"] = {
        "preset": "quick", "label_sources": LABEL_SOURCES, "space": "depth",
        "params": {"epochs": 1, "batch_size": 4, "input_size": [128, 416], "max_frames": max_train},
    }  # fmt: skip
    data["kitti"].update(frames=n_test, train_split="eigen_train", train_frames=n_train)
    suite = suite_from_dict(data, source="perf_kitti")  # validated before the run
    path = _as_toml(suite.to_dict(), folder / f"{data['suite']['name']}.toml")
    if (
        suite_from_dict(tomllib.loads(path.read_text()), source=str(path)).content_hash
        != suite.content_hash
    ):
        raise SystemExit(f"{path}: the written suite does not read back as the one built")
    return path, getattr(suite.kitti, "train_sides", "lr")


def _iso(text: str) -> float:
    return datetime.fromisoformat(text).timestamp()


def kitti_figures(results: Path, run_id: str) -> dict[str, Any]:
    """Per-stage figures of the KITTI tasks of one run, the KITTI students and the cache's disk use."""
    con = sqlite3.connect(results / "results.sqlite")
    q = con.execute
    n_test = q("SELECT COUNT(*) FROM frames WHERE dataset = 'kitti' AND split = 'test'").fetchone()[
        0
    ]
    n_train = q(
        "SELECT COUNT(*) FROM frames WHERE dataset = 'kitti' AND split = 'train'"
    ).fetchone()[0]
    failed = q("SELECT stage, label, error FROM tasks WHERE status != 'done'").fetchall()
    rows = q(
        "SELECT key, stage, wall_s, cpu_s, finished_at FROM tasks WHERE run_id = ? AND label LIKE 'kitti%' "
        "AND status = 'done'",
        (run_id,),
    ).fetchall()
    students = [
        {"student_id": sid, "status": status, "train_s": train_s, "n_train": n}
        for sid, status, train_s, n in q("SELECT student_id, status, train_s, n_train FROM students "
                                         "WHERE student_id LIKE 'kitti:%' ORDER BY student_id")
    ]  # fmt: skip
    spans = {
        stage: span
        for stage, span in q("SELECT stage, wall_s FROM stage_timings WHERE run_id = ?", (run_id,))
    }
    con.close()
    n_students = len(students)
    frames_of = {
        "teachers": n_test + n_train,
        "pseudo_labels": n_test + n_train,
        "evaluation": n_test,
        "student": n_train * n_students,
    }
    stages: dict[str, Any] = {}
    cache_bytes = 0
    for stage in STAGES:
        mine = [r for r in rows if r[1] == stage]
        task_s = sum(r[2] or 0.0 for r in mine)
        cpu_s = sum(r[3] or 0.0 for r in mine)
        disk = 0
        for key, *_ in mine:
            folder = results / "cache" / stage / key
            if folder.is_dir():
                disk += sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())
        cache_bytes += disk
        s: dict[str, Any] = {
            "n_tasks": len(mine), "frames": frames_of[stage], "task_s": task_s, "cpu_s": cpu_s,
            "frames_per_s": frames_of[stage] / task_s if task_s else None,
            "frames_per_cpu_s": frames_of[stage] / cpu_s if cpu_s else None,
            "stage_span_s": spans.get(stage), "cache_mib": disk / 2**20,
        }  # fmt: skip
        if mine:
            first = min(_iso(r[4]) - (r[2] or 0.0) for r in mine)
            last = max(_iso(r[4]) for r in mine)
            s["kitti_span_s"] = last - first
            s["frames_per_span_s"] = frames_of[stage] / (last - first) if last > first else None
        stages[stage] = s
    n_frames = n_test + n_train
    per_frame = sum(stages[s]["cache_mib"] for s in ("teachers", "pseudo_labels", "evaluation"))
    return {
        "kitti_test_frames": n_test, "kitti_train_frames": n_train, "stages": stages, "students": students,
        "cache_mib": cache_bytes / 2**20,
        # The per-frame stages' entries over the KITTI frames; a student's run folder (model and
        # checkpoints) does not grow with the frames, so it is given per student instead.
        "cache_mib_per_frame": per_frame / n_frames if n_frames else None,
        "student_cache_mib_per_student": stages["student"]["cache_mib"] / n_students if n_students else None,
        "failed_tasks": [list(f) for f in failed],
    }  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--sizes",
        type=parse_sizes,
        default=parse_sizes("20x50,20x200,20x800"),
        help="KITTI sizes, evaluation x training frames, smallest first (default 20x50,20x200,20x800)",
    )
    parser.add_argument("--json", type=Path, default=ROOT / "bench" / "results" / "perf_kitti.json")
    parser.add_argument(
        "--keep",
        type=Path,
        help="keep the fixture and run folders here instead of a temporary folder",
    )
    args = parser.parse_args()
    from rsd.provenance import environment, load_average

    sizes: list[tuple[int, int]] = args.sizes
    work = Path(args.keep or tempfile.mkdtemp(prefix="rsd-perf-kitti-"))
    work.mkdir(parents=True, exist_ok=True)
    max_test, max_train = max(t for t, _ in sizes), max(n for _, n in sizes)
    suites = {f"{t}x{n}": kitti_suite(work, t, n, max_train) for t, n in sizes}
    sides = {s for _, s in suites.values()}.pop()
    kitti = work / "kitti"
    shutil.rmtree(kitti, ignore_errors=True)
    print(
        f"writing the KITTI fixture ({max_test} + {max_train} frames at {KITTI_SIZE[0]}x{KITTI_SIZE[1]}, "
        f"training cameras {sides!r}) in {kitti} …",
        flush=True,
    )
    fixture = write_fixture(kitti, max_test, max_train, sides)
    print(f"  {fixture['write_s']:.0f} s, {fixture['disk_mib']:.0f} MiB", flush=True)

    out: dict[str, Any] = {
        "env": environment(full=True),
        "fixture": fixture,
        "sizes": [list(s) for s in sizes],
        "runs": {},
    }
    runs = out["runs"]
    for n_test, n_train in sizes:
        name = f"{n_test}x{n_train}"
        suite = suites[name][0]
        results = work / f"results-{name}"
        shutil.rmtree(results, ignore_errors=True)
        print(f"running {name} (evaluation x training frames) …", flush=True)
        r = run_bench(suite, results, workers=2, extra_args=["--kitti", kitti])
        r["load_after"] = load_average()
        r["kitti"] = kitti_figures(results, r["run_id"])
        if r["kitti"]["failed_tasks"]:
            print(
                f"  {len(r['kitti']['failed_tasks'])} task(s) failed, e.g. {r['kitti']['failed_tasks'][0]}"
            )
        print(f"  {r['wall_s']:.0f} s, peak {r['peak_rss_mib']:.0f} MiB", flush=True)
        runs[name] = r
        if args.keep is None:
            shutil.rmtree(
                results, ignore_errors=True
            )  # ~2 MB per pseudo-label: do not pile them up
    out["load_after"] = load_average()
    small, large = runs[f"{sizes[0][0]}x{sizes[0][1]}"], runs[f"{sizes[-1][0]}x{sizes[-1][1]}"]
    out["peak_rss_ratio_large_vs_small"] = large["peak_rss_mib"] / small["peak_rss_mib"]
    out["peak_anon_ratio_large_vs_small"] = large["peak_anon_mib"] / small["peak_anon_mib"]
    n_small = small["kitti"]["kitti_test_frames"] + small["kitti"]["kitti_train_frames"]
    n_large = large["kitti"]["kitti_test_frames"] + large["kitti"]["kitti_train_frames"]
    out["frames_ratio_large_vs_small"] = n_large / n_small
    growth = {
        k: 100 * (large[k] - small[k]) / (n_large - n_small) if n_large > n_small else None
        for k in ("peak_rss_mib", "peak_anon_mib")
    }
    out["peak_rss_mib_per_100_frames"] = growth["peak_rss_mib"]
    out["peak_anon_mib_per_100_frames"] = growth["peak_anon_mib"]

    print(
        f"\n{'size':<10}{'KITTI frames':>13}{'wall s':>8}{'peak MiB':>10}{'anon MiB':>10}{'cache MiB/frame':>17}"
        f"{'MiB/student':>13}"
    )
    for name, r in runs.items():
        k = r["kitti"]
        print(
            f"{name:<10}{k['kitti_test_frames']:>6} + {k['kitti_train_frames']:<4}{r['wall_s']:>8.1f}"
            f"{r['peak_rss_mib']:>10.0f}{r['peak_anon_mib']:>10.0f}{k['cache_mib_per_frame'] or 0:>17.2f}"
            f"{k['student_cache_mib_per_student'] or 0:>13.1f}"
        )
    print(
        "\nKITTI tasks per stage: frames / summed task s (student: training frames x students, 1 epoch)"
    )
    for name, r in runs.items():
        print(f"  {name}")
        for stage, s in r["kitti"]["stages"].items():
            fps = s["frames_per_s"] or float("nan")
            extra = ""
            if stage == "pseudo_labels" and s.get("frames_per_span_s"):
                extra = f"  {s['frames_per_span_s']:.2f} frames/s of its {s['kitti_span_s']:.0f} s wall span"
            print(
                f"    {stage:<14}{s['n_tasks']:>5} tasks {s['frames']:>5} frames {s['task_s']:>8.1f} task-s "
                f"{fps:>8.2f} frames/s{extra}"
            )
        for st in r["kitti"]["students"]:
            print(
                f"    {st['student_id']:<34} {st['status']:<5} train {st['train_s'] or 0:>6.1f} s on {st['n_train']} frames"
            )
    print(
        f"\npeak RSS {sizes[-1][0]}x{sizes[-1][1]} / {sizes[0][0]}x{sizes[0][1]}: "
        f"{out['peak_rss_ratio_large_vs_small']:.2f}x (anonymous {out['peak_anon_ratio_large_vs_small']:.2f}x) "
        f"for {out['frames_ratio_large_vs_small']:.2f}x the KITTI frames; "
        f"{growth['peak_rss_mib'] or 0:+.1f} MiB (anonymous {growth['peak_anon_mib'] or 0:+.1f} MiB) per 100 frames"
    )
    print(
        f"load average before {out['env']['load'][0]:.1f}, after {out['load_after'][0]:.1f} "
        f"on {os.cpu_count()} CPUs (higher than the CPU count = other work shared the machine)"
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=1, default=str))
    print(f"wrote {args.json}")
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
