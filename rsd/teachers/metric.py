"""Metric teacher emulator: right scale on average, smooth errors (a model fine-tuned on synthetic data).

The prediction is built in log depth ``L = ln d`` from the exact depth. Every component has a
physical meaning and can be switched off (0 / ``"none"`` / all-zero curve):

1. **Sky at the cap**: sky pixels (depth 0) start at ``sky_depth_m`` (default ``None`` = the cap
   ``max_depth_m``, 80 m: a metric model trained on VKITTI2-like data predicts its far limit for
   sky), so the blurs mix buildings and sky as real models do.
2. **Thin-structure loss**: ``thin_loss_px > 0`` applies a grey closing of ``L`` with a square of
   that width: near structures narrower than it (poles, sign posts, trunks) take the depth of
   what is behind them.
3. **Detail loss**: ``blur="edge-preserving"`` applies a self-guided filter to ``L`` (radius
   ``blur_radius_px``, regularisation ``blur_eps`` in (ln m)²); ``blur="gaussian"`` a Gaussian of
   std ``blur_radius_px``; ``"none"`` skips it.
4. **Edge blur / flying pixels**: ``edge_blur_px > 0`` applies a Gaussian of that std to ``L``
   (after the detail filter): smooth regions barely change, depth edges become ramps whose pixels
   lie between foreground and background ("flying pixels").
5. **Per-distance-band bias curve** (a headline parameter): ``L += b(L)`` with ``b`` the piecewise
   linear interpolation, in ``ln d``, of ``band_bias`` (ln units; +0.1 ≈ 10 % over-estimate) at the
   band centres ``band_depths_m`` (metres), constant beyond the first and last centre. A pixel the
   model places at a band centre is biased by exactly that band's value.
6. **Far-range compression**: ``L ← L − c·softplus(L − ln pivot)``, ``c = far_compression``,
   ``pivot = far_pivot_m``, softplus width 0.25 (ln units): depths beyond the pivot are pulled
   in (``d ≈ pivot^c · d^(1−c)`` far beyond it).
7. **Low-frequency multiplicative field**: ``L += field_sigma·F`` with ``F`` a unit-std smooth
   random field of correlation length ``field_scale_px``.
8. **Local artefacts**: ``Poisson(artefact_rate)`` Gaussian bumps per frame, radius
   ``artefact_radius_px`` (× U[0.5, 1.5]), log amplitude ``N(0, artefact_sigma)``.
9. **Per-image scale**: ``L += N(scale_bias, scale_sigma)`` per frame (ln units, so the scale
   factor is log-normal with median ``exp(scale_bias)``; 0.05 ≈ 5 %).
10. **Cap**: the output is ``exp(L)`` clipped to ``[min_depth_m, max_depth_m]`` (the cap, 80 m by
    default: no value above it) and sky pixels are set to the sky depth, which is the cap by
    default: sky saturates *at* the cap, so "metric ≥ cap" marks sky and the far range beyond
    the model's reach (what ``fit_region="uncapped"`` drops).

Pixel sizes are at 1242 px image width and scale with the width. Each component draws from its
own random stream (spawned from the frame's generator), so switching one component on or off
does not change the others' draws (common random numbers for fitting). Output: float32, every
pixel finite and in ``[min_depth_m, max_depth_m]``.

Long because: one emulator, and :class:`MetricTeacherParams` documents each component listed above
next to its presets; the components are steps of one prediction in log depth.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from rsd._registry import Registry
from rsd._validate import RsdInputError, check_array, check_choice, check_range, did_you_mean
from rsd.teachers._fields import guided_filter, smooth_field
from rsd.teachers.base import Kind, TeacherFrame, TeacherOutput, frame_seed_rng

__all__ = [
    "METRIC_PRESETS",
    "MetricDraws",
    "MetricTeacherEmulator",
    "MetricTeacherParams",
    "band_bias_curve",
    "draw_metric_noise",
    "emulate_metric",
    "finish_metric",
    "structure_log_depth",
]

_REFERENCE_WIDTH = 1242.0
_STREAM = 0x3E7

#: Default band centres of the bias curve, metres (doubling bands 2.8–5.7–11–23–45–80 m).
DEFAULT_BAND_DEPTHS_M: tuple[float, ...] = (4.0, 8.0, 16.0, 32.0, 64.0)


@dataclass(frozen=True)
class MetricTeacherParams:
    """Parameters of :func:`emulate_metric` (units in the names; ln = natural-log units).

    Attributes
    ----------
    blur : {"edge-preserving", "gaussian", "none"}
        Detail-loss filter.
    blur_radius_px : float
        Filter radius (guided filter) or std (Gaussian), px at 1242 px width.
    blur_eps : float
        Guided-filter regularisation, (ln m)²: local log-depth variance below it is flattened.
    edge_blur_px : float
        Std of the edge blur (flying pixels), px at 1242 px width; 0 = off.
    thin_loss_px : float
        Width of the grey closing that removes thin near structures, px at 1242 px; 0 = off.
    band_depths_m : tuple of float
        Band centres of the bias curve, metres, increasing.
    band_bias : tuple of float
        Bias at each band centre, ln units (same length as ``band_depths_m``); all 0 = off.
    scale_bias, scale_sigma : float
        Mean and std of the per-frame global log-scale error (ln units).
    far_pivot_m, far_compression : float
        Depth beyond which the range is compressed, metres; compression strength in [0, 1).
    field_sigma, field_scale_px : float
        Std (ln units) and correlation length (px at 1242 px) of the low-frequency field.
    artefact_rate, artefact_radius_px, artefact_sigma : float
        Mean artefacts per frame, their radius (px at 1242 px), log-amplitude std (ln units).
    sky_depth_m : float or None
        Depth predicted for sky, metres; ``None`` (default) = the cap ``max_depth_m``. Values
        above the cap are clipped to it.
    min_depth_m, max_depth_m : float
        Output clip, metres; ``max_depth_m`` is the model's cap (80 m, the KITTI evaluation
        limit and VKITTI2's far range; it was 120 m before the cap was made explicit).
    """

    blur: Literal["edge-preserving", "gaussian", "none"] = "edge-preserving"
    blur_radius_px: float = 6.0
    blur_eps: float = 0.01
    edge_blur_px: float = 0.0
    thin_loss_px: float = 0.0
    band_depths_m: tuple[float, ...] = DEFAULT_BAND_DEPTHS_M
    band_bias: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    scale_bias: float = 0.0
    scale_sigma: float = 0.1
    far_pivot_m: float = 20.0
    far_compression: float = 0.2
    field_sigma: float = 0.1
    field_scale_px: float = 120.0
    artefact_rate: float = 1.0
    artefact_radius_px: float = 25.0
    artefact_sigma: float = 0.2
    sky_depth_m: float | None = None
    min_depth_m: float = 0.5
    max_depth_m: float = 80.0

    def __post_init__(self) -> None:
        check_choice(self.blur, ("edge-preserving", "gaussian", "none"), name="blur")
        check_range(self.far_compression, name="far_compression", low=0.0, high=1.0, high_open=True)
        for name in (
            "blur_radius_px",
            "blur_eps",
            "scale_sigma",
            "field_sigma",
            "artefact_rate",
            "artefact_sigma",
            "field_scale_px",
            "artefact_radius_px",
            "edge_blur_px",
            "thin_loss_px",
        ):
            check_range(getattr(self, name), name=name, low=0.0)
        for name in ("far_pivot_m", "min_depth_m", "max_depth_m"):
            check_range(getattr(self, name), name=name, low=0.0, low_open=True)
        if self.sky_depth_m is not None:
            check_range(self.sky_depth_m, name="sky_depth_m", low=0.0, low_open=True)
        if self.min_depth_m >= self.max_depth_m:
            raise RsdInputError(
                f"min_depth_m, max_depth_m: expected min < max, got {self.min_depth_m!r} >= {self.max_depth_m!r}"
            )
        depths = tuple(float(v) for v in self.band_depths_m)
        bias = tuple(float(v) for v in self.band_bias)
        if (
            not depths
            or any(v <= 0 for v in depths)
            or any(b <= a for a, b in itertools.pairwise(depths))
        ):
            raise RsdInputError(
                f"band_depths_m: expected increasing positive depths (m), got {list(self.band_depths_m)!r}"
            )
        if len(bias) != len(depths):
            raise RsdInputError(
                f"band_bias: expected one bias per band centre ({len(depths)} for band_depths_m "
                f"{list(depths)}), got {len(bias)}"
            )
        if not all(np.isfinite(bias)):
            raise RsdInputError(f"band_bias: expected finite ln-unit biases, got {list(bias)!r}")
        object.__setattr__(self, "band_depths_m", depths)
        object.__setattr__(self, "band_bias", bias)

    @property
    def cap_m(self) -> float:
        """The model's cap (``max_depth_m``), metres."""
        return self.max_depth_m

    @property
    def sky_m(self) -> float:
        """The depth predicted for sky: ``sky_depth_m`` or the cap, at most the cap, metres."""
        return (
            self.max_depth_m
            if self.sky_depth_m is None
            else min(self.sky_depth_m, self.max_depth_m)
        )

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["band_depths_m"], out["band_bias"] = list(self.band_depths_m), list(self.band_bias)
        return out


