"""Relative teacher emulator: sharp structure, an unknown affine map, controlled outliers.

From the exact depth ``d`` (0 = sky), per frame:

1. **Target** ``g``: inverse depth ``1/d`` (``space="disparity"``, the default, as Depth Anything
   and MiDaS; sky → 0) or depth ``d`` (``space="depth"``; sky → ``sky_depth_m``).
2. **Non-affine warp** (optional, mild): ``g ← m·(g/m)^(1+γ)`` with ``γ ~ U(−warp_gamma,
   warp_gamma)`` per frame and ``m`` the median of ``g`` over valid pixels; then ``g ← g·exp(
   field_sigma·F)`` with ``F`` a unit-std smooth field (correlation ``field_scale_px`` at 1242 px);
   then, on valid pixels, an additive smooth offset ``g ← max(g + offset_sigma·m·F₂, 0.2·g)``
   (``F₂`` another such field). The offset is what makes far range (small disparity) go wrong
   first, as real relative models do after alignment.
3. **Noise**: ``g ← g·exp(noise_sigma·N(0, 1))`` per pixel (fine detail is otherwise kept).
4. **Outliers**: exactly ``round(outlier_rate·n_valid)`` pixels of the population (valid pixels,
   ``d > 0``, plus sky pixels when the ``semantic`` model lists ``sky``) chosen by
   :func:`rsd.teachers.outliers.select_outliers`, replaced by gross errors: ``g·f`` with
   ``|ln f| ~ U(ln outlier_min_factor, ln outlier_max_factor)`` and a random sign; sky pixels (no
   finite target) and the ``edges`` model (flying pixels) instead take a value between the
   nearest and farthest target in their 5×5 window (or a random valid target on sky).
5. **Affine map**: ``relative = a·g + b`` with ``a`` log-uniform in ``scale_range`` and ``b``
   uniform in ``shift_range`` (defaults per space). The returned :class:`AffineMap` is the
   calibration ``g ≈ (1/a)·relative − b/a``, i.e. ``scale = 1/a``, ``shift = −b/a``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from rsd._registry import Registry
from rsd._validate import RsdInputError, check_array, check_choice, check_range, did_you_mean
from rsd.classes import SemanticClass
from rsd.teachers.base import AffineMap, Kind, TeacherFrame, TeacherOutput, frame_seed_rng
from rsd.teachers.outliers import DEFAULT_SEMANTIC_CLASSES, OUTLIER_MODELS, select_outliers
from rsd.teachers.relative_target import CLEAN_TARGETS, CleanTarget, clean_key, clean_target

__all__ = [
    "RELATIVE_PRESETS",
    "RelativeTeacherEmulator",
    "RelativeTeacherParams",
    "emulate_relative",
]

_STREAM = 0x5E1

#: Default ranges of the drawn map ``relative = a·g + b`` per space.
_DEFAULT_RANGES = {
    "disparity": ((5.0, 50.0), (0.0, 1.0)),  # g in 1/m: relative ~ 0.1 … 50
    "depth": ((0.01, 0.1), (0.0, 1.0)),  # g in m
}


@dataclass(frozen=True)
class RelativeTeacherParams:
    """Parameters of :func:`emulate_relative` (ln = natural-log units).

    Attributes
    ----------
    space : {"disparity", "depth"}
        What the output is affine in.
    scale_range : (float, float), optional
        Range of ``a`` (log-uniform); ``None`` = the space's default ((5, 50) / (0.01, 0.1)).
    shift_range : (float, float), optional
        Range of ``b`` (uniform); ``None`` = (0, 1).
    noise_sigma : float
        Per-pixel multiplicative noise std (ln units).
    warp_gamma : float
        Bound of the per-frame power warp exponent γ (0 = exactly affine).
    field_sigma, field_scale_px : float
        Low-frequency multiplicative field: std (ln units), correlation length (px at 1242 px).
    offset_sigma : float
        Low-frequency additive offset, std as a fraction of the frame's median target.
    outlier_rate : float
        Fraction of the population replaced by gross errors, in [0, 0.9].
    outlier_model : {"uniform", "patches", "semantic", "edges"}
    patch_radius_px : float
        Mean disc radius of the ``patches`` model, px (at the image's own resolution).
    outlier_classes : tuple of str
        Classes of the ``semantic`` model (names of :class:`rsd.classes.SemanticClass`).
    edge_threshold : float
        Depth jump marking a discontinuity for the ``edges`` model (ln units).
    outlier_min_factor, outlier_max_factor : float
        Bounds of the gross error factor ``f`` (``|ln f|`` uniform between their logs).
    sky_depth_m : float
        Target depth of sky in ``depth`` space, metres.
    """

    space: Literal["disparity", "depth"] = "disparity"
    scale_range: tuple[float, float] | None = None
    shift_range: tuple[float, float] | None = None
    noise_sigma: float = 0.02
    warp_gamma: float = 0.0
    field_sigma: float = 0.0
    field_scale_px: float = 150.0
    offset_sigma: float = 0.0
    outlier_rate: float = 0.0
    outlier_model: str = "uniform"
    patch_radius_px: float = 8.0
    outlier_classes: tuple[str, ...] = DEFAULT_SEMANTIC_CLASSES
    edge_threshold: float = 0.1
    outlier_min_factor: float = 1.5
    outlier_max_factor: float = 4.0
    sky_depth_m: float = 200.0

    def __post_init__(self) -> None:
        check_choice(self.space, ("disparity", "depth"), name="space")
        check_choice(self.outlier_model, OUTLIER_MODELS, name="outlier_model")
        check_range(self.outlier_rate, name="outlier_rate", low=0.0, high=0.9)
        for name in (
            "noise_sigma",
            "warp_gamma",
            "field_sigma",
            "field_scale_px",
            "offset_sigma",
            "edge_threshold",
        ):
            check_range(getattr(self, name), name=name, low=0.0)
        check_range(self.outlier_min_factor, name="outlier_min_factor", low=1.0, low_open=True)
        check_range(self.outlier_max_factor, name="outlier_max_factor", low=self.outlier_min_factor)
        for name in ("scale_range", "shift_range"):
            rng = getattr(self, name)
            if rng is not None and (len(rng) != 2 or rng[0] > rng[1]):
                raise RsdInputError(f"{name}: expected (low, high) with low <= high, got {rng!r}")
        if self.scale_range is not None and self.scale_range[0] <= 0:
            raise RsdInputError(f"scale_range: expected positive bounds, got {self.scale_range!r}")
        object.__setattr__(self, "outlier_classes", tuple(self.outlier_classes))

    def ranges(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``(scale_range, shift_range)`` with the space's defaults filled in."""
        sr, tr = _DEFAULT_RANGES[self.space]
        return tuple(self.scale_range or sr), tuple(self.shift_range or tr)  # type: ignore[return-value]

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["scale_range"], out["shift_range"] = (list(r) for r in self.ranges())
        out["outlier_classes"] = list(self.outlier_classes)
        return out


#: ``depth-anything-v2-large``: fitted by ``bench/fit_relative_teacher.py`` so that, aligned by
#: least squares in disparity space, its quality resembles Depth Anything V2 Large's zero-shot KITTI
#: figures (AbsRel 0.074, d1 0.946, from its paper); docs/noise.md records the fit.
RELATIVE_PRESETS: Registry[RelativeTeacherParams] = Registry.of(
    "relative teacher preset",
    {
        "default": RelativeTeacherParams(),
        "exact": RelativeTeacherParams(noise_sigma=0.0),
        "depth-anything-v2-large": RelativeTeacherParams(
            space="disparity",
            noise_sigma=0.0024,
            warp_gamma=0.1,
            field_sigma=0.03,
            field_scale_px=150.0,
            offset_sigma=0.0879,
        ),
    },
)


def emulate_relative(
    depth: NDArray[np.floating],
    params: RelativeTeacherParams,
    rng: np.random.Generator,
    *,
    semantics: NDArray[np.integer] | None = None,
) -> TeacherOutput:
    """The relative teacher's prediction for exact ``depth`` (see the module docstring).

    Parameters
    ----------
    depth : ndarray of shape (H, W), float, metres, 0 = sky
    params : RelativeTeacherParams
    rng : numpy.random.Generator
    semantics : ndarray of shape (H, W), uint8, optional
        Class ids; required by the ``semantic`` outlier model.

    Returns
    -------
    TeacherOutput
        ``kind="relative"``, the prediction (float32), the true :class:`AffineMap`, the outlier
        mask and population, and ``info`` with the draws.
    """
    d = check_array(depth, name="depth", ndim=2, dtype_kind="fiu").astype(np.float64)
    h, w = d.shape
    valid = d > 0
    key = clean_key(d, params, rng)
    # Three independent streams, so that an outlier sweep over one frame changes only the
    # outliers: the frame's affine map and warp, its noise fields, and the outliers.
    frame_rng, noise_rng, outlier_rng = rng.spawn(3)

    def steps_1_to_3() -> CleanTarget:
        return clean_target(d, valid, params, frame_rng, noise_rng)

    # Steps 1-3, unless this process did them for another outlier setting of the frame.
    clean = steps_1_to_3() if key is None else CLEAN_TARGETS.get(key, steps_1_to_3)
    g, a, b, gamma = clean.g, clean.a, clean.b, clean.gamma

    population = valid.copy()
    sem_classes = [c.lower() for c in params.outlier_classes]
    if params.outlier_model == "semantic" and "sky" in sem_classes:
        if semantics is None:
            raise RsdInputError(
                "outlier model 'semantic': needs a semantics map (class ids per pixel)"
            )
        population |= np.asarray(semantics) == int(SemanticClass.SKY)
    outliers, outlier_info = select_outliers(
        params.outlier_model,
        params.outlier_rate,
        population,
        outlier_rng,
        semantics=semantics,
        classes=params.outlier_classes,
        depth=d,
        edge_threshold=params.edge_threshold,
        patch_radius=params.patch_radius_px,
    )
    if outliers.any():
        idx = np.flatnonzero(outliers)
        n = len(idx)
        lo_f, hi_f = np.log(params.outlier_min_factor), np.log(params.outlier_max_factor)
        factor = np.exp(outlier_rng.choice([-1.0, 1.0], n) * outlier_rng.uniform(lo_f, hi_f, n))
        flat = g.ravel().copy()
        new = flat[idx] * factor
        lo, hi = clean.extremes(valid)
        lo_i, hi_i = lo.ravel()[idx], hi.ravel()[idx]
        flying_ok = (
            np.isfinite(lo_i) & np.isfinite(hi_i) & (hi_i > lo_i * params.outlier_min_factor)
        )
        if params.outlier_model == "edges":
            mix = outlier_rng.uniform(0.2, 0.8, n)
            new = np.where(flying_ok, lo_i + mix * (hi_i - lo_i), new)
        on_sky = ~valid.ravel()[idx]
        if on_sky.any():
            valid_targets = g[valid]
            new[on_sky] = (
                outlier_rng.choice(valid_targets, int(on_sky.sum())) if len(valid_targets) else 1.0
            )
        flat[idx] = new
        g = flat.reshape(h, w)

    rel = (a * g + b).astype(np.float32)
    affine = AffineMap(scale=1.0 / a, shift=-b / a, space=params.space)
    info = {
        "affine": affine.to_dict(),
        "forward": {"a": a, "b": b},
        "warp_gamma": gamma,
        "outliers": {
            "model": params.outlier_model,
            "rate": params.outlier_rate,
            "n_valid": int(population.sum()),
            "count": int(outliers.sum()),
            **outlier_info,
        },
    }
    return TeacherOutput(
        rel,
        "relative",
        params.space,
        affine=affine,
        outliers=outliers,
        population=population,
        info=info,
    )


class RelativeTeacherEmulator:
    """Teacher ``relative-emulator``: :func:`emulate_relative` with a preset and overrides.

    Parameters
    ----------
    preset : str
        A name in :data:`RELATIVE_PRESETS` (``"default"``, ``"exact"``, ``"depth-anything-v2-large"``).
    **overrides
        Fields of :class:`RelativeTeacherParams` (e.g. ``outlier_rate=0.3, outlier_model="patches"``).
    """

    name = "relative-emulator"
    #: Frame inputs the teacher reads.
    needs: tuple[str, ...] = ("depth", "semantics")
    #: The settings its keyword overrides are fields of (suites check their keys and types).
    params_type = RelativeTeacherParams
    kind: Kind = "relative"

    def __init__(self, preset: str = "default", **overrides: Any) -> None:
        check_choice(preset, RELATIVE_PRESETS, name="relative teacher preset")
        known = sorted(f.name for f in fields(RelativeTeacherParams))
        unknown = sorted(set(overrides) - set(known))
        if unknown:
            raise RsdInputError(
                f"relative-emulator: unknown parameter(s) {unknown}{did_you_mean(unknown[0], known)}; known: {', '.join(known)}"
            )
        self.preset = preset
        self.settings = replace(RELATIVE_PRESETS[preset], **overrides)

    def params(self) -> dict[str, Any]:
        return {"teacher": self.name, "preset": self.preset, **self.settings.to_dict()}

    def predict(self, frame: TeacherFrame, *, seed: int = 0) -> TeacherOutput:
        if frame.depth is None:
            raise RsdInputError(
                f"relative-emulator: frame {frame.name!r} has no exact depth to emulate from"
            )
        out = emulate_relative(
            frame.depth,
            self.settings,
            frame_seed_rng(seed, frame.index, _STREAM),
            semantics=frame.semantics,
        )
        out.info.update({"seed": seed, "frame": frame.name})
        return out

    def predict_batch(
        self, frames: Sequence[TeacherFrame], *, seed: int = 0
    ) -> list[TeacherOutput]:
        return [self.predict(f, seed=seed) for f in frames]
