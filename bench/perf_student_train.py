"""CPU time of whole student trainings (``rsd.student.train``), two rsd checkouts paired.

Each run is its own process that imports rsd from one checkout: this one, or ``--baseline DIR``
(a git worktree of another commit, e.g. ``git worktree add /tmp/old REV --detach``). It trains
a preset (default ``standard``: 192×640, batch 16, AdamW, SILog) on ``--frames`` synthetic road
frames (``rsd.testing.student_frames``, 375×1242 like KITTI, resized by the student's loader)
for ``--epochs`` epochs at ``--threads`` torch threads, exactly as a suite's student task
trains (``train``: its deterministic settings, checkpoints, logs), and prints the CPU seconds of
the training and a SHA-256 of the final weights. The two checkouts alternate ``--pairs`` times
(which goes first alternates too); the result is each pair's CPU-time difference (this −
baseline), its mean with a 95 % t-interval, the ratio of the means, and whether both give the
same weights to the bit. ``--json`` also records the environment and the load.

Usage::

    .venv/bin/python bench/perf_student_train.py --baseline /tmp/old --pairs 4
    .venv/bin/python bench/perf_student_train.py --baseline /tmp/old --preset quick --frames 100 --epochs 8
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

#: The child's body: argv = checkout, preset, frames, epochs, threads; prints one JSON line.
_CHILD = r"""
import hashlib, json, sys, tempfile, time
from pathlib import Path
sys.path.insert(0, sys.argv[1])
import torch
from rsd.student import StudentSample, get_preset, train
from rsd.testing import student_frames

preset, frames, epochs, threads = sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
data = student_frames(frames, shape=(375, 1242), seed=0)
samples = [StudentSample(rgb, depth, f"{i:06d}") for i, (rgb, depth) in enumerate(data)]
config = get_preset(preset).with_overrides(epochs=epochs)
with tempfile.TemporaryDirectory() as tmp:
    cpu0, wall0 = time.process_time(), time.perf_counter()
    result = train(samples, Path(tmp) / "run", config=config, threads=threads, device="cpu",
                   show_progress=False)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
digest = hashlib.sha256()
for name, tensor in sorted(result.model.state_dict().items()):
    digest.update(name.encode())
    digest.update(tensor.detach().contiguous().numpy().tobytes())
import rsd
print(json.dumps({"cpu_s": cpu, "wall_s": wall, "weights_sha256": digest.hexdigest(),
                  "final_loss": result.history[-1]["loss"], "rsd": str(Path(rsd.__file__).parent)}))
"""


def _run(checkout: Path, args: argparse.Namespace) -> dict[str, Any]:
    env = {**os.environ, "RSD_PROGRESS": "0", "OMP_NUM_THREADS": str(args.threads)}
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(checkout), args.preset, str(args.frames),
         str(args.epochs), str(args.threads)],
        capture_output=True, text=True, check=True, env=env, cwd=checkout,
    )  # fmt: skip
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    sys.path.insert(0, str(ROOT))
    from _intervals import t_interval

    from rsd.provenance import environment, load_average

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--baseline", type=Path, required=True, help="the other rsd checkout")
    parser.add_argument("--preset", default="standard", help="student preset (default standard)")
    parser.add_argument("--frames", type=int, default=32, help="synthetic frames (default 32)")
    parser.add_argument("--epochs", type=int, default=2, help="epochs (default 2)")
    parser.add_argument(
        "--threads", type=int, default=1, help="torch threads (default 1, as the suites)"
    )
    parser.add_argument("--pairs", type=int, default=4)
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()

    start = {"environment": environment(), "load_at_start": load_average(),
             "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}  # fmt: skip
    pairs = []
    for i in range(args.pairs):
        order = ("baseline", "this") if i % 2 == 0 else ("this", "baseline")
        runs = {name: _run(args.baseline if name == "baseline" else ROOT, args) for name in order}
        pairs.append(runs)
        print(f"pair {i + 1}: this {runs['this']['cpu_s']:.1f} CPU-s, "
              f"baseline {runs['baseline']['cpu_s']:.1f} CPU-s", flush=True)  # fmt: skip
    diffs = [p["this"]["cpu_s"] - p["baseline"]["cpu_s"] for p in pairs]
    mean, half = t_interval(diffs)
    this_mean = sum(p["this"]["cpu_s"] for p in pairs) / len(pairs)
    base_mean = sum(p["baseline"]["cpu_s"] for p in pairs) / len(pairs)
    same = len({p[k]["weights_sha256"] for p in pairs for k in p}) == 1
    print(f"{args.preset}, {args.frames} frames x {args.epochs} epochs, {args.threads} thread(s): "
          f"this - baseline {mean:+.1f} CPU-s [{mean - half:+.1f}, {mean + half:+.1f}] "
          f"(95 % t-interval, {len(pairs)} pairs); this / baseline {this_mean / base_mean:.3f}; "
          f"weights {'the same to the bit' if same else 'DIFFERENT'}")  # fmt: skip
    if args.json is not None:
        args.json.write_text(json.dumps({
            **start, "load_at_end": load_average(), "args": {k: str(v) for k, v in vars(args).items()},
            "pairs": pairs, "diff_cpu_s": {"mean": mean, "half_width_95": half},
            "ratio_of_means": this_mean / base_mean, "same_weights": same,
        }, indent=2) + "\n")  # fmt: skip


if __name__ == "__main__":
    main()