#: Named parameter sets. ``kitti-vkitti2`` is identified by ``bench/validate_paper.py`` against the
#: paper's Table 2 (fit set: the baseline row T_met and the MSE row on fitting scenes; the other
#: rows held out); docs/validation.md records the fit, the held-out verdict and its limits.
METRIC_PRESETS: Registry[MetricTeacherParams] = Registry.of(
    "metric teacher preset",
    {
        "default": MetricTeacherParams(),
        # Family ``scale-field`` of bench/validate_paper.py, fitted on the fit set (baseline + MSE
        # rows, fitting scenes): a log-normal per-image scale (median +13 %, spread 5.3 %), a
        # low-frequency field and two strong local artefacts a frame; no band bias, no far
        # compression. Held out: passes 6 of the 7 acceptance checks (docs/validation.md).
        "kitti-vkitti2": MetricTeacherParams(
            blur="edge-preserving",
            blur_radius_px=8.0,
            blur_eps=0.01,
            band_bias=(0.0, 0.0, 0.0, 0.0, 0.0),
            scale_bias=0.1230,
            scale_sigma=0.0533,
            far_pivot_m=20.0,
            far_compression=0.0,
            field_sigma=0.1015,
            field_scale_px=150.0,
            artefact_rate=2.0,
            artefact_radius_px=30.0,
            artefact_sigma=1.2760,
        ),
    },
)


