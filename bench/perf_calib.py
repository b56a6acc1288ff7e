"""Speed benchmark of rsd.calib against scikit-learn's RANSACRegressor (a script, not a test).

On a synthetic 375×1242 road frame (rsd.testing) with the paper's settings (1000
hypotheses, 50-point samples, threshold 0.1 m) it times, side by side in one run:

* ``masked_ransac`` (support = p10/p90 pixels, ~20 %), ``ransac`` (all pixels) and ``mse``,
  end to end through ``rsd.calib.calibrate`` (support selection, fit, map) and the fit alone;
* scikit-learn's ``RANSACRegressor`` on the same points, configured identically with early
  stopping off (``stop_n_inliers=inf, stop_score=inf, stop_probability=1``), and
  ``LinearRegression`` for ``mse``;
* the consensus ratio: the exact inlier count of the hypothesis rsd chose over the best inlier
  count among the *same* 1000 hypotheses scored exhaustively on every point (float64);
* the floors (:func:`_floors`): reading the points once (memory bandwidth), reading the maps and
  writing the label once, and numpy's brute force (1000 hypotheses × one exact scoring pass),
  beside rsd's own brute force (the same fit with every hypothesis scored exactly).

Usage::

    .venv/bin/python bench/perf_calib.py [--repeats 30] [--sklearn-repeats 3] [--out PATH]

Prints a table and writes JSON (default ``bench/results/perf_calib.json``) with the commit,
versions, thread counts, machine and load average.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _speed_reference import ITERATIONS, SAMPLE_SIZE, THRESHOLD, sklearn_ransac  # noqa: E402

from rsd.calib import calibrate, fit_scale_shift, select_support  # noqa: E402
from rsd.calib._hypotheses import DEFAULT_SCHEDULE, draw_hypotheses  # noqa: E402
from rsd.provenance import load_average  # noqa: E402
from rsd.testing import make_calibration_frame  # noqa: E402

TARGET_MS = {"masked_ransac": 10.0, "ransac": 40.0, "mse": 3.0}
TARGET_SPEEDUP = 150.0
TARGET_CONSENSUS = 0.995


def _timeit(fn: Any, repeats: int, warmup: int) -> dict[str, float]:
    """Wall-clock and CPU time of ``fn`` (ms): median, quartiles, extremes.

    CPU time (``time.process_time``, all threads of this process) is reported beside wall time
    because the machine may be shared: it excludes the time other processes held the cores.
    """
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(repeats):
        c0 = time.process_time()
        t0 = time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    ms = np.array(wall) * 1e3
    return {
        "median_ms": float(np.median(ms)),
        "min_ms": float(ms.min()),
        "p25_ms": float(np.percentile(ms, 25)),
        "p75_ms": float(np.percentile(ms, 75)),
        "max_ms": float(ms.max()),
        "cpu_median_ms": float(np.median(cpu) * 1e3),
        "repeats": repeats,
    }


def _exhaustive_counts(x: np.ndarray, y: np.ndarray, seed: int) -> np.ndarray:
    """Inlier counts of every hypothesis rsd draws for this seed, on all points, in float64."""
    hyp = draw_hypotheses(
        x, y, iterations=ITERATIONS, sample_size=SAMPLE_SIZE, rng=np.random.default_rng(seed)
    )
    xd, yd = x.astype(np.float64), y.astype(np.float64)
    counts = np.full(hyp.scale.shape[0], -1, dtype=np.int64)
    for start in range(0, counts.size, 16):
        s = hyp.scale[start : start + 16, None]
        t = hyp.shift[start : start + 16, None]
        ok = hyp.ok[start : start + 16]
        r = np.abs(yd[None, :] - (s * xd[None, :] + t))
        counts[start : start + 16] = np.where(ok, np.count_nonzero(r <= THRESHOLD, axis=1), -1)
    return counts


def _floors(
    x: np.ndarray, y: np.ndarray, frame_arrays: tuple[np.ndarray, ...], repeats: int
) -> dict[str, Any]:
    """What no implementation of the fit can beat on this machine, measured with numpy.

    * ``read_points``: reading the fit's points (x and y) once — the memory-bandwidth floor of
      any estimator that looks at every point (RANSAC's scoring must, at least once);
    * ``read_frame``: reading the metric and relative maps once and writing the label — the floor
      of ``calibrate`` end to end (support selection reads the metric map, the map writes a label);
    * ``score_one``: one hypothesis scored exactly on every point (residual, threshold, count);
      ``score_all`` = ``ITERATIONS`` × it, the brute-force floor of numpy's vectorised scoring.
    """
    s, t = 1.0, 0.0
    read = _timeit(lambda: np.add.reduce(x) + np.add.reduce(y), repeats, 3)
    metric, relative = frame_arrays
    label = np.empty_like(metric)
    frame = _timeit(
        lambda: (np.add.reduce(metric, axis=None), np.multiply(relative, 1.0, out=label)),
        repeats,
        3,
    )
    one = _timeit(lambda: np.count_nonzero(np.abs(y - (s * x + t)) <= THRESHOLD), repeats, 3)
    point_bytes = x.nbytes + y.nbytes
    frame_bytes = metric.nbytes + relative.nbytes + label.nbytes
    return {
        "read_points_ms": read["median_ms"],
        "read_points_bytes": point_bytes,
        "read_points_gb_s": point_bytes / read["median_ms"] / 1e6,
        "read_frame_ms": frame["median_ms"],
        "read_frame_bytes": frame_bytes,
        "score_one_ms": one["median_ms"],
        "score_all_ms": one["median_ms"] * ITERATIONS,
    }


def _metadata() -> dict[str, Any]:
    """rsd.provenance's environment (commit, versions, cpu, load before) plus the thread pools."""
    from threadpoolctl import threadpool_info

    from rsd.provenance import environment

    return {
        **environment(),
        "threads": {
            "affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
            "blas": [
                {k: d.get(k) for k in ("internal_api", "num_threads", "version")}
                for d in threadpool_info()
            ],
        },
        "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=30, help="timed repeats of rsd (default 30)")
    parser.add_argument("--warmup", type=int, default=3, help="untimed warm-up runs (default 3)")
    parser.add_argument(
        "--sklearn-repeats", type=int, default=3, help="timed repeats of scikit-learn (default 3)"
    )
    parser.add_argument("--seed", type=int, default=0, help="frame and estimator seed (default 0)")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "perf_calib.json")
    args = parser.parse_args(argv)

    from sklearn.linear_model import LinearRegression

    meta = _metadata()
    frame = make_calibration_frame(seed=args.seed)
    metric, relative = frame.metric, frame.relative
    support = select_support(metric)
    cases = {
        "masked_ransac": (relative[support], metric[support]),
        "ransac": (relative.ravel(), metric.ravel()),
        "mse": (relative.ravel(), metric.ravel()),
    }
    rows = []
    for method, (x, y) in cases.items():
        estimator = "lsq" if method == "mse" else "ransac"
        end_to_end = _timeit(
            lambda m=method: calibrate(metric, relative, method=m, seed=args.seed),
            args.repeats,
            args.warmup,
        )
        fit_only = _timeit(
            lambda x=x, y=y, e=estimator: fit_scale_shift(x, y, estimator=e, seed=args.seed),
            args.repeats,
            args.warmup,
        )
        fit = fit_scale_shift(x, y, estimator=estimator, seed=args.seed)
        if estimator == "ransac":
            sk = sklearn_ransac(args.seed)
        else:
            sk = LinearRegression()
        xs = x.reshape(-1, 1)
        sklearn_t = _timeit(lambda sk=sk, xs=xs, y=y: sk.fit(xs, y), args.sklearn_repeats, 1)
        row: dict[str, Any] = {
            "method": method,
            "points": int(x.size),
            "rsd_end_to_end": end_to_end,
            "rsd_fit": fit_only,
            "sklearn": sklearn_t,
            "scale": fit.scale,
            "shift": fit.shift,
            "speedup_end_to_end": sklearn_t["median_ms"] / end_to_end["median_ms"],
            "speedup_fit": sklearn_t["median_ms"] / fit_only["median_ms"],
            "speedup_cpu": sklearn_t["cpu_median_ms"] / end_to_end["cpu_median_ms"],
            "target_ms": TARGET_MS[method],
        }
        if estimator == "ransac":
            # Reference: the same estimator scoring every hypothesis exactly (schedule=()).
            row["rsd_fit_brute_force"] = _timeit(
                lambda x=x, y=y: fit_scale_shift(x, y, seed=args.seed, schedule=()),
                args.sklearn_repeats,
                1,
            )
            counts = _exhaustive_counts(x, y, args.seed)
            assert fit.hypothesis is not None
            row["consensus_chosen"] = int(counts[fit.hypothesis])
            row["consensus_best"] = int(counts.max())
            row["consensus_ratio"] = row["consensus_chosen"] / row["consensus_best"]
            row["sklearn_consensus"] = int(np.count_nonzero(sk.inlier_mask_))
            row["inlier_fraction"] = fit.inlier_fraction
            row["sklearn_scale"] = float(sk.estimator_.coef_[0])
            row["sklearn_shift"] = float(sk.estimator_.intercept_)
            row["floors"] = _floors(x, y, (metric, relative), args.repeats)
        rows.append(row)

    meta["load_after"] = load_average()
    header = (
        f"{'method':<14}{'points':>8}{'rsd ms':>9}{'[p25, p75]':>16}{'cpu ms':>8}{'fit ms':>8}"
        f"{'brute ms':>10}{'sklearn ms':>12}{'speed-up':>10}{'cpu s-u':>9}{'consensus':>11}{'target':>8}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        e = r["rsd_end_to_end"]
        ratio = f"{100 * r['consensus_ratio']:.2f}%" if "consensus_ratio" in r else "-"
        ok = e["median_ms"] <= r["target_ms"] and (
            r["method"] == "mse"
            or (
                r["speedup_end_to_end"] >= TARGET_SPEEDUP
                and r["consensus_ratio"] >= TARGET_CONSENSUS
            )
        )
        brute = (
            r["rsd_fit_brute_force"]["median_ms"] if "rsd_fit_brute_force" in r else float("nan")
        )
        spread = f"[{e['p25_ms']:.2f}, {e['p75_ms']:.2f}]"
        print(
            f"{r['method']:<14}{r['points']:>8}{e['median_ms']:>9.2f}{spread:>16}"
            f"{e['cpu_median_ms']:>8.2f}{r['rsd_fit']['median_ms']:>8.2f}{brute:>10.1f}"
            f"{r['sklearn']['median_ms']:>12.1f}{r['speedup_end_to_end']:>9.0f}×"
            f"{r['speedup_cpu']:>8.0f}×{ratio:>11}{'ok' if ok else 'MISS':>8}"
        )
    print(
        "\nrsd ms = wall-clock median end to end (calibrate: support, fit, map), [p25, p75] its spread;"
        " cpu ms = its median CPU time (all threads);\nfit ms = fit_scale_shift alone; brute = the"
        " same fit scoring every hypothesis exactly; speed-up = sklearn / rsd (wall, end to end);"
        " cpu s-u = the same on CPU time.\n"
        f"machine: {meta['cpu']}, {meta['threads']['affinity']} cores; "
        f"load average before {meta['load'][0]:.2f}, "
        f"after {meta['load_after'][0]:.2f}"
    )
    print("\nFloors (numpy, this machine): what no fit of these points can beat")
    for r in rows:
        if "floors" in r:
            f = r["floors"]
            print(
                f"{r['method']:<14} read points once {f['read_points_ms']:.3f} ms "
                f"({f['read_points_gb_s']:.1f} GB/s); read maps + write label "
                f"{f['read_frame_ms']:.3f} ms; one exact hypothesis {f['score_one_ms']:.3f} ms, "
                f"{ITERATIONS} of them {f['score_all_ms']:.1f} ms; rsd end to end "
                f"{r['rsd_end_to_end']['median_ms']:.2f} ms = "
                f"{r['rsd_end_to_end']['median_ms'] / (f['read_points_ms'] + f['read_frame_ms']):.0f}× "
                "the read floor"
            )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "config": {
            "frame": {
                "height": 375,
                "width": 1242,
                "seed": args.seed,
                "factory": "rsd.testing:make_calibration_frame",
            },
            "iterations": ITERATIONS,
            "sample_size": SAMPLE_SIZE,
            "threshold": THRESHOLD,
            "schedule": [list(stage) for stage in DEFAULT_SCHEDULE],
            "repeats": args.repeats,
            "warmup": args.warmup,
            "sklearn_repeats": args.sklearn_repeats,
        },
        "metadata": meta,
        "results": rows,
    }
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
