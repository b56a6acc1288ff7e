"""Throughput of the batched torch calibration (rsd.calib.torch) in frames/s (a script, not a test).

Synthetic KITTI-sized road frames (375×1242, rsd.testing ``make_calibration_frame``: 15 %
biased regions, 3 % noise) are calibrated with the paper's settings (1000 hypotheses, 50-point
samples, threshold 0.1 m) in batches of 1, 8 and 32 frames, on the CPU or a CUDA device; the numpy
engine (``rsd.calib.calibrate``, one frame at a time) runs beside it on the same frames as the
reference. Each timing has untimed warm-up runs, then the median, quartiles and extremes of the
timed repeats; seeds are pinned.

Usage::

    .venv/bin/python bench/perf_calib_batched.py [--device cpu|cuda] [--batch-sizes 1,8,32]
        [--methods masked_ransac,mse] [--repeats 5] [--warmup 1] [--threads N] [--out PATH]

Prints a table and writes JSON (default ``bench/results/perf_calib_batched.json``) with the
command, commit, versions, thread counts, device, load average and every timing.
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
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rsd.calib import calibrate  # noqa: E402
from rsd.calib.torch import calibrate_batch  # noqa: E402
from rsd.provenance import load_average  # noqa: E402
from rsd.testing import make_calibration_frame  # noqa: E402


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _timeit(fn: Any, repeats: int, warmup: int, device: torch.device) -> dict[str, float]:
    for _ in range(warmup):
        fn()
    _sync(device)
    wall, cpu = [], []
    for _ in range(repeats):
        c0 = time.process_time()
        t0 = time.perf_counter()
        fn()
        _sync(device)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    ms = np.array(wall) * 1e3
    return {
        "median_ms": float(np.median(ms)),
        "p25_ms": float(np.percentile(ms, 25)),
        "p75_ms": float(np.percentile(ms, 75)),
        "min_ms": float(ms.min()),
        "max_ms": float(ms.max()),
        "cpu_median_ms": float(np.median(cpu) * 1e3),
        "repeats": repeats,
        "warmup": warmup,
    }


def _metadata(device: torch.device) -> dict[str, Any]:
    """rsd.provenance's environment (commit, versions, cpu, load before), the device and threads."""
    from rsd.provenance import environment

    dev: dict[str, Any] = {"type": device.type}
    if device.type == "cuda":
        props = torch.cuda.get_device_properties(device)
        dev.update(name=props.name, memory_gib=round(props.total_memory / 2**30, 1),
                   capability=f"{props.major}.{props.minor}", cuda=torch.version.cuda)  # fmt: skip
    return {
        **environment(),
        "device": dev,
        "threads": {
            "torch_intra_op": torch.get_num_threads(),
            "torch_inter_op": torch.get_num_interop_threads(),
            "affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        },
        "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--device", default="cpu", help="cpu or cuda (default cpu)")
    parser.add_argument(
        "--batch-sizes", default="1,8,32", help="comma-separated batch sizes (default 1,8,32)"
    )
    parser.add_argument(
        "--methods", default="masked_ransac,mse", help="comma-separated batched methods"
    )
    parser.add_argument(
        "--size", default="1242x375", help="frame size WIDTHxHEIGHT (default 1242x375)"
    )
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats (default 5)")
    parser.add_argument("--warmup", type=int, default=1, help="untimed warm-up runs (default 1)")
    parser.add_argument(
        "--numpy-repeats",
        type=int,
        default=3,
        help="timed repeats of the numpy reference (0: skip)",
    )
    parser.add_argument(
        "--threads", type=int, default=0, help="torch intra-op threads (default: torch's own)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "bench" / "results" / "perf_calib_batched.json"
    )
    args = parser.parse_args(argv)

    if args.threads > 0:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    width, height = (int(v) for v in args.size.lower().split("x"))
    sizes = [int(b) for b in args.batch_sizes.split(",")]
    methods = args.methods.split(",")
    meta = _metadata(device)
    frames = [
        make_calibration_frame(height=height, width=width, seed=args.seed + i)
        for i in range(max(sizes))
    ]
    metric_all = torch.from_numpy(np.stack([f.metric for f in frames])).to(device)
    relative_all = torch.from_numpy(np.stack([f.relative for f in frames])).to(device)

    rows: list[dict[str, Any]] = []
    for method in methods:
        reference = None
        if args.numpy_repeats > 0:
            f0 = frames[0]
            reference = _timeit(lambda m=method, f0=f0: calibrate(f0.metric, f0.relative, method=m, seed=args.seed),
                                args.numpy_repeats, 1, torch.device("cpu"))  # fmt: skip
        for b in sizes:
            m, r = metric_all[:b], relative_all[:b]
            t = _timeit(lambda m=m, r=r, method=method: calibrate_batch(m, r, method=method, seed=args.seed, device=device),
                        args.repeats, args.warmup, device)  # fmt: skip
            t["frames_per_s"] = b / (t["median_ms"] / 1e3)
            t["frames_per_s_p25_p75"] = [b / (t["p75_ms"] / 1e3), b / (t["p25_ms"] / 1e3)]
            row = {"method": method, "batch": b, "batched": t}
            if reference is not None:
                row["numpy_frames_per_s"] = 1e3 / reference["median_ms"]
                row["numpy_per_frame"] = reference
            rows.append(row)
    meta["load_after"] = load_average()

    header = f"{'method':<14}{'batch':>6}{'ms/batch':>10}{'[p25, p75]':>20}{'frames/s':>10}{'numpy f/s':>11}"
    print(f"device {device}, {width}x{height}, torch threads {torch.get_num_threads()}")
    print(header)
    print("-" * len(header))
    for row in rows:
        t = row["batched"]
        spread = f"[{t['p25_ms']:.0f}, {t['p75_ms']:.0f}]"
        np_fps = f"{row['numpy_frames_per_s']:.1f}" if "numpy_frames_per_s" in row else "-"
        print(
            f"{row['method']:<14}{row['batch']:>6}{t['median_ms']:>10.0f}{spread:>20}{t['frames_per_s']:>10.2f}{np_fps:>11}"
        )
    print(f"load average before {meta['load'][0]:.2f}, after {meta['load_after'][0]:.2f} "
          f"({meta['cpu_count']} CPUs)")  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "config": {
            "device": str(device),
            "size": [width, height],
            "batch_sizes": sizes,
            "methods": methods,
            "repeats": args.repeats,
            "warmup": args.warmup,
            "seed": args.seed,
            "iterations": 1000,
            "sample_size": 50,
            "threshold": 0.1,
        },
        "metadata": meta,
        "rows": rows,
    }
    args.out.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
