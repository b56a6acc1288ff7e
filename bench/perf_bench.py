"""Performance benchmark of the bench runner on the ``quick`` suite.

Measures, each run in its own ``rsd bench run`` process (so imports and worker start-up count):

* wall time of ``quick`` **cold** (empty results directory and cache) and **warm** (renders
  cached: a new results directory whose cache already holds the renders, everything else
  recomputed), and **rerun** (the same results directory again: nothing left to do);
* frames per second per stage (frames of the suite / summed task seconds of the stage);
* peak memory (RSS summed over the runner and its workers, sampled every 0.1 s) at two suite
  sizes (``quick`` and ``quick`` with twice the frames per drive), to show it stays flat;
* the speed-up of 2 workers over 1 (warm runs, so rendering does not dominate).

Prints a table and writes JSON with the commit, versions, CPU count, threads and the load average
before and after (other processes on the machine slow the figures; the load says how much).

Usage::

    python bench/perf_bench.py [--json bench/results/perf_bench.json] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PAGE = os.sysconf("SC_PAGE_SIZE")


def _tree_mem(root_pid: int) -> tuple[int, int]:
    """Resident bytes of ``root_pid`` and all its descendants, and the anonymous part of them
    (resident minus file-backed/shared pages: memory-mapped files read by a task do not count)."""
    parent: dict[int, int] = {}
    rss: dict[int, int] = {}
    anon: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        pid = int(entry)
        try:
            with open(f"/proc/{pid}/stat") as fh:
                stat = fh.read()
            with open(f"/proc/{pid}/statm") as fh:
                statm = fh.read().split()
            resident, shared = int(statm[1]), int(statm[2])
        except (OSError, ValueError, IndexError):
            continue
        parent[pid] = int(stat[stat.rindex(")") + 2 :].split()[1])
        rss[pid] = resident * PAGE
        anon[pid] = (resident - shared) * PAGE
    total, total_anon, stack = 0, 0, [root_pid]
    children: dict[int, list[int]] = {}
    for pid, ppid in parent.items():
        children.setdefault(ppid, []).append(pid)
    while stack:
        pid = stack.pop()
        total += rss.get(pid, 0)
        total_anon += anon.get(pid, 0)
        stack.extend(children.get(pid, []))
    return total, total_anon


def run_bench(suite: str | Path, results: Path, *, workers: int, cache: Path | None = None, report: bool = False,
              extra_args: Sequence[str] = ()) -> dict[str, Any]:
    """One ``rsd bench run`` in a subprocess: wall time, peak tree RSS, per-stage timings.

    ``extra_args`` go to the command line as they are (e.g. ``["--kitti", ROOT]``). Besides
    ``peak_rss_mib`` the result has ``peak_anon_mib`` (the anonymous part) and ``run_id``.
    """
    cmd = [sys.executable, "-m", "rsd.cli", "bench", "run", str(suite), "--results", str(results),
           "--workers", str(workers)]
    cmd += ["--report-out", str(results / "report")] if report else ["--no-report"]
    if cache is not None:
        cmd += ["--cache", str(cache)]
    cmd += [str(a) for a in extra_args]
    env = {**os.environ, "RSD_PROGRESS": "0"}
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    peak = peak_anon = 0
    stop = threading.Event()

    def sample() -> None:
        nonlocal peak, peak_anon
        while not stop.is_set():
            rss, anon = _tree_mem(proc.pid)
            peak, peak_anon = max(peak, rss), max(peak_anon, anon)
            stop.wait(0.1)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    out, _ = proc.communicate()
    wall = time.perf_counter() - start
    stop.set()
    sampler.join()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{out}")
    con = sqlite3.connect(results / "results.sqlite")
    run_id = con.execute("SELECT run_id FROM runs ORDER BY started_at DESC, rowid DESC LIMIT 1").fetchone()[0]
    stages = {
        stage: {"n_tasks": n, "span_s": span, "task_s": task_s, "cpu_s": cpu_s}
        for stage, n, span, task_s, cpu_s in con.execute(
            "SELECT stage, n_tasks, wall_s, task_s, cpu_s FROM stage_timings WHERE run_id = ?", (run_id,)
        )
    }
    n_frames = con.execute("SELECT COUNT(*) FROM frames").fetchone()[0]
    con.close()
    for s in stages.values():
        s["frames_per_s"] = (n_frames / s["task_s"]) if s["task_s"] else None
        s["frames_per_cpu_s"] = (n_frames / s["cpu_s"]) if s["cpu_s"] else None
    return {"wall_s": wall, "peak_rss_mib": peak / 2**20, "peak_anon_mib": peak_anon / 2**20, "frames": n_frames,
            "workers": workers, "stages": stages, "run_id": run_id}


def doubled_suite(folder: Path) -> Path:
    """``quick`` with twice the frames per drive (same everything else)."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    data = tomllib.loads((ROOT / "rsd" / "data" / "suites" / "quick.toml").read_text())
    for d in data["drives"]:
        d["frames"] *= 2
    data["suite"]["name"] = "quick-x2"
    from rsd.bench.suite import suite_from_dict

    suite = suite_from_dict(data, source="quick x2")  # validated before the run
    return _as_toml(suite.to_dict(), folder / "quick-x2.toml")


