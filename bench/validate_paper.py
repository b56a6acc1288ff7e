"""Identify the metric-teacher emulator against the paper's Table 2, with held-out rows.

Protocol (docs/validation.md)
-----------------------------
* **Teachers.** Relative: ``relative-emulator`` preset ``depth-anything-v2-large`` (affine in
  disparity like Depth Anything, sky -> 0), one map per frame whatever the fit space. Metric:
  ``metric-emulator`` (cap 80 m, sky at the cap) in one of several structurally different error
  FAMILIES, each with <= 5 free parameters (``FAMILIES`` below).
* **Calibration** (the configuration the fit and the verdict use): ``space="disparity"``, paper
  settings (1000 hypotheses, 50-point samples, threshold 0.1 in the space's unit, 1/m here),
  fit region ``uncapped`` (``calibrate(fit_region="uncapped")``: pixels where the metric teacher
  is below its cap, 80 m).
* **Fit set** (declared): the paper's baseline row (AbsRel 0.171, d1 0.773, RMSE log 0.199, and
  RMSE 4.406 at a quarter weight) and its MSE row (AbsRel 0.152), on the FITTING scenes (scene
  seeds 0-1 of each recipe). Objective: weighted sum of squared relative misses; Nelder-Mead in
  bounded coordinates over common random numbers (fixed draws per frame), few evaluations.
* **Held-out rows**: masked MSE, RANSAC, masked RANSAC (and the MSE row and baseline again), on
  HELD-OUT scenes (scene seeds 100+, never used for fitting) with >= 3 emulator seeds; per-frame
  AbsRel is averaged over the emulator seeds, intervals are paired percentile bootstraps over
  frames. Everything is scored against exact depth with ``rsd.metrics.compute`` (Garg crop,
  1e-3 < gt < 80 m).
* **Acceptance** (``ACCEPTANCE``, stated before measuring and printed first).

Then, for the chosen family (the passing family closest to the paper's held-out rows), a sweep:
space in {depth, disparity} x fit region in {all, uncapped} x threshold (depth 0.01..5 m,
disparity 1e-4..0.1 1/m) for ransac and masked_ransac, with the inlier fraction.

Run (renders 3 recipes x 2 seeds x 4 frames and 3 recipes x 4 seeds x 9 frames at 621x188,
spp 4, under /work/cache-validate the first time)::

    PYTHONPATH=$PWD .venv/bin/python bench/validate_paper.py            # ~15 min on 2 cores
    PYTHONPATH=$PWD .venv/bin/python bench/validate_paper.py --quick    # ~2 min smoke check

Writes ``bench/results/validate_paper.json`` (``--out``; ``--quick`` writes
``validate_paper_quick.json`` in the cache folder).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from _teacher_frames import REPO, FitFrame, render_default_drives, rendered_frames
from scipy.optimize import minimize

sys.path.insert(0, str(REPO))

from rsd.calib import calibrate
from rsd.metrics import compute, paired_bootstrap, valid_mask
from rsd.teachers.metric import (
    MetricDraws,
    MetricTeacherParams,
    draw_metric_noise,
    finish_metric,
    structure_log_depth,
)
from rsd.teachers.relative import RELATIVE_PRESETS, emulate_relative

CACHE = Path(os.environ.get("RSD_VALIDATE_CACHE", "/work/cache-validate"))
RECIPES = ("urban", "residential", "highway")
PAPER = {  # Table 2 (KITTI Eigen split, metric teacher DA-V2-L fine-tuned on VKITTI2)
    "baseline": {"d1": 0.773, "abs_rel": 0.171, "rmse": 4.406, "rmse_log": 0.199},
    "mse": {"d1": 0.806, "abs_rel": 0.152, "rmse": 4.501, "rmse_log": 0.186},
    "masked_mse": {"d1": 0.836, "abs_rel": 0.134, "rmse": 4.047, "rmse_log": 0.168},
    "ransac": {"d1": 0.809, "abs_rel": 0.153, "rmse": 4.308, "rmse_log": 0.183},
    "masked_ransac": {"d1": 0.836, "abs_rel": 0.134, "rmse": 4.043, "rmse_log": 0.167},
}
HYBRIDS = ("mse", "masked_mse", "ransac", "masked_ransac")
#: The fit set: (row, metric, weight). Everything else is held out.
FIT_TARGETS = (
    ("baseline", "abs_rel", 1.0),
    ("baseline", "d1", 1.0),
    ("baseline", "rmse_log", 1.0),
    ("baseline", "rmse", 0.25),
    ("mse", "abs_rel", 1.0),
)
MSE_CHANGE = (-14.4, -7.8)  # the paper's -11.1 % +- 30 %
MASKED_CHANGE = (-28.1, -15.1)  # the paper's -21.6 % +- 30 %
ACCEPTANCE = (
    ("baseline_abs_rel", "baseline AbsRel within 0.171 +- 0.015"),
    ("baseline_d1", "baseline d1 within 0.773 +- 0.03"),
    (
        "hybrids_beat_baseline",
        "every hybrid beats the baseline: paired 95 % interval of per-frame AbsRel difference < 0",
    ),
    ("masked_beats_unmasked", "masked < unmasked (MSE and RANSAC): paired 95 % interval < 0"),
    ("ransac_close_to_mse", "|RANSAC - MSE| <= 0.005 AbsRel (masked and unmasked)"),
    ("mse_change", f"MSE AbsRel change vs baseline in [{MSE_CHANGE[0]}, {MSE_CHANGE[1]}] %"),
    (
        "masked_change",
        f"masked RANSAC AbsRel change vs baseline in [{MASKED_CHANGE[0]}, {MASKED_CHANGE[1]}] %",
    ),
)
#: The calibration configuration of the fit and the verdict.
PRIMARY = {"space": "disparity", "threshold": 0.1, "region": "uncapped"}
METRIC_STREAM, RELATIVE_STREAM = 0x3E7, 0x5E1


# --------------------------------------------------------------------------- families

_COMMON = MetricTeacherParams(
    blur="edge-preserving",
    blur_radius_px=8.0,
    blur_eps=0.01,
    scale_bias=0.0,
    scale_sigma=0.0,
    far_compression=0.0,
    field_sigma=0.0,
    field_scale_px=150.0,
    artefact_rate=0.0,
    artefact_radius_px=30.0,
    artefact_sigma=0.0,
)


@dataclass(frozen=True)
class Free:
    """A free parameter: a field of MetricTeacherParams (``band_bias[k]`` for one band, or a
    derived name handled by the family's ``build``), its bounds and its start."""

    name: str
    low: float
    high: float
    start: float

    def encode(self, v: float) -> float:
        u = (v - self.low) / (self.high - self.low)
        u = min(max(u, 1e-4), 1 - 1e-4)
        return math.log(u / (1 - u))

    def decode(self, x: float) -> float:
        return self.low + (self.high - self.low) / (1 + math.exp(-x))


@dataclass(frozen=True)
class Family:
    name: str
    description: str
    base: MetricTeacherParams
    free: tuple[Free, ...]

    def build(self, values: dict[str, float]) -> MetricTeacherParams:
        fields: dict[str, Any] = {}
        bias = list(self.base.band_bias)
        touched_bias = False
        for name, v in values.items():
            if name.startswith("band_bias["):
                bias[int(name[10:-1])] = v
                touched_bias = True
            elif name in ("bias_near", "bias_far"):
                touched_bias = True
            else:
                fields[name] = v
        if "bias_near" in values:  # a straight line in ln d from the first to the last band centre
            ln = np.log(self.base.band_depths_m)
            t = (ln - ln[0]) / (ln[-1] - ln[0])
            bias = list(values["bias_near"] + (values["bias_far"] - values["bias_near"]) * t)
        if touched_bias:
            fields["band_bias"] = tuple(float(b) for b in bias)
        return replace(self.base, **fields)


FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family(
            "band-bias",
            "per-distance-band bias curve only (5 bands), fixed detail blur",
            _COMMON,
            tuple(
                Free(f"band_bias[{k}]", -0.6, 0.6, b)
                for k, b in enumerate((0.25, 0.15, 0.1, 0.05, 0.0))
            ),
        ),
        Family(
            "scale-field",
            "per-image scale (log-normal) + low-frequency field + local artefacts",
            replace(_COMMON, artefact_rate=2.0),
            (
                Free("scale_bias", -0.5, 0.5, 0.07),
                Free("scale_sigma", 0.0, 0.5, 0.1),
                Free("field_sigma", 0.0, 0.5, 0.15),
                Free("artefact_sigma", 0.0, 1.5, 0.35),
            ),
        ),
        Family(
            "edge-far",
            "edge blur (flying pixels) + thin-structure loss + far compression + scale",
            _COMMON,
            (
                Free("edge_blur_px", 0.0, 20.0, 6.0),
                Free("thin_loss_px", 0.0, 24.0, 8.0),
                Free("far_compression", 0.0, 0.8, 0.3),
                Free("scale_bias", -0.5, 0.5, 0.1),
            ),
        ),
        Family(
            "legacy-mix",
            "the pre-cap kitti-vkitti2 structure: scale, far compression, field, artefacts",
            replace(_COMMON, artefact_rate=2.0),
            (
                Free("scale_bias", -0.5, 0.5, 0.1234),
                Free("scale_sigma", 0.0, 0.5, 0.034),
                Free("far_compression", 0.0, 0.8, 0.317),
                Free("field_sigma", 0.0, 0.5, 0.1426),
                Free("artefact_sigma", 0.0, 1.5, 1.0082),
            ),
        ),
        Family(
            "shrinking-bias",
            "over-estimate shrinking linearly in ln d (near, far) + scale spread + field + edge blur",
            _COMMON,
            (
                Free("bias_near", -0.6, 0.6, 0.25),
                Free("bias_far", -0.6, 0.6, 0.0),
                Free("scale_sigma", 0.0, 0.5, 0.1),
                Free("field_sigma", 0.0, 0.5, 0.1),
                Free("edge_blur_px", 0.0, 20.0, 2.0),
            ),
        ),
    )
}

