"""Student performance: quick-preset wall time and peak memory, training throughput, GPU check.

Sections (all by default on CPU; ``--device cuda`` runs the GPU section only):

* ``throughput``: training steps (forward, SILog, backward, AdamW) of the default student, under
  the torch settings ``rsd.student.train`` sets (its deterministic algorithms, no NaN fill), at
  128×416 and 196×644, batch 8: warm-up steps, then ``--repeats`` timed blocks; median and
  spread (min, max) of images/s.
* ``quick``: the whole ``quick`` preset (100 synthetic road frames of 128×416, 8 epochs)
  run in a child process, so its wall time and peak RSS are its own; repeated ``--quick-repeats``
  times.
* ``gpu`` (``--device cuda``): images/s of the ``paper`` preset's training step (196×644, batch
  32) on the GPU, fp32, after warm-up.

The frames are synthetic (``rsd.testing.student_frames``) so the benchmark needs no rendered
drive. Results go to stdout as a table and to ``--json`` (default
``bench/results/perf_student.json``) with the commit, versions, threads and device.

Usage::

    .venv/bin/python bench/perf_student.py --threads 2
    .venv/bin/python bench/perf_student.py --device cuda --json bench/results/perf_student_gpu.json
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from rsd.provenance import environment, load_average  # noqa: E402
from rsd.student import StudentConfig, build_student, count_parameters, get_loss, get_preset  # noqa: E402
from rsd.student._adamw import AdamW  # noqa: E402
from rsd.student.training import _deterministic_torch  # noqa: E402


def _metadata(device: str, threads: int) -> dict[str, Any]:
    meta: dict[str, Any] = {
        **environment(),
        "threads": threads,
        "device": device,
        "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    if device.startswith("cuda"):
        meta["gpu"] = torch.cuda.get_device_name(0)
    return meta


def _summary(values: list[float]) -> dict[str, Any]:
    return {
        "median": statistics.median(values),
        "min": min(values),
        "max": max(values),
        "values": values,
    }


def _training_step(
    size: tuple[int, int],
    *,
    batch: int,
    device: str,
    precision: str,
    memory_format: torch.memory_format | None = None,
) -> tuple[Any, int]:
    """One training step of the default student at ``size`` (a closure) and its parameter count."""
    from rsd.student.precision import mixed_precision

    config = StudentConfig(input_height=size[0], input_width=size[1])
    model = build_student(config)
    if memory_format is not None:
        model.memory_format = memory_format
        model.to(memory_format=memory_format)  # type: ignore[call-overload]
    model = model.to(device).train()
    optimizer = AdamW(model.parameters(), lr=1e-4)  # the student's (rsd.student._adamw)
    loss_fn = get_loss("silog")
    gen = torch.Generator().manual_seed(0)
    rgb = torch.rand(batch, 3, *size, generator=gen).to(device)
    label = (torch.rand(batch, *size, generator=gen) * 70 + 1).to(device)
    valid = label > 0
    autocast = mixed_precision(precision, torch.device(device))

    def step() -> None:
        with autocast:  # as rsd.student.training.train: the forward only
            pred = model(rgb)
        loss = loss_fn(pred, label, valid)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    return step, count_parameters(model)


def train_throughput(
    size: tuple[int, int],
    *,
    batch: int,
    device: str,
    warmup: int,
    steps: int,
    repeats: int,
    memory_format: torch.memory_format | None = None,
    precisions: tuple[str, ...] = ("fp32",),
) -> dict[str, Any]:
    """Images/s of training steps of the default student at ``size``, per precision (the
    precisions' timed blocks alternate, so a slow spell of the machine hits each alike);
    ``memory_format``: a layout other than the student's own (channels-last), for
    ``perf_student_layout.py``. ``images_per_s`` is the first precision's."""
    made = {
        p: _training_step(
            size, batch=batch, device=device, precision=p, memory_format=memory_format
        )
        for p in precisions
    }
    with _deterministic_torch(None, torch.device(device)):  # the torch settings training runs at
        for step, _ in made.values():
            for _ in range(warmup):
                step()
        rates: dict[str, list[float]] = {p: [] for p in precisions}
        for _ in range(repeats):
            for p, (step, _) in made.items():
                if device.startswith("cuda"):
                    torch.cuda.synchronize()
                t0 = time.perf_counter()
                for _ in range(steps):
                    step()
                if device.startswith("cuda"):
                    torch.cuda.synchronize()
                rates[p].append(batch * steps / (time.perf_counter() - t0))
    out: dict[str, Any] = {
        "size": list(size),
        "batch": batch,
        "parameters": made[precisions[0]][1],
        "images_per_s": _summary(rates[precisions[0]]),
    }
    if len(precisions) > 1:
        out["by_precision"] = {p: _summary(r) for p, r in rates.items()}
        out["ratio_to_first"] = {
            p: _summary([b / a for a, b in zip(rates[precisions[0]], r, strict=True)])
            for p, r in rates.items()
        }
    return out


def _print_rates(
    what: str, row: dict[str, Any], precisions: tuple[str, ...], *, parameters: int | None = None
) -> None:
    by = row.get("by_precision", {precisions[0]: row["images_per_s"]})
    parts = [
        f"{p} {r['median']:.1f} img/s (min {r['min']:.1f}, max {r['max']:.1f})"
        for p, r in by.items()
    ]
    if "ratio_to_first" in row:
        parts += [
            f"{p}/{precisions[0]} {r['median']:.2f}x [{r['min']:.2f}, {r['max']:.2f}]"
            for p, r in row["ratio_to_first"].items() if p != precisions[0]
        ]  # fmt: skip
    tail = f", {parameters:,} parameters" if parameters is not None else ""
    print(f"{what}: " + "; ".join(parts) + tail)


def quick_child(threads: int) -> None:
    """Run the quick preset once (in this process) and print one JSON line."""
    from rsd.student import StudentSample, train
    from rsd.testing import student_frames

    t0 = time.perf_counter()
    frames = student_frames(100, shape=(128, 416), seed=0)  # the quick suite renders 416×128
    samples = [StudentSample(rgb, depth, f"{i:06d}") for i, (rgb, depth) in enumerate(frames)]
    t_data = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t1 = time.perf_counter()
        cpu0 = time.process_time()
        result = train(
            samples,
            Path(tmp) / "run",
            config=get_preset("quick"),
            threads=threads,
            device="cpu",
            show_progress=False,
        )
        t_train = time.perf_counter() - t1
        cpu_train = time.process_time() - cpu0
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(
        json.dumps(
            {
                "frames_seconds": t_data,
                "train_seconds": t_train,
                "peak_rss_mib": usage.ru_maxrss / 1024,
                "train_cpu_seconds": cpu_train,
                "load_average": load_average(),
                "epochs": len(result.history),
                "final_loss": result.history[-1]["loss"],
                "epoch_images_per_s": [r["images_per_s"] for r in result.history],
            }
        )
    )


def quick_runs(threads: int, repeats: int) -> dict[str, Any]:
    """Wall time and peak RSS of the quick preset, each run in a fresh child process."""
    runs = []
    for _ in range(repeats):
        out = subprocess.run(
            [sys.executable, __file__, "--quick-child", "--threads", str(threads)],
            capture_output=True,
            text=True,
            check=True,
            env={**os.environ, "RSD_PROGRESS": "0"},
        )
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return {
        "train_seconds": _summary([r["train_seconds"] for r in runs]),
        "train_cpu_seconds": _summary([r["train_cpu_seconds"] for r in runs]),
        "peak_rss_mib": _summary([r["peak_rss_mib"] for r in runs]),
        "runs": runs,
    }


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2)")
    parser.add_argument(
        "--device", default="cpu", help="cpu (throughput + quick) or cuda (paper-preset GPU check)"
    )
    parser.add_argument("--repeats", type=int, default=5, help="timed blocks per throughput size")
    parser.add_argument("--steps", type=int, default=3, help="training steps per timed block")
    parser.add_argument("--quick-repeats", type=int, default=2, help="quick-preset runs")
    parser.add_argument("--skip-quick", action="store_true", help="throughput only")
    parser.add_argument(
        "--precision",
        default="fp32,bf16",
        help="training precisions to time, alternating (comma list of fp32, bf16; default both)",
    )
    parser.add_argument(
        "--json", type=Path, default=ROOT / "bench" / "results" / "perf_student.json"
    )
    parser.add_argument("--quick-child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    precisions = tuple(p.strip() for p in args.precision.split(",") if p.strip())
    if not precisions or not set(precisions) <= {"fp32", "bf16"}:
        parser.error(f"--precision: expected a comma list of fp32, bf16, got {args.precision!r}")
    torch.set_num_threads(args.threads)
    if args.quick_child:
        quick_child(args.threads)
        return 0

    result: dict[str, Any] = {"meta": _metadata(args.device, args.threads)}
    if args.device.startswith("cuda"):
        if not torch.cuda.is_available():
            print("--device cuda: no CUDA device visible to torch", file=sys.stderr)
            return 2
        paper = get_preset("paper")
        result["gpu_paper_preset"] = train_throughput(
            paper.model.input_size,
            batch=paper.batch_size,
            device=args.device,
            warmup=5,
            steps=10,
            repeats=args.repeats,
            precisions=precisions,
        )
        _print_rates(f"paper preset (196x644, batch 32) on {result['meta']['gpu']}",
                     result["gpu_paper_preset"], precisions)  # fmt: skip
    else:
        result["throughput"] = [
            train_throughput(
                size,
                batch=batch,
                device="cpu",
                warmup=2,
                steps=args.steps,
                repeats=args.repeats,
                precisions=precisions,
            )
            for size, batch in (((128, 416), 8), ((196, 644), 8), ((192, 640), 16))
        ]
        for row in result["throughput"]:
            _print_rates(f"train {row['size'][0]}x{row['size'][1]} batch {row['batch']}", row,
                         precisions, parameters=row["parameters"])  # fmt: skip
        if not args.skip_quick:
            result["quick_preset"] = quick_runs(args.threads, args.quick_repeats)
            q = result["quick_preset"]
            print(
                f"quick preset (100 frames 128x416, 8 epochs): train {q['train_seconds']['median']:.1f} s "
                f"(min {q['train_seconds']['min']:.1f}, max {q['train_seconds']['max']:.1f}), "
                f"CPU time {q['train_cpu_seconds']['median']:.1f} s; "
                f"peak RSS {q['peak_rss_mib']['max']:.0f} MiB"
            )
    result["meta"]["load_after"] = load_average()
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