def _as_toml(data: dict[str, Any], path: Path) -> Path:
    """Write the (flat-enough) suite layout as TOML: tables of scalars, lists and inline tables."""
    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines = []
    for name, table in data.items():
        rows = table if isinstance(table, list) else [table]
        for row in rows:
            lines.append(f"[[{name}]]" if isinstance(table, list) else f"[{name}]")
            lines += [f"{k} = {value(v)}" for k, v in row.items()]
            lines.append("")
    path.write_text("\n".join(lines))
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", type=Path, default=ROOT / "bench" / "results" / "perf_bench.json")
    parser.add_argument("--keep", type=Path, help="keep the run folders here instead of a temporary folder")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from rsd.provenance import environment, load_average

    work = Path(args.keep or tempfile.mkdtemp(prefix="rsd-perf-"))
    work.mkdir(parents=True, exist_ok=True)
    out: dict[str, Any] = {"env": environment(full=True), "runs": {}}
    runs = out["runs"]

    cold = work / "cold"
    runs["cold_2w"] = run_bench("quick", cold, workers=2, report=True)
    runs["rerun_2w"] = run_bench("quick", cold, workers=2, report=True)

    def warm(name: str, workers: int, suite: str | Path = "quick", renders_from: Path = cold) -> dict[str, Any]:
        results = work / name
        shutil.rmtree(results, ignore_errors=True)
        shutil.copytree(renders_from / "cache" / "render", results / "cache" / "render")
        return run_bench(suite, results, workers=workers)

    runs["warm_2w"] = warm("warm2", 2)
    runs["warm_1w"] = warm("warm1", 1)
    x2 = doubled_suite(work)
    runs["x2_cold_2w"] = run_bench(x2, work / "x2", workers=2)
    out["load_after"] = load_average()
    out["speedup_2w_vs_1w_warm"] = runs["warm_1w"]["wall_s"] / runs["warm_2w"]["wall_s"]
    out["peak_rss_mib"] = {"quick": runs["cold_2w"]["peak_rss_mib"], "quick_x2": runs["x2_cold_2w"]["peak_rss_mib"]}

    print(f"{'run':<14}{'frames':>7}{'workers':>8}{'wall s':>9}{'peak MiB':>10}")
    for name, r in runs.items():
        print(f"{name:<14}{r['frames']:>7}{r['workers']:>8}{r['wall_s']:>9.1f}{r['peak_rss_mib']:>10.0f}")
    print("\nper stage (cold, 2 workers): frames / summed task wall s, and / summed task CPU s")
    for stage, s in runs["cold_2w"]["stages"].items():
        fps = s["frames_per_s"] or float("nan")
        fpc = s["frames_per_cpu_s"] or float("nan")
        print(f"  {stage:<14}{s['n_tasks']:>6} tasks {s['task_s']:>8.1f} task-s {s['cpu_s'] or 0:>8.1f} cpu-s "
              f"{fps:>8.2f} frames/s {fpc:>8.2f} frames/cpu-s")
    print(f"\nspeed-up 2 vs 1 worker (warm): {out['speedup_2w_vs_1w_warm']:.2f}x")
    print(f"load average before {out['env']['load'][0]:.1f}, after {out['load_after'][0]:.1f} "
          f"on {os.cpu_count()} CPUs (higher than the CPU count = other work shared the machine)")
    args.json.write_text(json.dumps(out, indent=1, default=str))
    print(f"wrote {args.json}")
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