# --------------------------------------------------------------------------- frames and teachers


@dataclass
class Frame:
    """One scene frame with everything cached that does not depend on the metric parameters."""

    index: int  # global frame index (teacher seeds)
    source: str
    depth: np.ndarray
    semantics: np.ndarray
    sky: np.ndarray
    eval_index: np.ndarray  # flat indices of the pixels rsd.metrics.compute scores
    gt: np.ndarray  # float64 gt on eval_index
    relative: dict[int, np.ndarray]  # emulator seed -> relative teacher output (on the stride grid)
    draws: dict[int, MetricDraws]  # emulator seed -> metric teacher draws (full resolution)
    stride: int = 1  # predictions, eval_index and relative are on the grid [::stride, ::stride]


def _relative(frame: FitFrame, index: int, seed: int) -> np.ndarray:
    path = (
        CACHE
        / "teachers"
        / "relative-dav2l"
        / f"{frame.source.replace('/', '_')}-i{index}-s{seed}.npy"
    )
    if path.is_file():
        return np.load(path)
    rng = np.random.default_rng(np.random.SeedSequence([seed, index, RELATIVE_STREAM]))
    out = emulate_relative(
        frame.depth, RELATIVE_PRESETS["depth-anything-v2-large"], rng, semantics=frame.semantics
    ).prediction
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, out)
    return out


