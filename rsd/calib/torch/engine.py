"""The batched calibration's entry point: :func:`calibrate_batch` (validation, packing, dispatch).

Options are :class:`rsd.calib.CalibrationOptions` (the numpy engine's validation and defaults);
fit regions are the numpy engine's registry entries (they work elementwise on tensors); support
strategies and estimators dispatch through :data:`~rsd.calib.torch.kernels.TORCH_SUPPORTS` and
:data:`~rsd.calib.torch.kernels.TORCH_ESTIMATORS`.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from rsd._validate import RsdInputError, check_array
from rsd.calib._warnings import CalibrationFallbackWarning, NonFiniteInputWarning
from rsd.calib.methods import METHODS
from rsd.calib.options import CalibrationOptions
from rsd.calib.regions import FIT_REGIONS
from rsd.calib.spaces import SPACES
from rsd.calib.torch.kernels import TORCH_ESTIMATORS, TORCH_SUPPORTS, apply_batch, finite
from rsd.calib.torch.result import BatchedCalibration, default_device

__all__ = ["BATCHED_METHODS", "calibrate_batch"]

#: Methods of :data:`rsd.calib.METHODS` the batched path runs: those whose estimator and support
#: have a torch kernel.
BATCHED_METHODS = tuple(
    name
    for name, m in METHODS.items()
    if m.estimator in TORCH_ESTIMATORS and m.support in TORCH_SUPPORTS
)


def _as_batch(value: Any, *, name: str, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """A (B, H, W) tensor on ``device`` from a tensor, an array or a sequence of (H, W) maps."""
    if isinstance(value, torch.Tensor):
        t = value
        if (t.dtype == torch.bool) != (dtype == torch.bool) or t.is_complex():
            want = "bool" if dtype == torch.bool else "real"
            raise RsdInputError(f"{name}: expected a {want} tensor, got {t.dtype}")
    else:
        if (
            isinstance(value, Sequence)
            and not isinstance(value, (str, bytes))
            and len(value)
            and not np.isscalar(value[0])
        ):
            arr = (
                np.stack([np.asarray(v) for v in value])
                if len({np.shape(v) for v in value}) == 1
                else None
            )
            if arr is None:
                shapes = sorted({np.shape(v) for v in value})
                raise RsdInputError(f"{name}: expected frames of one size, got shapes {shapes}")
        else:
            arr = np.asarray(value)
        arr = check_array(arr, name=name, dtype_kind="b" if dtype == torch.bool else "fiu")
        t = torch.from_numpy(np.ascontiguousarray(arr))
    if t.ndim == 2:
        t = t[None]
    if t.ndim != 3:
        raise RsdInputError(f"{name}: expected shape (B, H, W) or (H, W), got {tuple(t.shape)}")
    return t.to(device=device, dtype=dtype)


def calibrate_batch(
    metric_depth: Any,
    relative: Any,
    options: CalibrationOptions | None = None,
    *,
    valid: Any | None = None,
    region: Any | None = None,
    device: str | torch.device | None = None,
    warn: bool = True,
    **overrides: Any,
) -> BatchedCalibration:
    """Calibrate a batch of relative depth maps to metric scale (torch, CPU or CUDA).

    Parameters
    ----------
    metric_depth : array_like or Tensor of shape (B, H, W) or (H, W), float, metres, 0 = invalid
        The metric teacher's depth per frame (a sequence of (H, W) maps of one size works too).
    relative : array_like or Tensor of the same shape, float, unitless
        The relative teacher's output (affine in depth or in inverse depth, see ``space``).
    options : CalibrationOptions, optional
        The options of :func:`rsd.calib.calibrate`, validated and defaulted in one place
        (:mod:`rsd.calib.options`). ``method`` must be one of :data:`BATCHED_METHODS`
        (``mse``, ``masked_mse``, ``ransac``, ``masked_ransac``) and ``seed`` an int (it seeds
        the device's ``torch.Generator``).
    valid : array_like or Tensor of shape (B, H, W), bool, optional
        Extra mask of pixels allowed in the fit.
    region : array_like or Tensor of shape (B, H, W), bool, optional
        The ``eval`` fit region's mask.
    device : str or torch.device, optional
        Default :func:`default_device` (``cuda`` when available).
    warn : bool, default True
        Emit one :class:`NonFiniteInputWarning` / :class:`CalibrationFallbackWarning` for the
        batch when frames have NaN/inf pixels or failed fits.
    **overrides
        Any option by name on top of ``options`` (``method="mse"``, ``threshold=0.05``,
        ``schedule=()``, ...), as :func:`rsd.calib.calibrate`.

    Returns
    -------
    BatchedCalibration

    Raises
    ------
    RsdInputError
        Shapes, dtypes, an unknown or unsupported method or space, options out of range.
    """
    t_start = time.perf_counter()
    opts = CalibrationOptions.resolve(options, overrides)
    method, space, fit_region = opts.method, opts.space, opts.fit_region
    meth = METHODS[method]
    if method not in BATCHED_METHODS:
        raise RsdInputError(
            f"method {method!r} has no batched implementation; batched methods: {', '.join(BATCHED_METHODS)}"
        )
    assert meth.estimator is not None and meth.support is not None
    fit_space = SPACES[space]
    thr = opts.inlier_threshold
    cfg = opts.fit_config
    seed = opts.seed
    if isinstance(seed, np.random.Generator):
        raise RsdInputError(
            "seed: expected an int (it seeds a torch.Generator), got a numpy.random.Generator"
        )
    seed = 0 if seed is None else int(seed)
    dev = torch.device(device) if device is not None else default_device()
    metric = _as_batch(metric_depth, name="metric_depth", dtype=torch.float32, device=dev)
    rel = _as_batch(relative, name="relative", dtype=torch.float32, device=dev)
    if rel.shape != metric.shape:
        raise RsdInputError(
            f"relative: expected shape {tuple(metric.shape)} (as metric_depth), got {tuple(rel.shape)}"
        )
    b, h, w = metric.shape

    finite_px = finite(metric) & finite(rel)
    n_nonfinite = torch.count_nonzero((~finite_px).reshape(b, -1), dim=1)
    valid_mask = (metric > 0) & finite_px
    if valid is not None:
        user = _as_batch(valid, name="valid", dtype=torch.bool, device=dev)
        if user.shape != metric.shape:
            raise RsdInputError(
                f"valid: expected shape {tuple(metric.shape)}, got {tuple(user.shape)}"
            )
        valid_mask &= user
    any_valid = valid_mask.reshape(b, -1).any(dim=1)
    region_mask = None
    if region is not None and fit_region == "eval":
        region_mask = _as_batch(region, name="region", dtype=torch.bool, device=dev)
        if region_mask.shape != metric.shape:
            raise RsdInputError(
                f"region: expected shape {tuple(metric.shape)}, got {tuple(region_mask.shape)}"
            )
    # The numpy engine's fit-region rules: elementwise, so they apply to (B, H, W) tensors as well.
    select_region: Any = FIT_REGIONS[fit_region].select
    valid_mask = select_region(metric, valid_mask, float(opts.metric_cap), region_mask)
    n_valid = torch.count_nonzero(valid_mask.reshape(b, -1), dim=1)

    support = TORCH_SUPPORTS[meth.support](metric, valid_mask, float(opts.low), float(opts.high))
    n_support = torch.count_nonzero(support.reshape(b, -1), dim=1)

    # Pack each frame's support points (row-major) into the first n_b columns; NaN padding.
    # (Per-frame masked selects: far faster than one advanced-indexing scatter on the CPU.)
    counts = n_support.tolist()
    width = max([1, *counts])
    x = torch.full((b, width), float("nan"), device=dev)
    y = torch.full((b, width), float("nan"), device=dev)
    target = metric if not fit_space.inverse else torch.reciprocal(metric)
    for i, n_i in enumerate(counts):
        if n_i:
            x[i, :n_i] = torch.masked_select(rel[i], support[i])
            y[i, :n_i] = torch.masked_select(target[i], support[i])
    t1 = time.perf_counter()

    gen = torch.Generator(device=dev)
    gen.manual_seed(seed)
    fit = TORCH_ESTIMATORS[meth.estimator](x, y, n_support, cfg, gen)
    for i in range(b):
        if int(n_support[i]) == 0:
            if int(n_valid[i]):
                fit.reasons[i] = "no support pixels"
            elif not bool(any_valid[i]):
                fit.reasons[i] = "no valid pixels"
            else:
                fit.reasons[i] = f"no valid pixels in fit region {fit_region!r}"
    t2 = time.perf_counter()

    # Inliers of the returned fit, in image space and counted over the support.
    s32 = torch.where(fit.ok, fit.scale, 0.0).float().view(b, 1)
    t32 = torch.where(fit.ok, fit.shift, 0.0).float().view(b, 1)
    inl_packed = ((x * s32 + t32 - y).abs() <= thr) & fit.ok[:, None]
    inliers = torch.zeros((b, h, w), dtype=torch.bool, device=dev)
    for i, n_i in enumerate(counts):
        if n_i:
            inliers[i].masked_scatter_(support[i], inl_packed[i, :n_i])
    n_inliers = torch.count_nonzero(inl_packed, dim=1)

    depth, n_nonpositive, n_overflow = apply_batch(
        rel, s32.view(b, 1, 1), t32.view(b, 1, 1), fit_space.inverse
    )
    teacher = torch.where((metric > 0) & finite_px, metric, 0.0)
    okb = fit.ok.view(b, 1, 1)
    if opts.clip_to_cap:
        depth = torch.clamp_max(depth, float(np.float32(opts.metric_cap)))
    if opts.restrict_to_valid:
        depth = torch.where(valid_mask, depth, 0.0)
    depth = torch.where(okb, depth, teacher)
    n_nonpositive = torch.where(fit.ok, n_nonpositive, 0)
    n_overflow = torch.where(fit.ok, n_overflow, 0)
    if dev.type == "cuda":
        torch.cuda.synchronize(dev)
    t3 = time.perf_counter()

    if warn:
        bad = int((n_nonfinite > 0).sum())
        if bad:
            warnings.warn(
                f"{bad} of {b} frames have NaN/inf pixels in metric_depth or relative "
                f"({int(n_nonfinite.sum())} pixels); they are treated as invalid",
                NonFiniteInputWarning,
                stacklevel=2,
            )
        failed = [i for i in range(b) if not bool(fit.ok[i])]
        if failed:
            shown = "; ".join(f"frame {i}: {fit.reasons[i]}" for i in failed[:5])
            more = f" (and {len(failed) - 5} more)" if len(failed) > 5 else ""
            warnings.warn(
                f"{method}: {len(failed)} of {b} fits failed ({shown}{more}); "
                "those frames return the metric teacher's map",
                CalibrationFallbackWarning,
                stacklevel=2,
            )
    return BatchedCalibration(
        depth=depth,
        scale=fit.scale,
        shift=fit.shift,
        ok=fit.ok,
        reasons=tuple(None if o else r for o, r in zip(fit.ok.tolist(), fit.reasons)),
        method=method,
        space=space,
        threshold=thr,
        n_valid=n_valid,
        n_support=n_support,
        n_nonfinite=n_nonfinite,
        n_nonpositive=n_nonpositive,
        n_overflow=n_overflow,
        consensus=fit.consensus,
        n_inliers=torch.where(fit.ok, n_inliers, 0),
        support=support,
        inliers=inliers,
        timings={"prepare": t1 - t_start, "fit": t2 - t1, "apply": t3 - t2, "total": t3 - t_start},
    )
