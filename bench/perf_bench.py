"""Performance benchmark of the bench runner: the targets of the fused runner, with the ratio to the
previous (unfused) runner measured in the same invocation.

Each run is its own ``rsd bench run`` process (imports and worker start-up count), 2 workers:

* ``quick`` **cold** (empty results directory and cache, report included) and **warm** (the same
  results directory again: nothing left to compute, the report rebuilt);
* ``outlier-sweep`` **cold** (report included);
* per run: wall time, peak memory (RSS summed over the runner and its workers, sampled every
  0.1 s; and the proportional set size, which counts a page shared by several of them once — the
  libraries every worker maps, the pages a forked figure-drawing child shares with the report —
  sampled every 0.5 s), results-directory bytes on disk, task count and per-stage task/CPU
  seconds;
* memory flat in frame count: ``quick`` with twice the frames per drive, cold (fused runner only);
* the same quick/outlier-sweep runs with the **previous runner**, from a git worktree of
  ``--baseline`` (default: the commit before the fused runner), so every ratio compares runs on
  the same machine under the same load;
* the machine's speed: a fixed workload that is not rsd's (``bench/_speed_reference.py``), timed
  before and after the runs, as a ratio to its time on 2026-12-13, when the targets were written;
* the cost model: each suite's estimate (``rsd bench list --count``'s) *before* the runs, from this
  machine's earlier measurements, beside the measured wall time; and ``standard``'s estimate after
  the runs, calibrated by them;
* with ``--standard``, ``standard`` **cold** too (report included; about 35 min on the 2-core VM),
  fused runner only: the previous runner would take well over an hour more.

Prints a table (``--markdown`` for the README's) and writes JSON with the commit, versions, CPU
count, threads and the load average before and after (other processes on the machine slow the
figures; the load says how much). Run it on a calm machine (load average below 1 per core).

Usage::

    python bench/perf_bench.py [--json bench/results/perf_bench.json] [--keep DIR] [--baseline REV]
                               [--skip-baseline] [--skip-sweep] [--standard] [--markdown]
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

import _speed_reference as speed_reference

ROOT = Path(__file__).resolve().parents[1]
PAGE = os.sysconf("SC_PAGE_SIZE")


def _tree(root_pid: int) -> list[int]:
    """``root_pid`` and all its descendants (from each process's parent in ``/proc/PID/stat``)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                stat = fh.read()
        except OSError:
            continue
        children.setdefault(int(stat[stat.rindex(")") + 2 :].split()[1]), []).append(int(entry))
    out, stack = [], [root_pid]
    while stack:
        pid = stack.pop()
        out.append(pid)
        stack.extend(children.get(pid, []))
    return out


def _tree_mem(pids: Sequence[int]) -> tuple[int, int]:
    """Resident bytes of the processes ``pids`` (:func:`_tree`), and the anonymous part of them
    (resident minus file-backed/shared pages: memory-mapped files read by a task do not count)."""
    total = total_anon = 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/statm") as fh:
                statm = fh.read().split()
            resident, shared = int(statm[1]), int(statm[2])
        except (OSError, ValueError, IndexError):
            continue
        total += resident * PAGE
        total_anon += (resident - shared) * PAGE
    return total, total_anon


def _tree_pss(pids: Sequence[int]) -> int:
    """Proportional set size of the processes ``pids`` (``/proc/PID/smaps_rollup``): a page
    mapped by ``k`` of them counts ``1/k`` in each, so the sum is the memory they hold."""
    total = 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/smaps_rollup") as fh:
                total += sum(int(line.split()[1]) * 1024 for line in fh if line.startswith("Pss:"))
        except (OSError, ValueError, IndexError):
            continue
    return total


def run_bench(
    suite: str | Path,
    results: Path,
    *,
    workers: int,
    cache: Path | None = None,
    report: bool = False,
    extra_args: Sequence[str] = (),
    root: Path = ROOT,
) -> dict[str, Any]:
    """One ``rsd bench run`` in a subprocess: wall time, peak tree RSS, per-stage timings.

    ``extra_args`` go to the command line as they are (e.g. ``["--kitti", ROOT]``); ``root`` is the
    checkout whose ``rsd`` runs (a worktree of the previous runner, whose runs are kept out of
    the costs file: ``RSD_BENCH_COSTS=0``). Besides ``peak_rss_mib`` the
    result has ``peak_anon_mib`` (the anonymous part), ``disk_mb`` (the results directory), ``tasks``
    and ``run_id``.
    """
    cmd = [
        sys.executable,
        "-m",
        "rsd.cli",
        "bench",
        "run",
        str(suite),
        "--results",
        str(results),
        "--workers",
        str(workers),
    ]
    cmd += ["--report-out", str(results / "report")] if report else ["--no-report"]
    if cache is not None:
        cmd += ["--cache", str(cache)]
    cmd += [str(a) for a in extra_args]
    env = {**os.environ, "RSD_PROGRESS": "0", "PYTHONPATH": str(root)}
    if root != ROOT:  # another revision's runs are not this code's costs: they would calibrate it
        env["RSD_BENCH_COSTS"] = "0"
    start = time.perf_counter()
    proc = subprocess.Popen(
        cmd, cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    peak = peak_anon = peak_pss = 0
    stop = threading.Event()

    def sample() -> None:
        nonlocal peak, peak_anon, peak_pss
        tick = 0
        while not stop.is_set():
            pids = _tree(proc.pid)
            rss, anon = _tree_mem(pids)
            peak, peak_anon = max(peak, rss), max(peak_anon, anon)
            if tick % 5 == 0:  # smaps_rollup walks the page tables: every 0.5 s
                peak_pss = max(peak_pss, _tree_pss(pids))
            tick += 1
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
    run_id = con.execute(
        "SELECT run_id FROM runs ORDER BY started_at DESC, rowid DESC LIMIT 1"
    ).fetchone()[0]
    stages = {
        stage: {"n_tasks": n, "span_s": span, "task_s": task_s, "cpu_s": cpu_s}
        for stage, n, span, task_s, cpu_s in con.execute(
            "SELECT stage, n_tasks, wall_s, task_s, cpu_s FROM stage_timings WHERE run_id = ?",
            (run_id,),
        )
    }
    n_frames = con.execute("SELECT COUNT(*) FROM frames").fetchone()[0]
    con.close()
    from rsd.bench.cost import disk_bytes

    for s in stages.values():
        s["frames_per_s"] = (n_frames / s["task_s"]) if s["task_s"] else None
        s["frames_per_cpu_s"] = (n_frames / s["cpu_s"]) if s["cpu_s"] else None
    return {
        "wall_s": wall,
        "peak_rss_mib": peak / 2**20,
        "peak_anon_mib": peak_anon / 2**20,
        "peak_pss_mib": peak_pss / 2**20,
        "frames": n_frames,
        "workers": workers,
        "stages": stages,
        "run_id": run_id,
        "disk_mb": disk_bytes(results) / 1e6,
        "tasks": sum(s["n_tasks"] for s in stages.values()),
    }  # disk: what `du` counts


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


#: The commit before the fused pseudo-label task (one task per label and one evaluation per label).
PREVIOUS_RUNNER = "8becc51"

#: (target name, run, value key, bound, unit): the issue's targets this script measures.
TARGETS = (
    ("quick cold (report included)", "quick_cold", "wall_s", 30.0, "s"),
    ("quick warm (rerun)", "quick_warm", "wall_s", 5.0, "s"),
    ("quick results directory", "quick_cold", "disk_mb", 100.0, "MB"),
    ("outlier-sweep cold", "sweep_cold", "wall_s", 60.0, "s"),
    ("outlier-sweep results directory", "sweep_cold", "disk_mb", 500.0, "MB"),
    ("quick peak RSS", "quick_cold", "peak_rss_mib", 4096.0, "MiB"),
    ("standard cold (report included)", "standard_cold", "wall_s", 1200.0, "s"),
    ("standard peak RSS", "standard_cold", "peak_rss_mib", 4096.0, "MiB"),
    ("standard peak PSS", "standard_cold", "peak_pss_mib", 4096.0, "MiB"),
)


def _worktree(rev: str, where: Path) -> Path:
    """A git worktree of ``rev`` at ``where`` (the previous runner)."""
    if not where.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(where), rev], check=True,
                       stdout=subprocess.DEVNULL)  # fmt: skip
    return where