def prepare(
    frames: list[FitFrame],
    first_index: int,
    seeds: tuple[int, ...],
    noise_params: MetricTeacherParams,
    *,
    stride: int = 1,
) -> list[Frame]:
    """Frames with their teachers' draws cached. ``stride > 1`` scores every ``stride``-th pixel
    (the metric teacher is still emulated at full resolution: its steps after the blurs are
    per-pixel, so the subsampled prediction is exact on the kept pixels)."""
    out = []
    st = (slice(None, None, stride),) * 2
    for k, f in enumerate(frames):
        i = first_index + k
        vm = valid_mask(f.depth, crop="garg")[st]
        idx = np.flatnonzero(vm)
        draws = {
            s: draw_metric_noise(
                f.depth.shape,
                noise_params,
                np.random.default_rng(np.random.SeedSequence([s, i, METRIC_STREAM])),
            )
            for s in seeds
        }
        out.append(
            Frame(
                i,
                f.source,
                f.depth,
                f.semantics,
                ~(f.depth > 0),
                idx,
                f.depth[st].ravel()[idx].astype(np.float64),
                {s: np.ascontiguousarray(_relative(f, i, s)[st]) for s in seeds},
                draws,
                stride,
            )
        )
    return out


def noise_draws(frame: Frame, seed: int, params: MetricTeacherParams) -> MetricDraws:
    """The frame's cached draws, valid for any parameters with the same field scale, artefact
    rate and radius (the amplitudes are applied in ``finish_metric``)."""
    d = frame.draws[seed]
    if params.artefact_rate != 2.0 and params.artefact_rate != 0.0:
        raise ValueError("cached draws assume artefact_rate 0 or 2")
    if params.artefact_rate == 0.0 and d.artefacts is not None:
        return MetricDraws(d.field, None, 0, d.scale_z)
    return d


class StructureCache:
    """``structure_log_depth`` per frame, for the last few structural parameter sets."""

    def __init__(self, size: int = 6) -> None:
        self.size = size
        self.entries: dict[tuple[Any, ...], dict[int, np.ndarray]] = {}

    def get(self, frame: Frame, params: MetricTeacherParams) -> np.ndarray:
        key = (
            params.blur,
            params.blur_radius_px,
            params.blur_eps,
            round(params.edge_blur_px, 2),
            round(params.thin_loss_px, 1),
            params.sky_m,
        )
        per = self.entries.get(key)
        if per is None:
            if len(self.entries) >= self.size:
                self.entries.pop(next(iter(self.entries)))
            per = self.entries[key] = {}
        if frame.index not in per:
            p = replace(params, edge_blur_px=key[3], thin_loss_px=key[4])
            per[frame.index] = structure_log_depth(frame.depth, p)
        return per[frame.index]


def metric_prediction(
    frame: Frame, seed: int, params: MetricTeacherParams, cache: StructureCache
) -> np.ndarray:
    """The metric teacher's prediction on the frame's stride grid (cached structure and draws)."""
    logd, draws = cache.get(frame, params), noise_draws(frame, seed, params)
    if frame.stride > 1:
        st = (slice(None, None, frame.stride),) * 2
        logd = logd[st]
        draws = MetricDraws(
            None if draws.field is None else draws.field[st],
            None if draws.artefacts is None else draws.artefacts[st],
            draws.n_artefacts,
            draws.scale_z,
        )
        return finish_metric(logd, frame.sky[st], draws, params)[0]
    return finish_metric(logd, frame.sky, draws, params)[0]


def fast_metrics(pred: np.ndarray, frame: Frame) -> dict[str, float]:
    """AbsRel, d1, RMSE, RMSE log exactly as rsd.metrics.compute (checked in ``self_check``)."""
    p = np.clip(pred.ravel()[frame.eval_index].astype(np.float64), 1e-3, 80.0)
    g = frame.gt
    r = p / g
    lr = np.log(r)
    return {
        "abs_rel": float(np.mean(np.abs(g - p) / g)),
        "d1": float(np.count_nonzero(np.maximum(r, 1 / r) < 1.25) / g.size),
        "rmse": math.sqrt(float(np.mean((g - p) ** 2))),
        "rmse_log": math.sqrt(float(np.dot(lr, lr) / g.size)),
    }


def pseudo(
    metric: np.ndarray,
    rel: np.ndarray,
    method: str,
    *,
    space: str,
    threshold: float,
    region: str,
    cap: float,
    seed: int,
) -> tuple[np.ndarray, float | None]:
    if method == "baseline":
        return metric, None
    res = calibrate(
        metric,
        rel,
        method=method,
        space=space,
        threshold=threshold,
        fit_region=region,
        metric_cap=cap,
        seed=seed,
    )
    return res.depth, res.inlier_fraction