def _softplus(x: NDArray[np.float64], width: float) -> NDArray[np.float64]:
    return width * np.logaddexp(0.0, x / width)


def band_bias_curve(
    log_depth: NDArray[np.floating], params: MetricTeacherParams
) -> NDArray[np.float64]:
    """The bias curve ``b(L)`` of step 5 (ln units) at log depths ``log_depth`` (ln m)."""
    return np.interp(log_depth, np.log(params.band_depths_m), params.band_bias)


@dataclass(frozen=True)
class MetricDraws:
    """One frame's random draws of :func:`emulate_metric`, before their amplitudes are applied.

    Attributes
    ----------
    field : ndarray of shape (H, W), float64, or None
        Unit-std smooth field (``None`` when ``field_sigma == 0``).
    artefacts : ndarray of shape (H, W), float64, or None
        Sum of the artefact bumps with unit log amplitude std (``None`` when there are none).
    n_artefacts : int
    scale_z : float
        Standard-normal draw of the per-image log scale.
    """

    field: NDArray[np.float64] | None
    artefacts: NDArray[np.float64] | None
    n_artefacts: int
    scale_z: float


def structure_log_depth(
    depth: NDArray[np.floating], params: MetricTeacherParams
) -> NDArray[np.float64]:
    """Steps 1–4 (sky at the sky depth, thin-structure loss, detail loss, edge blur): ``L``, ln m.

    Deterministic; with :func:`draw_metric_noise` and :func:`finish_metric` it is
    :func:`emulate_metric` split into parts that can be cached separately.
    """
    d = check_array(depth, name="depth", ndim=2, dtype_kind="fiu").astype(np.float64)
    px = d.shape[1] / _REFERENCE_WIDTH
    sky = ~(d > 0)
    logd = np.log(np.where(sky, params.sky_m, np.maximum(d, 1e-6)))
    if params.thin_loss_px > 0:
        size = max(2, round(params.thin_loss_px * px))
        logd = ndimage.grey_closing(logd, size=(size, size), mode="nearest")
    if params.blur == "edge-preserving" and params.blur_radius_px > 0:
        logd = guided_filter(logd, max(1, round(params.blur_radius_px * px)), params.blur_eps)
    elif params.blur == "gaussian" and params.blur_radius_px > 0:
        logd = ndimage.gaussian_filter(logd, params.blur_radius_px * px, mode="reflect")
    if params.edge_blur_px > 0:
        logd = ndimage.gaussian_filter(logd, params.edge_blur_px * px, mode="reflect")
    return logd


def draw_metric_noise(
    shape: tuple[int, int], params: MetricTeacherParams, rng: np.random.Generator
) -> MetricDraws:
    """The random parts of :func:`emulate_metric` (one spawned stream per component)."""
    h, w = shape
    px = w / _REFERENCE_WIDTH
    field_rng, artefact_rng, scale_rng = rng.spawn(3)
    field = (
        smooth_field((h, w), params.field_scale_px * px, field_rng)
        if params.field_sigma > 0
        else None
    )
    n_art = int(artefact_rng.poisson(params.artefact_rate)) if params.artefact_rate > 0 else 0
    artefacts = None
    if n_art:
        rr, cc = np.ogrid[0:h, 0:w]
        artefacts = np.zeros((h, w))
        for _ in range(n_art):
            r0, c0 = artefact_rng.uniform(0, h), artefact_rng.uniform(0, w)
            rad = params.artefact_radius_px * px * artefact_rng.uniform(0.5, 1.5)
            amp = artefact_rng.standard_normal()
            artefacts += amp * np.exp(-0.5 * ((rr - r0) ** 2 + (cc - c0) ** 2) / rad**2)
    return MetricDraws(field, artefacts, n_art, float(scale_rng.standard_normal()))


