"""Torch kernels of the batched calibration: least squares, RANSAC, the applied map.

Only the numerical work lives here; :mod:`rsd.calib.torch.engine` validates (with
:class:`rsd.calib.CalibrationOptions`, as the numpy engine) and dispatches through the registries
:data:`TORCH_ESTIMATORS` and :data:`TORCH_SUPPORTS`, keyed by the names of
:data:`rsd.calib.ESTIMATORS` and :data:`rsd.calib.SUPPORTS`. The percentile bracketing and the
float bounds are the numpy engine's (:mod:`rsd.calib.support`). The support kernels are in
:mod:`rsd.calib.torch.supports` (re-exported here).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from rsd._registry import Registry
from rsd.calib._hypotheses import _Z
from rsd.calib.estimators import FitConfig
from rsd.calib.torch.supports import TORCH_SUPPORTS, TorchSupportFn, percentile_bounds

__all__ = [
    "TORCH_ESTIMATORS",
    "TORCH_SUPPORTS",
    "Fit",
    "TorchEstimatorFn",
    "TorchSupportFn",
    "apply_batch",
    "finite",
    "percentile_bounds",
]

_EPS64 = float(np.finfo(np.float64).eps)
_TINY64 = float(np.finfo(np.float64).tiny)
_CHUNK = 1 << 24  # elements of one residual block on CUDA (64 MB of float32)
_CPU_BLOCK = 1 << 20  # elements of one residual block on the CPU (4 MB: stays in cache)


# --------------------------------------------------------------------------- least squares


def _degenerate(sxx: torch.Tensor, n: torch.Tensor | int, mean: torch.Tensor) -> torch.Tensor:
    """``rsd.calib._linear.is_degenerate_spread``: spread below ``64·eps·|mean|`` per value is none."""
    floor = n * (64.0 * _EPS64 * mean.abs().clamp(min=_TINY64)) ** 2
    return sxx <= floor


def _rowdot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``(a * b).sum(-1)`` as a batched matrix product (one BLAS dot per row, no temporary)."""
    return torch.matmul(a.unsqueeze(-2), b.unsqueeze(-1))[..., 0, 0]


def finite(t: torch.Tensor) -> torch.Tensor:
    """``isfinite`` for float tensors as ``t - t == 0`` (false for NaN and ±inf; faster on the CPU)."""
    return (t - t) == 0


