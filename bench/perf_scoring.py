"""Speed benchmark of scoring one prediction (a script, not a test): ``rsd.bench.scoring``.

A synthetic frame (a third of it sky, uniform depths 1–100 m below) with three ground truths —
``exact`` (dense), and two sparse ones like the emulated LiDAR modes (5 % and 15 % of the pixels) —
the regions a ``standard``-like suite scores (``all``, a ``clean`` region of 80 % of the pixels,
and on ``exact`` 8 classes, 4 distance bands and the 40 bins of the error-vs-distance curve), and
8 predictions (the exact depth times uniform noise in [0.8, 1.2]). It times
:func:`rsd.bench.scoring.score_regions` per prediction (the best of ``--repeats`` passes over the
8), after one warm-up call, at each ``--size``.

Usage::

    .venv/bin/python bench/perf_scoring.py [--size 1242x375 --size 621x188] [--repeats 3] [--out PATH]

Prints one line per size and writes JSON (default ``bench/results/perf_scoring.json``) with the
environment (:func:`rsd.provenance.environment`) and the load after; the regions are built once per frame (:func:`region_masks`), as the
pseudo-label task builds them. To compare two versions of rsd, run the script with
``PYTHONPATH`` pointing at each (``git archive COMMIT rsd | tar -x -C DIR``), interleaved, with
``RSD_MALLOC_TUNING=0`` to leave the allocator settings (:mod:`rsd._alloc`) out of the comparison.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from rsd.bench.scoring import region_masks, score_regions

PARAMS = {
    "crop": "garg",
    "metrics": ["d1", "d2", "d3", "abs_rel", "sq_rel", "rmse", "rmse_log", "log10", "silog"],
    "breakdown_gt": ["exact"],
    "classes": [
        "road",
        "sidewalk",
        "building",
        "vegetation",
        "vehicle",
        "pole",
        "glass",
        "terrain",
    ],
    "bands": [[0, 10], [10, 20], [20, 40], [40, 80]],
    "curve": [2.0, 80.0],
}


def measure(width: int, height: int, repeats: int) -> tuple[float, int]:
    """Best seconds per prediction over ``repeats`` passes, and the rows of one prediction."""
    rng = np.random.default_rng(0)
    exact = rng.uniform(1.0, 100.0, (height, width)).astype(np.float32)
    exact[: height // 3] = 0.0  # sky
    gts = {
        "exact": exact,
        "lidar_raw": np.where(rng.random(exact.shape) < 0.05, exact, 0).astype(np.float32),
        "lidar_annotated": np.where(rng.random(exact.shape) < 0.15, exact, 0).astype(np.float32),
    }
    semantics = rng.integers(0, 11, exact.shape).astype(np.uint8)
    clean = rng.random(exact.shape) > 0.2
    regions = region_masks(gts, semantics, params=PARAMS, clean=clean)
    preds = [(exact * rng.uniform(0.8, 1.2, exact.shape)).astype(np.float32) for _ in range(8)]
    rows = score_regions(preds[0], gts, regions, identity={}, params=PARAMS)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for pred in preds:
            score_regions(pred, gts, regions, identity={}, params=PARAMS)
        best = min(best, (time.perf_counter() - start) / len(preds))
    return best, len(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", action="append", help="WIDTHxHEIGHT (repeatable)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--out", default=str(Path(__file__).parent / "results" / "perf_scoring.json")
    )
    args = parser.parse_args()
    from rsd.provenance import environment, load_average

    env = environment()  # before the timings: the load they ran under
    try:
        from rsd._alloc import tune_allocator
    except ImportError:  # an rsd older than the allocator settings
        pass
    else:
        tune_allocator()  # as every rsd process does (RSD_MALLOC_TUNING=0: the C library's defaults)
    rows = []
    for size in args.size or ["1242x375", "621x188"]:
        width, height = (int(v) for v in size.split("x"))
        seconds, n_rows = measure(width, height, args.repeats)
        print(f"{size}: {seconds * 1e3:.1f} ms per prediction ({n_rows} metric rows)")
        rows.append({"size": size, "ms_per_prediction": seconds * 1e3, "metric_rows": n_rows})
    out = {
        "environment": env,
        "repeats": args.repeats,
        "results": rows,
        "load_after": load_average(),
    }
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
