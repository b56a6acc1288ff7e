"""Fit the ``depth-anything-v2-large`` relative-teacher preset to DAv2-Large's zero-shot KITTI figures.

Targets (Depth Anything V2 paper, zero-shot relative depth on KITTI): AbsRel 0.074, d1 0.946.
Protocol, as relative-depth papers evaluate: the emulator's output is aligned to the exact depth
by least squares in disparity space (``1/d ≈ s·rel + t`` over the valid pixels, with
rsd.calib.fit_scale_shift(estimator="lsq")), inverted, and scored with rsd.metrics.compute
(Garg crop, 1e-3 < gt < 80 m, mean over frames). Two parameters are fitted — noise_sigma (per
pixel) and offset_sigma (low-frequency additive offset, which hurts far range most) — with
warp_gamma and field_sigma fixed at the preset's values; outliers are off (outlier_rate 0: the preset describes the clean model, outliers are
what experiments add). Nelder-Mead over common random numbers, so reruns repeat.

Run::

    .venv/bin/python bench/fit_relative_teacher.py                  # default-recipe renders
    .venv/bin/python bench/fit_relative_teacher.py --synthetic 12   # no renderer needed
    .venv/bin/python bench/fit_relative_teacher.py --check          # score the preset only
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

from rsd.calib import fit_scale_shift
from rsd.metrics import aggregate, compute
from rsd.teachers.relative import RELATIVE_PRESETS, RelativeTeacherParams, emulate_relative

TARGETS = {"abs_rel": 0.074, "d1": 0.946}
REPORTED = ("d1", "abs_rel", "rmse", "rmse_log")


def aligned_depth(rel: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Least-squares alignment of ``rel`` to ``1/depth`` on valid pixels (< 80 m), inverted."""
    valid = (depth > 1e-3) & (depth < 80.0)
    fit = fit_scale_shift(
        rel[valid].astype(np.float64), 1.0 / depth[valid].astype(np.float64), estimator="lsq"
    )
    disp = fit.scale * rel.astype(np.float64) + fit.shift
    return np.where(disp > 0, 1.0 / np.maximum(disp, 1e-6), 80.0).astype(np.float32)


def evaluate(
    params: RelativeTeacherParams, frames: list, draws: int, seed: int
) -> dict[str, float]:  # type: ignore[type-arg]
    rows = []
    for i, frame in enumerate(frames):
        for k in range(draws):
            rng = np.random.default_rng(np.random.SeedSequence([seed, i, k]))
            out = emulate_relative(frame.depth, params, rng, semantics=frame.semantics)
            rows.append(
                compute(aligned_depth(out.prediction, frame.depth), frame.depth, crop="garg")
            )
    agg = aggregate(rows, n_boot=1)
    return {key: float(agg[key]) for key in REPORTED}


def to_params(theta: np.ndarray, base: RelativeTeacherParams) -> RelativeTeacherParams:
    return replace(base, noise_sigma=float(np.exp(theta[0])), offset_sigma=float(np.exp(theta[1])))


def loss(figures: dict[str, float]) -> float:
    return relative_loss(figures, TARGETS)


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_frame_arguments(parser)
    add_fit_arguments(
        parser, draws=2, iterations=80, out=REPO / "bench" / "results" / "fit_relative_teacher.json"
    )
    args = parser.parse_args()
    frames, described = load_frames(args)
    print(f"frames: {described}", file=sys.stderr)
    base = RELATIVE_PRESETS["depth-anything-v2-large"]
    t0 = time.time()
    if args.check:
        fitted = base
    else:
        x0 = np.log([base.noise_sigma, base.offset_sigma])
        result = minimize(
            lambda th: loss(evaluate(to_params(th, base), frames, args.draws, args.seed)),
            x0,
            method="Nelder-Mead",
            options={"maxiter": args.iterations, "xatol": 1e-3, "fatol": 1e-7},
        )
        fitted = to_params(result.x, base)
    figures = evaluate(fitted, frames, args.draws, args.seed)
    write_fit_report(
        args,
        described=described,
        n_frames=len(frames),
        targets=TARGETS,
        figures=figures,
        loss=loss(figures),
        params={
            k: getattr(fitted, k)
            for k in ("noise_sigma", "offset_sigma", "field_sigma", "warp_gamma")
        },
        resolved=fitted.to_dict(),
        t0=t0,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