def _estimates(names: Sequence[str]) -> dict[str, float]:
    """Estimated cold wall seconds (2 workers) of the suites, from this machine's measurements."""
    from rsd.bench.cost import estimate_cost, load_measurements, suite_shape
    from rsd.bench.suite import suite_path

    m = load_measurements()
    out = {
        n: estimate_cost(suite_shape(suite_path(n), m), workers=2, measurements=m).wall_s
        for n in names
    }
    return out


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path, default=ROOT / "bench" / "results" / "perf_bench.json")
    parser.add_argument(
        "--keep", type=Path, help="keep the run folders here instead of a temporary folder"
    )
    parser.add_argument(
        "--baseline", default=PREVIOUS_RUNNER, help="git revision of the previous runner"
    )
    parser.add_argument(
        "--skip-baseline", action="store_true", help="do not run the previous runner"
    )
    parser.add_argument("--skip-sweep", action="store_true", help="do not run outlier-sweep")
    parser.add_argument(
        "--standard", action="store_true", help="run standard cold too (~35 min on 2 cores)"
    )
    parser.add_argument("--markdown", action="store_true", help="print the README's table")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from rsd.provenance import environment, load_average

    work = Path(args.keep or tempfile.mkdtemp(prefix="rsd-perf-"))
    work.mkdir(parents=True, exist_ok=True)
    load_before = load_average()
    out: dict[str, Any] = {"env": environment(full=True), "machine": {"cpus": os.cpu_count()}, "load_before": load_before,
                           "baseline": None if args.skip_baseline else args.baseline, "runs": {}}  # fmt: skip
    runs = out["runs"]
    suites = ["quick"] + ([] if args.skip_sweep else ["outlier-sweep"])
    out["estimate_before_s"] = _estimates(suites)
    speed_before = speed_reference.measure()

    def both(tag: str, suite: str) -> None:
        """The fused runner's cold and warm runs of ``suite``, then the previous runner's."""
        roots = [("", ROOT)]
        if not args.skip_baseline:
            roots.append(("old_", _worktree(args.baseline, work / "previous-runner")))
        for prefix, root in roots:
            results = work / f"{prefix}{tag}"
            shutil.rmtree(results, ignore_errors=True)
            runs[f"{prefix}{tag}_cold"] = run_bench(
                suite, results, workers=2, report=True, root=root
            )
            if tag == "quick":
                runs[f"{prefix}{tag}_warm"] = run_bench(
                    suite, results, workers=2, report=True, root=root
                )

    both("quick", "quick")
    if not args.skip_sweep:
        both("sweep", "outlier-sweep")
    x2 = doubled_suite(work)
    runs["quick_x2_cold"] = run_bench(x2, work / "x2", workers=2)
    # calibrated by the runs above (and estimated before standard's own run, when it runs)
    out["standard_estimate_s"] = _estimates(["standard"])["standard"]
    if args.standard:  # the fused runner only: the previous one would take over an hour more
        shutil.rmtree(work / "standard", ignore_errors=True)
        runs["standard_cold"] = run_bench("standard", work / "standard", workers=2, report=True)
    out["load_after"] = load_average()
    speed_after = speed_reference.measure()
    slower = (speed_before["slower_than_at_filing"] + speed_after["slower_than_at_filing"]) / 2
    out["speed_reference"] = {
        "before": speed_before,
        "after": speed_after,
        "slower_than_at_filing": slower,
    }
    out["peak_rss_mib"] = {
        "quick": runs["quick_cold"]["peak_rss_mib"],
        "quick_x2": runs["quick_x2_cold"]["peak_rss_mib"],
        **({"standard": runs["standard_cold"]["peak_rss_mib"]} if "standard_cold" in runs else {}),
    }
    out["estimate_vs_measured"] = {
        suite: {"estimate_s": est, "measured_s": runs[f"{tag}_cold"]["wall_s"],
                "error": est / runs[f"{tag}_cold"]["wall_s"] - 1.0}
        for suite, tag, est in ((s, "quick" if s == "quick" else "sweep", out["estimate_before_s"][s]) for s in suites)
    }  # fmt: skip
    if "standard_cold" in runs:
        measured = runs["standard_cold"]["wall_s"]
        out["estimate_vs_measured"]["standard"] = {
            "estimate_s": out["standard_estimate_s"], "measured_s": measured,
            "error": out["standard_estimate_s"] / measured - 1.0,
        }  # fmt: skip
    targets = []
    for name, run, key, bound, unit in TARGETS:
        if run not in runs:
            continue
        value = runs[run][key]
        old = runs.get(f"old_{run}", {}).get(key)
        targets.append({"target": name, "value": value, "bound": bound, "unit": unit, "met": value <= bound,
                        "previous": old, "ratio_previous_over_new": (old / value) if old and value else None})  # fmt: skip
    if "standard_cold" not in runs:
        targets.append(
            {
                "target": "standard cold (estimated from the measured rates, not run)",
                "value": out["standard_estimate_s"] / 60,
                "bound": 20.0,
                "unit": "min",
                "met": out["standard_estimate_s"] <= 1200,
                "previous": None,
                "ratio_previous_over_new": None,
            }
        )
    out["targets"] = targets
    out["task_counts"] = {r: runs[r]["tasks"] for r in runs}

    print(
        f"{'run':<18}{'frames':>7}{'tasks':>7}{'wall s':>9}{'RSS MiB':>9}{'PSS MiB':>9}{'disk MB':>9}"
    )
    for name, r in runs.items():
        print(
            f"{name:<18}{r['frames']:>7}{r['tasks']:>7}{r['wall_s']:>9.1f}{r['peak_rss_mib']:>9.0f}"
            f"{r.get('peak_pss_mib', 0):>9.0f}{r['disk_mb']:>9.1f}"
        )
    print("\nper stage (quick cold, 2 workers): tasks, summed task wall s and CPU s")
    for stage, s in runs["quick_cold"]["stages"].items():
        print(
            f"  {stage:<14}{s['n_tasks']:>6} tasks {s['task_s']:>8.1f} task-s {s['cpu_s'] or 0:>8.1f} cpu-s"
        )
    load = f"load {load_before[0]:.1f} -> {out['load_after'][0]:.1f} on {os.cpu_count()} CPUs"
    if args.markdown:
        print(f"\n| target | bound | measured | previous runner | previous / new | ({load}) |")
        print("| --- | --- | --- | --- | --- | --- |")
        for t in targets:
            prev = f"{t['previous']:.1f} {t['unit']}" if t["previous"] is not None else "-"
            ratio = f"{t['ratio_previous_over_new']:.1f}x" if t["ratio_previous_over_new"] else "-"
            print(f"| {t['target']} | <= {t['bound']:g} {t['unit']} | {t['value']:.1f} {t['unit']} "
                  f"{'(met)' if t['met'] else '(missed)'} | {prev} | {ratio} | |")  # fmt: skip
    for suite, e in out["estimate_vs_measured"].items():
        print(
            f"estimate before the runs: {suite} {e['estimate_s']:.0f} s vs measured {e['measured_s']:.0f} s "
            f"({100 * e['error']:+.0f} %)"
        )
    if "standard_cold" not in runs:
        print(
            f"standard (not run): estimated {out['standard_estimate_s'] / 60:.0f} min from the measured rates"
        )
    print(f"{load} (higher than the CPU count = other work shared the machine)")
    at_that_speed = ", ".join(
        f"{t['target'].split(' (')[0]} ~{t['value'] / slower:.1f} {t['unit']}"
        for t in targets
        if t["unit"] in ("s", "min")
    )
    print(
        "machine speed (scikit-learn's RANSAC, bench/_speed_reference.py): "
        f"{speed_before['median_ms']:.0f} ms before the runs, {speed_after['median_ms']:.0f} ms after, "
        f"{slower:.2f}x its {speed_reference.AT_FILING_MS:.0f} ms of {speed_reference.AT_FILING}; "
        f"at that day's speed: {at_that_speed}"
        " (approximate: one reference workload; the targets above are judged as measured)"
    )
    args.json.write_text(json.dumps(out, indent=1, default=str))
    print(f"wrote {args.json}")
    if args.keep is None:
        if (work / "previous-runner").exists():
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(work / "previous-runner")],
                           check=False)  # fmt: skip
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
