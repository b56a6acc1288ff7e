"""The student's memory layout, measured: channels-last (NHWC, rsd's) against NCHW, paired.

Each measurement is its own process (a fresh allocator and oneDNN cache): ``--steps`` training
steps (forward, SILog, backward, AdamW) of the default student on a fixed random batch at
``--size``, after one warm-up step, at ``--threads`` torch threads
(``perf_student.train_throughput``). The two layouts alternate
``--pairs`` times (which goes first alternates too), so a drift of the machine's speed hits both;
the result is each pair's images/s ratio (NHWC / NCHW), their mean and a 95 % t-interval; the
JSON (``--json``) also records the environment (:func:`rsd.provenance.environment`) and the load
after the runs.

Usage::

    .venv/bin/python bench/perf_student_layout.py                      # standard's step: 192x640, batch 16, 4 threads
    .venv/bin/python bench/perf_student_layout.py --size 128x416 --batch 8 --threads 1 --pairs 7
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _child(layout: str, size: tuple[int, int], batch: int, threads: int, steps: int) -> float:
    """Images/s of ``steps`` training steps in this process (the child's body):
    ``perf_student.train_throughput``, one block after one warm-up step."""
    import torch
    from perf_student import train_throughput

    torch.set_num_threads(threads)
    fmt = torch.contiguous_format if layout == "nchw" else None  # None: the student's NHWC
    got = train_throughput(
        size, batch=batch, device="cpu", warmup=1, steps=steps, repeats=1, memory_format=fmt
    )
    return float(got["images_per_s"]["median"])


def main() -> None:
    sys.path.insert(0, str(ROOT))
    from _intervals import t_interval

    from rsd.provenance import environment, load_average

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--size", default="192x640", help="HEIGHTxWIDTH (default: standard's 192x640)"
    )
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--threads", type=int, default=4)
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--pairs", type=int, default=6)
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    parser.add_argument("--child", choices=["nchw", "nhwc"], help=argparse.SUPPRESS)
    args = parser.parse_args()
    h, w = (int(v) for v in args.size.lower().split("x"))
    if args.child:
        print(_child(args.child, (h, w), args.batch, args.threads, args.steps))
        return
    env = environment()  # the parent's only: a child measures, the parent records

    def run(layout: str) -> float:
        cmd = [sys.executable, __file__, "--child", layout, "--size", args.size, "--batch",
               str(args.batch), "--threads", str(args.threads), "--steps", str(args.steps)]  # fmt: skip
        out = subprocess.run(cmd, check=True, capture_output=True, text=True)
        return float(out.stdout.strip().splitlines()[-1])

    pairs = []
    for i in range(args.pairs):
        order = ("nchw", "nhwc") if i % 2 == 0 else ("nhwc", "nchw")
        got = {layout: run(layout) for layout in order}
        pairs.append(got)
        print(f"pair {i + 1}: NCHW {got['nchw']:.2f} img/s, NHWC {got['nhwc']:.2f} img/s, "
              f"ratio {got['nhwc'] / got['nchw']:.3f}", flush=True)  # fmt: skip
    ratios = [p["nhwc"] / p["nchw"] for p in pairs]
    mean, half = t_interval(ratios)
    if len(ratios) < 2:
        verdict = "one pair: no interval"
    else:
        verdict = "resolved" if mean - half > 1.0 or mean + half < 1.0 else "not resolved"
    print(
        f"NHWC / NCHW images/s: mean {mean:.3f}, 95 % interval [{mean - half:.3f}, {mean + half:.3f}] ({verdict})"
    )
    if args.json:
        args.json.write_text(json.dumps({"env": env, "load_after": load_average(), "size": [h, w], "batch": args.batch, "threads": args.threads,
                                         "steps": args.steps, "pairs": pairs, "ratio_mean": mean,
                                         "interval": [mean - half, mean + half]}, indent=1))  # fmt: skip


if __name__ == "__main__":
    main()
