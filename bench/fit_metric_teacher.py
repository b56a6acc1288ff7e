"""Fit metric-teacher parameters to the paper's Table 2 row T_met (the baseline row only).

The ``kitti-vkitti2`` preset itself is identified by ``bench/validate_paper.py``, which fits
several error families on the baseline *and* MSE rows and scores held-out rows on unseen scenes
(docs/validation.md); this script remains the quick way to fit any ``--free`` set to the
baseline row alone, starting from the current preset.

Targets (Table 2, first row; metric teacher vs KITTI ground truth): d1 0.773, AbsRel 0.171,
RMSE 4.406 m, RMSE log 0.199. Here the emulator's prediction is scored against *exact* depth of
rendered default-recipe frames with rsd.metrics.compute (Garg crop, 1e-3 < gt < 80 m, mean over
frames). The parameters named by ``--free`` are fitted (default: scale_bias, scale_sigma,
far_compression, field_sigma, artefact_sigma); the others keep the preset's values
(edge-preserving blur of 8 px, two 30 px artefacts a frame, ...).
The objective is the sum of squared relative misses of the four metrics, minimised by
Nelder-Mead over common random numbers (``--draws`` fixed seeds per frame), so a rerun with the
same frames and seeds gives the same numbers.

Run (renders 3 recipes x 2 seeds x 3 frames at 621x188 into cache/fit-drives the first time)::

    .venv/bin/python bench/fit_metric_teacher.py
    .venv/bin/python bench/fit_metric_teacher.py --dataset DRIVE --dataset DRIVE2
    .venv/bin/python bench/fit_metric_teacher.py --synthetic 12          # no renderer needed
    .venv/bin/python bench/fit_metric_teacher.py --check                 # score the preset only

It prints the fitted parameters and their figures and writes them to ``--out`` (JSON).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace

import numpy as np
from _teacher_frames import (
    REPO,
    add_fit_arguments,
    add_frame_arguments,
    load_frames,
    relative_loss,
    write_fit_report,
)
from scipy.optimize import minimize

sys.path.insert(0, str(REPO))

from rsd.metrics import aggregate, compute
from rsd.teachers.metric import METRIC_PRESETS, MetricTeacherParams, emulate_metric

TARGETS = {"d1": 0.773, "abs_rel": 0.171, "rmse": 4.406, "rmse_log": 0.199}
FREE = ("scale_bias", "scale_sigma", "far_compression", "field_sigma", "artefact_sigma")


def _encode(name: str, value: float) -> float:
    # Unconstrained coordinates: identity for the bias, logit for the compression in [0, 0.9), log else.
    if name == "scale_bias":
        return value
    if name == "far_compression":
        return float(np.log(value / (0.9 - value)))
    return float(np.log(value))


def _decode(name: str, x: float) -> float:
    if name == "scale_bias":
        return float(x)
    if name == "far_compression":
        return float(0.9 / (1 + np.exp(-x)))
    return float(np.exp(x))


def evaluate(params: MetricTeacherParams, frames: list, draws: int, seed: int) -> dict[str, float]:  # type: ignore[type-arg]
    rows = []
    for i, frame in enumerate(frames):
        for k in range(draws):
            rng = np.random.default_rng(np.random.SeedSequence([seed, i, k]))
            pred, _ = emulate_metric(frame.depth, params, rng)
            rows.append(compute(pred, frame.depth, crop="garg"))
    agg = aggregate(rows, n_boot=1)
    return {
        key: float(agg[key]["mean"] if isinstance(agg[key], dict) else agg[key]) for key in TARGETS
    }


def to_params(
    theta: np.ndarray, base: MetricTeacherParams, free: tuple[str, ...]
) -> MetricTeacherParams:
    return replace(base, **{name: _decode(name, x) for name, x in zip(free, theta)})


def loss(figures: dict[str, float]) -> float:
    return relative_loss(figures, TARGETS)


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_frame_arguments(parser)
    add_fit_arguments(
        parser, draws=3, iterations=150, out=REPO / "bench" / "results" / "fit_metric_teacher.json"
    )
    parser.add_argument("--free", nargs="+", default=list(FREE), help="parameters to fit")
    args = parser.parse_args()
    frames, described = load_frames(args)
    print(f"frames: {described}", file=sys.stderr)
    base = METRIC_PRESETS["kitti-vkitti2"]
    t0 = time.time()
    if args.check:
        fitted, figures = base, evaluate(base, frames, args.draws, args.seed)
    else:
        free = tuple(args.free)
        x0 = np.array([_encode(name, getattr(base, name)) for name in free])
        history: list[float] = []

        def objective(theta: np.ndarray) -> float:
            value = loss(evaluate(to_params(theta, base, free), frames, args.draws, args.seed))
            history.append(value)
            if len(history) % 10 == 0:
                print(
                    f"  eval {len(history)}: loss {min(history):.5f}", file=sys.stderr, flush=True
                )
            return value

        result = minimize(
            objective,
            x0,
            method="Nelder-Mead",
            options={"maxiter": args.iterations, "xatol": 1e-3, "fatol": 1e-6},
        )
        fitted = to_params(result.x, base, free)
        figures = evaluate(fitted, frames, args.draws, args.seed)
    write_fit_report(
        args,
        described=described,
        n_frames=len(frames),
        targets=TARGETS,
        figures=figures,
        loss=loss(figures),
        params={k: getattr(fitted, k) for k in args.free},
        resolved=fitted.to_dict(),
        t0=t0,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