def finish_metric(
    log_depth: NDArray[np.float64],
    sky: NDArray[np.bool_],
    draws: MetricDraws,
    params: MetricTeacherParams,
) -> tuple[NDArray[np.float32], dict[str, Any]]:
    """Steps 5–10 on :func:`structure_log_depth`'s ``L``: band bias, compression, field,
    artefacts, per-image scale, cap (sky = the sky depth). Returns what :func:`emulate_metric` does."""
    logd = log_depth
    if any(params.band_bias):
        logd = logd + band_bias_curve(logd, params)
    if params.far_compression > 0:
        logd = logd - params.far_compression * _softplus(logd - np.log(params.far_pivot_m), 0.25)
    if draws.field is not None and params.field_sigma > 0:
        logd = logd + params.field_sigma * draws.field
    if draws.artefacts is not None and params.artefact_sigma > 0:
        logd = logd + params.artefact_sigma * draws.artefacts
    log_scale = float(params.scale_bias + params.scale_sigma * draws.scale_z)
    logd = logd + log_scale
    pred = np.exp(logd).astype(np.float32)
    np.clip(pred, params.min_depth_m, params.max_depth_m, out=pred)
    pred[sky] = np.float32(params.sky_m)
    return pred, {
        "log_scale": log_scale,
        "scale": float(np.exp(log_scale)),
        "artefacts": draws.n_artefacts,
    }


def emulate_metric(
    depth: NDArray[np.floating], params: MetricTeacherParams, rng: np.random.Generator
) -> tuple[NDArray[np.float32], dict[str, Any]]:
    """The metric teacher's prediction for exact ``depth`` (see the module docstring).

    Parameters
    ----------
    depth : ndarray of shape (H, W), float, metres, 0 = sky
    params : MetricTeacherParams
    rng : numpy.random.Generator
        Split into one stream per random component (field, artefacts, per-image scale).

    Returns
    -------
    prediction : ndarray of shape (H, W), float32, metres, in ``[min_depth_m, max_depth_m]``;
        sky pixels equal the sky depth (the cap by default)
    draws : dict
        This frame's random draws (global log scale, artefact count), JSON-ready.
    """
    d = check_array(depth, name="depth", ndim=2, dtype_kind="fiu")
    logd = structure_log_depth(d, params)
    return finish_metric(logd, ~(d > 0), draw_metric_noise(d.shape, params, rng), params)


class MetricTeacherEmulator:
    """Teacher ``metric-emulator``: :func:`emulate_metric` with a preset and overrides.

    Parameters
    ----------
    preset : str
        A name in :data:`METRIC_PRESETS` (``"default"``, ``"kitti-vkitti2"``).
    **overrides
        Fields of :class:`MetricTeacherParams` replacing the preset's.
    """

    name = "metric-emulator"
    #: Frame inputs the teacher reads.
    needs: tuple[str, ...] = ("depth",)
    #: The settings its keyword overrides are fields of (suites check their keys and types).
    params_type = MetricTeacherParams
    kind: Kind = "metric"

    def __init__(self, preset: str = "default", **overrides: Any) -> None:
        check_choice(preset, METRIC_PRESETS, name="metric teacher preset")
        known = sorted(f.name for f in fields(MetricTeacherParams))
        unknown = sorted(set(overrides) - set(known))
        if unknown:
            raise RsdInputError(
                f"metric-emulator: unknown parameter(s) {unknown}{did_you_mean(unknown[0], known)}; known: {', '.join(known)}"
            )
        self.preset = preset
        self.settings = replace(METRIC_PRESETS[preset], **overrides)

    def params(self) -> dict[str, Any]:
        return {"teacher": self.name, "preset": self.preset, **self.settings.to_dict()}

    def predict(self, frame: TeacherFrame, *, seed: int = 0) -> TeacherOutput:
        if frame.depth is None:
            raise RsdInputError(
                f"metric-emulator: frame {frame.name!r} has no exact depth to emulate from"
            )
        pred, draws = emulate_metric(
            frame.depth, self.settings, frame_seed_rng(seed, frame.index, _STREAM)
        )
        return TeacherOutput(
            pred, "metric", "depth", info={"seed": seed, "frame": frame.name, **draws}
        )

    def predict_batch(
        self, frames: Sequence[TeacherFrame], *, seed: int = 0
    ) -> list[TeacherOutput]:
        return [self.predict(f, seed=seed) for f in frames]