def _masked_lsq(
    x: torch.Tensor, y: torch.Tensor, mask: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Least squares per row of (..., N) float32 points where ``mask``; float64 centred sums.

    Returns ``(scale, shift, ok, n)``; ``ok`` is False where fewer than 2 points or no spread.
    """
    n = torch.count_nonzero(mask, dim=-1)
    xm = torch.where(mask, x, 0.0)
    ym = torch.where(mask, y, 0.0)
    denom = n.clamp(min=1).double()
    mx = xm.sum(-1, dtype=torch.float64) / denom
    my = ym.sum(-1, dtype=torch.float64) / denom
    xc = torch.where(mask, xm.double() - mx[..., None], 0.0)
    yc = ym.double() - my[..., None]
    sxx = _rowdot(xc, xc)
    sxy = _rowdot(xc, yc)
    ok = (n >= 2) & (sxx > 0) & ~_degenerate(sxx, n, mx)
    scale = torch.where(ok, sxy / torch.where(ok, sxx, 1.0), float("nan"))
    return scale, my - scale * mx, ok, n


def _sample_lsq(
    xs: torch.Tensor, ys: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Least squares of every sample row of (B, K, S) points (``lsq_fit_samples`` batched)."""
    xd = xs.double()
    yd = ys.double()
    mx = xd.mean(-1)
    my = yd.mean(-1)
    xd = xd - mx[..., None]
    yd = yd - my[..., None]
    sxx = _rowdot(xd, xd)
    sxy = _rowdot(xd, yd)
    ok = ~_degenerate(sxx, xs.shape[-1], mx)
    scale = torch.where(ok, sxy / torch.where(ok, sxx, 1.0), float("nan"))
    return scale, my - scale * mx, ok


# --------------------------------------------------------------------------- RANSAC


def _uniform_index(n: torch.Tensor, shape: tuple[int, ...], gen: torch.Generator) -> torch.Tensor:
    """Uniform integers in ``[0, n_b)`` for each frame ``b`` (``n`` of shape (B,)), shape (B, *shape)."""
    u = torch.rand((n.shape[0], *shape), generator=gen, device=n.device, dtype=torch.float64)
    view = n.view(-1, *([1] * len(shape)))
    return torch.minimum((u * view).long(), view - 1)


def _draw_samples(
    n: torch.Tensor, iterations: int, sample_size: int, gen: torch.Generator
) -> torch.Tensor:
    """(B, K, S) index samples of ``S`` distinct points of ``[0, n_b)`` per frame (``n_b >= S``).

    As :func:`rsd.calib._hypotheses.draw_samples`: large point sets draw with replacement and
    redraw the rows holding a duplicate; small ones (``n_b < 2·S²``, where duplicates are common)
    take the ``S`` smallest of ``n_b`` random keys.
    """
    idx = _uniform_index(n, (iterations, sample_size), gen)
    small = n < 2 * sample_size * sample_size
    for _ in range(64):
        srt = torch.sort(idx, dim=-1).values
        bad = (srt[..., 1:] == srt[..., :-1]).any(-1) & ~small[:, None]
        if not bool(bad.any()):
            break
        rows = bad.nonzero()
        u = torch.rand(
            (rows.shape[0], sample_size), generator=gen, device=n.device, dtype=torch.float64
        )
        nb = n[rows[:, 0]][:, None]
        idx[rows[:, 0], rows[:, 1]] = torch.minimum((u * nb).long(), nb - 1)
    for i in small.nonzero().flatten().tolist():
        ni = int(n[i])
        if ni == sample_size:
            idx[i] = torch.arange(ni, device=n.device).expand(iterations, ni)
            continue
        keys = torch.rand((iterations, ni), generator=gen, device=n.device)
        idx[i] = torch.topk(keys, sample_size, dim=1, largest=False).indices
    return idx


def _count_inliers(
    scale: torch.Tensor, shift: torch.Tensor, x: torch.Tensor, y: torch.Tensor, threshold: float
) -> torch.Tensor:
    """Inlier counts (B, C) of hypotheses (B, C) on points (B, M); float32 residuals, NaN = padding.

    On the CPU the residuals ``s·x + t - y`` are one batched matrix product ``[s, t, -1] @ [x; 1; y]``
    per cache-sized block (as the numpy engine); on CUDA they are computed elementwise, which
    stays exact float32 whatever the device's TF32 matmul setting.
    """
    b, c = scale.shape
    m = x.shape[1]
    dev = x.device
    counts = torch.zeros((b, c), dtype=torch.int64, device=dev)
    if dev.type == "cpu":
        coef = torch.stack([scale.float(), shift.float(), torch.full((b, c), -1.0)], dim=-1)
        step = max(256, _CPU_BLOCK // max(1, b * c))
        for c0 in range(0, m, step):
            xs, ys = x[:, c0 : c0 + step], y[:, c0 : c0 + step]
            r = torch.bmm(coef, torch.stack([xs, torch.ones_like(xs), ys], dim=1))
            r.abs_()
            counts += torch.count_nonzero(r <= threshold, dim=-1)
        return counts
    s = scale.float()[..., None]
    t = shift.float()[..., None]
    step = max(1, _CHUNK // max(1, b * c))
    for c0 in range(0, m, step):
        r = x[:, None, c0 : c0 + step] * s + t - y[:, None, c0 : c0 + step]
        counts += torch.count_nonzero(r.abs() <= threshold, dim=-1)
    return counts


def _select(
    scale: torch.Tensor,
    shift: torch.Tensor,
    ok: torch.Tensor,
    x: torch.Tensor,
    y: torch.Tensor,
    n: torch.Tensor,
    threshold: float,
    schedule: tuple[tuple[int, int], ...],
    gen: torch.Generator,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Preemptive selection for frames that run the same stages; returns (index, exact count).

    Hypotheses (B, K); points (B, N_max) padded with NaN; ``n`` (B,) support counts. The index is
    -1 where no hypothesis is valid.
    """
    b, k = scale.shape
    dev = x.device
    cand = torch.arange(k, device=dev).expand(b, k)
    valid = ok.clone()
    rows = torch.arange(b, device=dev)[:, None]
    n_min = int(n.min())
    for m, keep in schedule:
        if m >= n_min or cand.shape[1] <= keep:
            continue  # the caller groups frames so that m < n_b for every frame of the group
        sub = _uniform_index(n, (m,), gen)
        xs, ys = x.gather(1, sub), y.gather(1, sub)
        scores = _count_inliers(scale[rows, cand], shift[rows, cand], xs, ys, threshold).double()
        scores = torch.where(valid, scores, float("-inf"))
        top_scores, top = torch.topk(scores, keep, dim=1)
        lead = top_scores[:, :1]
        close = top_scores >= lead - _Z * torch.sqrt(torch.clamp(lead + top_scores, min=1.0))
        few = valid.sum(1, keepdim=True) <= keep  # numpy skips the stage: every valid one survives
        keep_mask = torch.isfinite(top_scores) & (close | few)
        new_cand = cand.gather(1, top)
        # sort ascending by hypothesis index (dropped ones last) so ties go to the lowest index
        order = torch.argsort(torch.where(keep_mask, new_cand, k + new_cand), dim=1)
        cand = new_cand.gather(1, order)
        valid = keep_mask.gather(1, order)
        width = int(valid.sum(1).max())
        cand, valid = cand[:, : max(width, 1)], valid[:, : max(width, 1)]
    exact = _count_inliers(scale[rows, cand], shift[rows, cand], x, y, threshold)
    exact = torch.where(valid, exact, -1)
    best = torch.argmax(exact, dim=1)  # first maximum: the lowest index among ties
    index = cand.gather(1, best[:, None])[:, 0]
    count = exact.gather(1, best[:, None])[:, 0]
    return torch.where(count >= 0, index, -1), count


@dataclass
class Fit:
    """A batch of fits: (B,) tensors and one failure reason per frame."""

    scale: torch.Tensor
    shift: torch.Tensor
    ok: torch.Tensor
    consensus: torch.Tensor
    reasons: list[str | None]


def _fit_lsq_batch(
    x: torch.Tensor, y: torch.Tensor, n: torch.Tensor, cfg: FitConfig, gen: torch.Generator
) -> Fit:
    mask = torch.arange(x.shape[1], device=x.device)[None, :] < n[:, None]
    scale, shift, ok, _ = _masked_lsq(x, y, mask)
    reasons: list[str | None] = []
    for ni, oki in zip(n.tolist(), ok.tolist()):
        if oki:
            reasons.append(None)
        elif ni < 2:
            reasons.append(f"need at least 2 points, got {ni}")
        else:
            reasons.append("x is constant: the scale is undetermined")
    return Fit(scale, shift, ok, torch.full_like(n, -1), reasons)


def _fit_ransac_batch(
    x: torch.Tensor,
    y: torch.Tensor,
    n: torch.Tensor,
    cfg: FitConfig,
    gen: torch.Generator,
) -> Fit:
    iterations, sample_size, threshold, schedule = (
        cfg.iterations,
        cfg.sample_size,
        cfg.threshold,
        cfg.schedule,
    )
    b = x.shape[0]
    dev = x.device
    scale = torch.full((b,), float("nan"), dtype=torch.float64, device=dev)
    shift = scale.clone()
    ok = torch.zeros(b, dtype=torch.bool, device=dev)
    consensus = torch.full((b,), -1, dtype=torch.int64, device=dev)
    reasons: list[str | None] = [None] * b
    n_list = n.tolist()
    enough = [i for i in range(b) if n_list[i] >= sample_size]
    for i in range(b):
        if n_list[i] < sample_size:
            reasons[i] = f"fewer points ({n_list[i]}) than sample_size ({sample_size})"
    # Frames run the same preemptive stages when the same stages fit their point counts.
    groups: dict[tuple[bool, ...], list[int]] = {}
    for i in enough:
        groups.setdefault(tuple(m < n_list[i] for m, _ in schedule), []).append(i)
    for key, members in groups.items():
        sel = torch.tensor(members, device=dev)
        width = int(n[sel].max())
        xg, yg, ng = x[sel, :width], y[sel, :width], n[sel]
        idx = _draw_samples(ng, iterations, sample_size, gen)
        flat = idx.view(len(members), -1)
        xs = xg.gather(1, flat).view_as(idx)
        ys = yg.gather(1, flat).view_as(idx)
        h_scale, h_shift, h_ok = _sample_lsq(xs, ys)
        stages = tuple(st for st, use in zip(schedule, key) if use)
        index, count = _select(h_scale, h_shift, h_ok, xg, yg, ng, threshold, stages, gen)
        found = index >= 0
        safe = index.clamp(min=0)[:, None]
        s0 = h_scale.gather(1, safe)[:, 0]
        t0 = h_shift.gather(1, safe)[:, 0]
        inl = (xg * s0.float()[:, None] + t0.float()[:, None] - yg).abs() <= threshold
        # Final least-squares refit on the consensus set (the paper's last step); a consensus set
        # with constant x cannot be refitted, and the hypothesis itself is kept.
        r_scale, r_shift, r_ok, _ = _masked_lsq(xg, yg, inl)
        use_refit = r_ok & found
        s1 = torch.where(use_refit, r_scale, s0)
        t1 = torch.where(use_refit, r_shift, t0)
        good = found & (count >= 2)
        scale[sel] = torch.where(good, s1, float("nan"))
        shift[sel] = torch.where(good, t1, float("nan"))
        ok[sel] = good
        consensus[sel] = torch.where(good, count, -1)
        for j, i in enumerate(members):
            if not bool(found[j]):
                reasons[i] = "every sample has constant x: the scale is undetermined"
            elif not bool(good[j]):
                reasons[i] = f"no hypothesis has 2 or more inliers at threshold {threshold:g}"
    return Fit(scale, shift, ok, consensus, reasons)


def apply_batch(
    rel: torch.Tensor, scale: torch.Tensor, shift: torch.Tensor, inverse: bool
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Calibrated depth ``s·rel + t`` (or its inverse), invalid values 0, as ``rsd.calib.pseudo._apply``.

    Returns ``(depth, n_nonpositive, n_overflow)`` per frame, counting pixels with a finite
    relative value only.
    """
    b = rel.shape[0]
    out = rel * scale
    out = out + shift
    finite_in = finite(rel)
    positive = out > 0
    n_nonpositive = torch.count_nonzero((finite_in & ~positive).reshape(b, -1), dim=1)
    if inverse:
        out = torch.reciprocal(out)
    good = positive & (out < float("inf"))
    n_overflow = torch.count_nonzero((finite_in & positive & ~good).reshape(b, -1), dim=1)
    return torch.where(good, out, 0.0), n_nonpositive, n_overflow


TorchEstimatorFn = Callable[
    [torch.Tensor, torch.Tensor, torch.Tensor, FitConfig, torch.Generator], Fit
]

#: Torch estimator kernels by the :data:`rsd.calib.ESTIMATORS` name they implement:
#: ``fn(x (B, N), y (B, N) NaN-padded, n (B,), config, generator) -> Fit``.
TORCH_ESTIMATORS: Registry[TorchEstimatorFn] = Registry("batched estimator")
TORCH_ESTIMATORS.register("lsq", _fit_lsq_batch, summary="closed-form least squares, float64 sums")
TORCH_ESTIMATORS.register(
    "ransac", _fit_ransac_batch, summary="RANSAC with preemptive scoring, lsq refit"
)