# --------------------------------------------------------------------------- statistics


def paired_interval(
    diff: np.ndarray, *, n_boot: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """Mean of per-frame differences and its paired 95 % bootstrap interval (rsd.metrics.paired_bootstrap)."""
    d = paired_bootstrap(diff, np.zeros_like(diff), n_boot=n_boot, seed=seed)
    return d.mean, d.lo, d.hi


def ratio_interval(
    a: np.ndarray, b: np.ndarray, *, n_boot: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """``100·(mean(a)/mean(b) − 1)`` and its paired 95 % bootstrap interval, percent."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, a.size, size=(n_boot, a.size))
    r = 100 * (a[idx].mean(axis=1) / b[idx].mean(axis=1) - 1)
    return (
        float(100 * (a.mean() / b.mean() - 1)),
        float(np.percentile(r, 2.5)),
        float(np.percentile(r, 97.5)),
    )


# --------------------------------------------------------------------------- fit


def fit_figures(
    params: MetricTeacherParams, frames: list[Frame], seeds: tuple[int, ...], cache: StructureCache
) -> dict[str, float]:
    rows: dict[str, list[dict[str, float]]] = {"baseline": [], "mse": []}
    for f in frames:
        for s in seeds:
            m = metric_prediction(f, s, params, cache)
            rows["baseline"].append(fast_metrics(m, f))
            dep, _ = pseudo(
                m,
                f.relative[s],
                "mse",
                space=PRIMARY["space"],
                threshold=PRIMARY["threshold"],
                region=PRIMARY["region"],
                cap=params.cap_m,
                seed=s,
            )
            rows["mse"].append(fast_metrics(dep, f))
    out = {}
    for row, metric, _ in FIT_TARGETS:
        out[f"{row}.{metric}"] = float(np.mean([r[metric] for r in rows[row]]))
    return out


def fit_loss(figures: dict[str, float]) -> float:
    return float(
        sum(
            w * ((figures[f"{row}.{m}"] - PAPER[row][m]) / PAPER[row][m]) ** 2
            for row, m, w in FIT_TARGETS
        )
    )


def passes_fit_set(figures: dict[str, float]) -> dict[str, bool]:
    change = 100 * (figures["mse.abs_rel"] / figures["baseline.abs_rel"] - 1)
    return {
        "baseline_abs_rel": abs(figures["baseline.abs_rel"] - 0.171) <= 0.015,
        "baseline_d1": abs(figures["baseline.d1"] - 0.773) <= 0.03,
        "mse_change": MSE_CHANGE[0] <= change <= MSE_CHANGE[1],
    }


def fit_family(
    family: Family,
    frames: list[Frame],
    seeds: tuple[int, ...],
    max_evals: int,
    cache: StructureCache,
    log: Callable[[str], None],
) -> dict[str, Any]:
    t0 = time.time()
    x0 = np.array([p.encode(p.start) for p in family.free])
    history: list[tuple[float, np.ndarray]] = []

    def values(x: np.ndarray) -> dict[str, float]:
        return {p.name: p.decode(float(v)) for p, v in zip(family.free, x)}

    def objective(x: np.ndarray) -> float:
        loss = fit_loss(fit_figures(family.build(values(x)), frames, seeds, cache))
        history.append((loss, x.copy()))
        return loss

    simplex = np.vstack([x0] + [x0 + 0.8 * np.eye(len(x0))[k] for k in range(len(x0))])
    minimize(
        objective,
        x0,
        method="Nelder-Mead",
        options={"maxfev": max_evals, "initial_simplex": simplex, "xatol": 1e-2, "fatol": 1e-5},
    )
    best_loss, best_x = min(history, key=lambda h: h[0])
    vals = values(best_x)
    params = family.build(vals)
    figures = fit_figures(params, frames, seeds, cache)
    ok = passes_fit_set(figures)
    log(
        f"  {family.name}: loss {best_loss:.5f} after {len(history)} evaluations ({time.time() - t0:.0f} s); "
        f"baseline AbsRel {figures['baseline.abs_rel']:.3f} d1 {figures['baseline.d1']:.3f} "
        f"RMSE log {figures['baseline.rmse_log']:.3f} RMSE {figures['baseline.rmse']:.2f}; MSE AbsRel "
        f"{figures['mse.abs_rel']:.3f}; passes fit set: {all(ok.values())}"
    )
    return {
        "family": family.name,
        "description": family.description,
        "free": vals,
        "loss": best_loss,
        "evaluations": len(history),
        "figures": figures,
        "fit_set": ok,
        "passes_fit_set": all(ok.values()),
        "params": params.to_dict(),
        "seconds": round(time.time() - t0, 1),
    }


# --------------------------------------------------------------------------- held-out rows


def score_rows(
    params: MetricTeacherParams,
    frames: list[Frame],
    seeds: tuple[int, ...],
    cache: StructureCache,
    *,
    methods: tuple[str, ...],
    space: str,
    threshold: float,
    region: str,
) -> dict[str, Any]:
    """Per-frame metrics (mean over emulator seeds) of each method, with rsd.metrics.compute."""
    keys = ("abs_rel", "d1", "rmse", "rmse_log")
    per = {m: {k: np.zeros(len(frames)) for k in (*keys, "inlier_fraction")} for m in methods}
    for i, f in enumerate(frames):
        for s in seeds:
            metric = metric_prediction(f, s, params, cache)
            for m in methods:
                dep, inl = pseudo(
                    metric,
                    f.relative[s],
                    m,
                    space=space,
                    threshold=threshold,
                    region=region,
                    cap=params.cap_m,
                    seed=s,
                )
                r = fast_metrics(dep, f)
                if (
                    i % 10 == 0 and s == seeds[0]
                ):  # the fast path is rsd.metrics.compute, checked as it runs
                    ref = compute(dep, f.depth, crop="garg")
                    assert all(math.isclose(r[k], ref[k], rel_tol=1e-9) for k in keys), (
                        f.source,
                        m,
                        r,
                        ref,
                    )
                for k in keys:
                    per[m][k][i] += r[k] / len(seeds)
                per[m]["inlier_fraction"][i] += (math.nan if inl is None else inl) / len(seeds)
    return per


def verdict(per: dict[str, Any]) -> dict[str, Any]:
    a = {m: per[m]["abs_rel"] for m in per}
    means = {m: {k: float(np.mean(v)) for k, v in per[m].items()} for m in per}
    diffs = {f"{m}-baseline": paired_interval(a[m] - a["baseline"]) for m in HYBRIDS}
    diffs["masked_mse-mse"] = paired_interval(a["masked_mse"] - a["mse"])
    diffs["masked_ransac-ransac"] = paired_interval(a["masked_ransac"] - a["ransac"])
    diffs["ransac-mse"] = paired_interval(a["ransac"] - a["mse"])
    diffs["masked_ransac-masked_mse"] = paired_interval(a["masked_ransac"] - a["masked_mse"])
    mse_change = ratio_interval(a["mse"], a["baseline"])
    masked_change = ratio_interval(a["masked_ransac"], a["baseline"])
    checks = {
        "baseline_abs_rel": abs(means["baseline"]["abs_rel"] - 0.171) <= 0.015,
        "baseline_d1": abs(means["baseline"]["d1"] - 0.773) <= 0.03,
        "hybrids_beat_baseline": all(diffs[f"{m}-baseline"][2] < 0 for m in HYBRIDS),
        "masked_beats_unmasked": diffs["masked_mse-mse"][2] < 0
        and diffs["masked_ransac-ransac"][2] < 0,
        "ransac_close_to_mse": abs(diffs["ransac-mse"][0]) <= 0.005
        and abs(diffs["masked_ransac-masked_mse"][0]) <= 0.005,
        "mse_change": MSE_CHANGE[0] <= mse_change[0] <= MSE_CHANGE[1],
        "masked_change": MASKED_CHANGE[0] <= masked_change[0] <= MASKED_CHANGE[1],
    }
    return {
        "means": means,
        "paired": {k: {"mean": v[0], "lo": v[1], "hi": v[2]} for k, v in diffs.items()},
        "mse_change_pct": dict(zip(("mean", "lo", "hi"), mse_change)),
        "masked_change_pct": dict(zip(("mean", "lo", "hi"), masked_change)),
        "checks": checks,
        "passes": all(checks.values()),
        "n_frames": len(next(iter(a.values()))),
    }


def held_out_distance(v: dict[str, Any]) -> float:
    """How far a family's held-out rows are from the paper's (sum of squared relative AbsRel misses)."""
    return float(
        sum(
            ((v["means"][m]["abs_rel"] - PAPER[m]["abs_rel"]) / PAPER[m]["abs_rel"]) ** 2
            for m in PAPER
        )
    )


# --------------------------------------------------------------------------- printing


def _ci(d: dict[str, float], fmt: str = "{:+.4f}") -> str:
    return f"{fmt.format(d['mean'])} [{fmt.format(d['lo'])}, {fmt.format(d['hi'])}]"


def print_verdict(name: str, v: dict[str, Any]) -> None:
    print(
        f"\n### {name}: held-out verdict ({v['n_frames']} frames) — {'PASS' if v['passes'] else 'FAIL'}"
    )
    print("| row | AbsRel | d1 | RMSE | RMSE log | paper AbsRel |")
    print("|---|---|---|---|---|---|")
    for m in ("baseline", *HYBRIDS):
        r = v["means"][m]
        print(
            f"| {m} | {r['abs_rel']:.3f} | {r['d1']:.3f} | {r['rmse']:.2f} | {r['rmse_log']:.3f} | {PAPER[m]['abs_rel']:.3f} |"
        )
    p = v["paired"]
    print("| check | measured | pass |")
    print("|---|---|---|")
    c = v["checks"]
    print(
        f"| baseline AbsRel 0.171 ± 0.015 | {v['means']['baseline']['abs_rel']:.3f} | {c['baseline_abs_rel']} |"
    )
    print(f"| baseline d1 0.773 ± 0.03 | {v['means']['baseline']['d1']:.3f} | {c['baseline_d1']} |")
    print(
        "| hybrids − baseline < 0 | "
        + "; ".join(f"{m} {_ci(p[f'{m}-baseline'])}" for m in HYBRIDS)
        + f" | {c['hybrids_beat_baseline']} |"
    )
    print(
        f"| masked − unmasked < 0 | MSE {_ci(p['masked_mse-mse'])}; RANSAC {_ci(p['masked_ransac-ransac'])} | {c['masked_beats_unmasked']} |"
    )
    print(
        f"| abs(RANSAC − MSE) ≤ 0.005 | {_ci(p['ransac-mse'])}; masked {_ci(p['masked_ransac-masked_mse'])} | {c['ransac_close_to_mse']} |"
    )
    print(
        f"| MSE change in [{MSE_CHANGE[0]}, {MSE_CHANGE[1]}] % | {_ci(v['mse_change_pct'], '{:+.1f}')} | {c['mse_change']} |"
    )
    print(
        f"| masked change in [{MASKED_CHANGE[0]}, {MASKED_CHANGE[1]}] % | {_ci(v['masked_change_pct'], '{:+.1f}')} | {c['masked_change']} |"
    )


def run_sweep(
    name: str,
    params: MetricTeacherParams,
    held: list[Frame],
    seeds: tuple[int, ...],
    thresholds_by_space: dict[str, tuple[float, ...]],
    cache: StructureCache,
    log: Callable[[str], None],
    t_start: float,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Space x fit region x threshold for ransac and masked_ransac (MSE rows per space/region); prints the table."""
    sweep = []
    for space, thresholds in thresholds_by_space.items():
        for region in ("all", "uncapped"):
            base = score_rows(
                params,
                held,
                seeds,
                cache,
                methods=("baseline", "mse", "masked_mse"),
                space=space,
                threshold=0.1,
                region=region,
            )
            for thr in thresholds:
                per = score_rows(
                    params,
                    held,
                    seeds,
                    cache,
                    methods=("ransac", "masked_ransac"),
                    space=space,
                    threshold=thr,
                    region=region,
                )
                per.update(base)
                v = verdict(per)
                sweep.append(
                    {
                        "space": space,
                        "region": region,
                        "threshold": thr,
                        "abs_rel": {m: v["means"][m]["abs_rel"] for m in ("baseline", *HYBRIDS)},
                        "inlier_fraction": {
                            m: v["means"][m]["inlier_fraction"] for m in ("ransac", "masked_ransac")
                        },
                        "checks": v["checks"],
                        "passes": v["passes"],
                        "ransac-mse": v["paired"]["ransac-mse"]["mean"],
                        "masked_change_pct": v["masked_change_pct"]["mean"],
                    }
                )
        log(f"  {space} done [{time.time() - t_start:.0f} s]")
    unit = {"depth": "m", "disparity": "1/m"}
    print(
        f"\n## Threshold sweep ({name}, {len(held)} held-out frames, emulator seeds {list(seeds)})"
    )
    print(
        "| space | region | threshold | baseline | MSE | masked MSE | RANSAC | masked RANSAC | inliers R / mR | RANSAC−MSE | masked change % | verdict |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s in sweep:
        a, inl = s["abs_rel"], s["inlier_fraction"]
        print(
            f"| {s['space']} | {s['region']} | {s['threshold']:g} {unit[s['space']]} | {a['baseline']:.3f} | {a['mse']:.3f} | "
            f"{a['masked_mse']:.3f} | {a['ransac']:.3f} | {a['masked_ransac']:.3f} | {inl['ransac']:.2f} / {inl['masked_ransac']:.2f} | "
            f"{s['ransac-mse']:+.4f} | {s['masked_change_pct']:+.1f} | {'PASS' if s['passes'] else 'FAIL'} |"
        )
    reproduced = [s for s in sweep if s["passes"]]
    print(
        "\nCombinations that reproduce the paper's pattern: "
        + (
            ", ".join(f"{s['space']}/{s['region']}/{s['threshold']:g}" for s in reproduced)
            or "none"
        )
    )
    return sweep, reproduced


# --------------------------------------------------------------------------- main


def self_check(frame: Frame, params: MetricTeacherParams, cache: StructureCache) -> None:
    """The cached path equals emulate_metric's, and fast_metrics equals rsd.metrics.compute."""
    from rsd.teachers.metric import emulate_metric

    seed = next(iter(frame.draws))
    direct, _ = emulate_metric(
        frame.depth,
        params,
        np.random.default_rng(np.random.SeedSequence([seed, frame.index, METRIC_STREAM])),
    )
    cached = metric_prediction(frame, seed, params, cache)
    assert np.array_equal(direct, cached), "cached metric teacher differs from emulate_metric"
    ref, fast = compute(cached, frame.depth, crop="garg"), fast_metrics(cached, frame)
    for k, v in fast.items():
        assert math.isclose(v, ref[k], rel_tol=1e-9, abs_tol=1e-12), (k, v, ref[k])
    # fit_region="uncapped" is the fit on metric < cap (how the first measurements emulated it)
    rel = frame.relative[seed]
    a = calibrate(
        cached, rel, method="masked_ransac", space="disparity", threshold=0.1, fit_region="uncapped"
    )
    b = calibrate(
        cached,
        rel,
        method="masked_ransac",
        space="disparity",
        threshold=0.1,
        fit_region="all",
        valid=cached < np.float32(params.cap_m),
    )
    assert np.array_equal(a.depth, b.depth), (
        "fit_region='uncapped' differs from valid = metric < cap"
    )


def sweep_only(
    args: argparse.Namespace,
    width: int,
    height: int,
    frames_n: int,
    thresholds: dict[str, tuple[float, ...]],
    log: Callable[[str], None],
    t_start: float,
) -> int:
    """``--sweep-only FAMILY``: the sweep for another family's fitted parameters (from ``--results``)."""
    fitted = json.loads(args.results.read_text())["families"][args.sweep_only]["fit"]["params"]
    params = MetricTeacherParams(
        **{k: tuple(v) if isinstance(v, list) else v for k, v in fitted.items()}
    )
    held_dirs = render_default_drives(
        CACHE / "heldout",
        recipes=RECIPES,
        seeds=4,
        frames=frames_n,
        width=width,
        height=height,
        spp=args.spp,
        first_seed=100,
    )
    seeds = tuple(range(args.sweep_seeds))
    held = prepare(
        [f for d in held_dirs for f in rendered_frames([d])[:frames_n]],
        10_000,
        seeds,
        replace(_COMMON, field_sigma=1.0, artefact_rate=2.0),
    )
    cache = StructureCache()
    self_check(held[0], params, cache)
    sweep, reproduced = run_sweep(
        args.sweep_only, params, held, seeds, thresholds, cache, log, t_start
    )
    out = args.out or REPO / "bench" / "results" / f"validate_paper_sweep_{args.sweep_only}.json"
    out.write_text(
        json.dumps(
            {
                "command": "python bench/validate_paper.py " + " ".join(sys.argv[1:]),
                "family": args.sweep_only,
                "params": fitted,
                "emulator_seeds": list(seeds),
                "n_frames": len(held),
                "sweep": sweep,
                "reproducing_combinations": [
                    {k: s[k] for k in ("space", "region", "threshold")} for s in reproduced
                ],
                "seconds": round(time.time() - t_start, 1),
            },
            indent=1,
            default=float,
        )
    )
    log(f"wrote {out}")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--quick", action="store_true", help="small frame counts and few evaluations (~2 min)"
    )
    parser.add_argument("--families", nargs="+", default=list(FAMILIES), choices=list(FAMILIES))
    parser.add_argument("--evals", type=int, default=None, help="objective evaluations per family")
    parser.add_argument("--size", default="621x188")
    parser.add_argument("--spp", type=int, default=4)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument(
        "--sweep-only",
        metavar="FAMILY",
        choices=list(FAMILIES),
        default=None,
        help="only the threshold sweep, for FAMILY's fitted parameters read from --results",
    )
    parser.add_argument(
        "--results", type=Path, default=REPO / "bench" / "results" / "validate_paper.json"
    )
    parser.add_argument("--sweep-seeds", type=int, default=1, help="emulator seeds of the sweep")
    parser.add_argument(
        "--thresholds",
        nargs="+",
        default=None,
        metavar="SPACE=T1,T2",
        help="sweep thresholds per space, e.g. depth=0.1,1 disparity=0.001,0.1",
    )
    args = parser.parse_args()
    t_start = time.time()
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    width, height = (int(v) for v in args.size.split("x"))
    if args.quick:
        fit_seeds_n, fit_frames_n, held_seeds_n, held_frames_n = 1, 2, 2, 3
        fit_draws, held_draws, evals, fit_stride = (0,), (0,), args.evals or 12, 2
        sweep_thresholds = {"depth": (0.1, 1.0), "disparity": (1e-3, 0.1)}
        out = args.out or CACHE / "validate_paper_quick.json"  # a smoke check, not a result
    else:
        fit_seeds_n, fit_frames_n, held_seeds_n, held_frames_n = 2, 4, 4, 9
        fit_draws, held_draws, evals, fit_stride = (0, 1), (0, 1, 2), args.evals or 80, 2
        sweep_thresholds = {
            "depth": (0.01, 0.05, 0.1, 0.5, 1.0, 5.0),
            "disparity": (1e-4, 3e-4, 1e-3, 3e-3, 0.01, 0.1),
        }
        out = args.out or REPO / "bench" / "results" / "validate_paper.json"

    if args.thresholds:
        sweep_thresholds = {
            k: tuple(float(x) for x in v.split(","))
            for k, v in (t.split("=") for t in args.thresholds)
        }
    if args.sweep_only:
        return sweep_only(args, width, height, held_frames_n, sweep_thresholds, log, t_start)

    print("## Acceptance (stated before measuring)")
    for key, text in ACCEPTANCE:
        print(f"- {key}: {text}")
    print(
        f"Fit set: {', '.join(f'{r}.{m} = {PAPER[r][m]} (weight {w})' for r, m, w in FIT_TARGETS)} on the fitting scenes."
    )
    print(
        f"Calibration: space {PRIMARY['space']}, threshold {PRIMARY['threshold']} (space unit), fit region "
        f"{PRIMARY['region']}, 1000 iterations, 50-point samples."
    )

    fit_dirs = render_default_drives(
        CACHE / "fit",
        recipes=RECIPES,
        seeds=fit_seeds_n,
        frames=fit_frames_n,
        width=width,
        height=height,
        spp=args.spp,
        first_seed=0,
    )
    held_dirs = render_default_drives(
        CACHE / "heldout",
        recipes=RECIPES,
        seeds=held_seeds_n,
        frames=held_frames_n,
        width=width,
        height=height,
        spp=args.spp,
        first_seed=100,
    )
    fit_raw = [f for d in fit_dirs for f in rendered_frames([d])[:fit_frames_n]]
    held_raw = [f for d in held_dirs for f in rendered_frames([d])[:held_frames_n]]
    noise_params = replace(_COMMON, field_sigma=1.0, artefact_rate=2.0)  # draws for every family
    fit = prepare(fit_raw, 0, fit_draws, noise_params, stride=fit_stride)
    held = prepare(held_raw, 10_000, held_draws, noise_params)
    log(
        f"frames: fit {len(fit)} ({len(fit_dirs)} scenes, {len(fit_draws)} draws, every {fit_stride}th pixel), held-out {len(held)} "
        f"({len(held_dirs)} scenes, {len(held_draws)} emulator seeds) [{time.time() - t_start:.0f} s]"
    )
    cache = StructureCache()
    for name in ("legacy-mix", "shrinking-bias", "edge-far"):
        self_check(
            held[0], FAMILIES[name].build({p.name: p.start for p in FAMILIES[name].free}), cache
        )

    log("fitting (fit set only) ...")
    fits = {
        name: fit_family(FAMILIES[name], fit, fit_draws, evals, cache, log)
        for name in args.families
    }
    print("\n## Fit set (fitting scenes)")
    print(
        "| family | free parameters | baseline AbsRel | d1 | RMSE log | RMSE | MSE AbsRel | MSE change % | passes |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name, r in fits.items():
        fg = r["figures"]
        free = ", ".join(f"{k} {v:.3g}" for k, v in r["free"].items())
        print(
            f"| {name} | {free} | {fg['baseline.abs_rel']:.3f} | {fg['baseline.d1']:.3f} | {fg['baseline.rmse_log']:.3f} | "
            f"{fg['baseline.rmse']:.2f} | {fg['mse.abs_rel']:.3f} | {100 * (fg['mse.abs_rel'] / fg['baseline.abs_rel'] - 1):+.1f} | "
            f"{r['passes_fit_set']} |"
        )

    log("held-out rows ...")
    verdicts = {}
    for name, r in fits.items():
        t0 = time.time()
        params = MetricTeacherParams(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in r["params"].items()}
        )
        per = score_rows(
            params,
            held,
            held_draws,
            cache,
            methods=("baseline", *HYBRIDS),
            space=PRIMARY["space"],
            threshold=PRIMARY["threshold"],
            region=PRIMARY["region"],
        )
        verdicts[name] = verdict(per)
        log(f"  {name}: held-out scored in {time.time() - t0:.0f} s")
        print_verdict(name, verdicts[name])

    passing = [n for n in fits if fits[n]["passes_fit_set"]]
    print("\n## Identifiability (families passing the fit set, held-out rows)")
    print(
        "| family | masked MSE | RANSAC | masked RANSAC | MSE change % | masked change % | held-out verdict |"
    )
    print("|---|---|---|---|---|---|---|")
    for n in passing:
        v = verdicts[n]
        print(
            f"| {n} | {v['means']['masked_mse']['abs_rel']:.3f} | {v['means']['ransac']['abs_rel']:.3f} | "
            f"{v['means']['masked_ransac']['abs_rel']:.3f} | {_ci(v['mse_change_pct'], '{:+.1f}')} | "
            f"{_ci(v['masked_change_pct'], '{:+.1f}')} | {'PASS' if v['passes'] else 'FAIL'} |"
        )
    outcomes = {verdicts[n]["passes"] for n in passing}
    masked = [verdicts[n]["masked_change_pct"] for n in passing]
    overlap = bool(masked) and max(m["lo"] for m in masked) <= min(m["hi"] for m in masked)
    if not passing:
        finding = "no family passes the fit set"
    elif len(outcomes) > 1 or not overlap:
        finding = (
            "the families that match the fit set disagree on the held-out rows: the paper's result is not "
            "identified by its baseline (and MSE) row"
        )
    else:
        finding = "the families that match the fit set agree on the held-out rows (verdict and masked-change intervals overlap)"
    print(f"\nFinding: {finding}.")
    candidates = passing or list(fits)
    chosen = min(
        candidates, key=lambda n: (not verdicts[n]["passes"], held_out_distance(verdicts[n]))
    )
    print(
        f"Chosen family: {chosen} (passing the fit set{', and the held-out verdict' if verdicts[chosen]['passes'] else ''}; "
        f"closest to the paper's held-out rows)."
    )

    log("threshold sweep ...")
    params = MetricTeacherParams(
        **{k: tuple(v) if isinstance(v, list) else v for k, v in fits[chosen]["params"].items()}
    )
    sweep, reproduced = run_sweep(
        chosen, params, held, held_draws[:1], sweep_thresholds, cache, log, t_start
    )

    report = {
        "command": "python bench/validate_paper.py" + (" --quick" if args.quick else ""),
        "acceptance": dict(ACCEPTANCE),
        "paper": PAPER,
        "fit_targets": [list(t) for t in FIT_TARGETS],
        "calibration": {**PRIMARY, "iterations": 1000, "sample_size": 50},
        "fit_stride": fit_stride,
        "evaluations_per_family": evals,
        "frames": {
            "fit": [f.source for f in fit],
            "held_out": [f.source for f in held],
            "fit_draws": list(fit_draws),
            "held_out_emulator_seeds": list(held_draws),
            "fit_scenes": [d.name for d in fit_dirs],
            "held_out_scenes": [d.name for d in held_dirs],
        },
        "families": {
            n: {"description": FAMILIES[n].description, "fit": fits[n], "held_out": verdicts[n]}
            for n in fits
        },
        "passing_fit_set": passing,
        "finding": finding,
        "chosen": chosen,
        "chosen_params": fits[chosen]["params"],
        "sweep": sweep,
        "reproducing_combinations": [
            {k: s[k] for k in ("space", "region", "threshold")} for s in reproduced
        ],
        "seconds": round(time.time() - t_start, 1),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1, default=float))
    log(f"wrote {out} [{time.time() - t_start:.0f} s]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
