"""What the batched calibration returns: :class:`BatchedCalibration` (tensors on the device)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch
from numpy.typing import NDArray

from rsd.calib._scale_shift import ScaleShift
from rsd.calib.estimators import ESTIMATORS
from rsd.calib.methods import METHODS

__all__ = ["BatchedCalibration", "default_device", "to_numpy"]


def default_device() -> torch.device:
    """``cuda`` when a CUDA device is available, else ``cpu``."""
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


@dataclass(frozen=True, eq=False)
class BatchedCalibration:
    """What :func:`calibrate_batch` computed for a batch of ``B`` frames (tensors on ``device``).

    Attributes
    ----------
    depth : Tensor of shape (B, H, W), float32, metres, 0 = invalid
        Pseudo-labels; the metric teacher's map (NaN/inf and values <= 0 set to 0) where the fit
        failed.
    scale, shift : Tensor of shape (B,), float64
        The fit ``target ≈ scale·relative + shift`` in the space's units; NaN where it failed.
    ok : Tensor of shape (B,), bool
        True where the fit succeeded.
    reasons : tuple of (str or None)
        Why each failed fit failed (``None`` where it succeeded).
    method, space : str
    threshold : float
        Inlier threshold, in the space's unit.
    n_valid, n_support : Tensor of shape (B,), int64
        Pixels valid in both inputs (and ``valid``); support pixels.
    n_nonfinite : Tensor of shape (B,), int64
        Pixels with NaN/inf in either input.
    n_nonpositive, n_overflow : Tensor of shape (B,), int64
        Output pixels set to 0: calibrated value <= 0; disparity inverse overflowing float32.
    consensus : Tensor of shape (B,), int64
        ``ransac``: exact inlier count of the chosen hypothesis (before the refit); -1 for
        ``lsq`` and failed fits.
    n_inliers : Tensor of shape (B,), int64
        Support pixels with ``|target - (s·rel + t)| <= threshold`` under the returned fit, for
        both estimators; 0 where the fit failed.
    support, inliers : Tensor of shape (B, H, W), bool
        The support pixels, and those of them that are inliers of the returned fit.
    timings : dict of str to float
        Seconds: ``prepare`` (validity, support, packing), ``fit``, ``apply``, ``total``.
    """

    depth: torch.Tensor
    scale: torch.Tensor
    shift: torch.Tensor
    ok: torch.Tensor
    reasons: tuple[str | None, ...]
    method: str
    space: str
    threshold: float
    n_valid: torch.Tensor
    n_support: torch.Tensor
    n_nonfinite: torch.Tensor
    n_nonpositive: torch.Tensor
    n_overflow: torch.Tensor
    consensus: torch.Tensor
    n_inliers: torch.Tensor
    support: torch.Tensor
    inliers: torch.Tensor
    timings: dict[str, float] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.scale.shape[0])

    @property
    def device(self) -> torch.device:
        return self.depth.device

    @property
    def fallback(self) -> torch.Tensor:
        """(B,) bool: frames whose fit failed (their depth is the metric teacher's map)."""
        return ~self.ok

    @property
    def inlier_fraction(self) -> torch.Tensor:
        """(B,) float64: ``n_inliers / n_support``; NaN where the fit failed or had no support."""
        frac = self.n_inliers.double() / self.n_support.clamp(min=1).double()
        return torch.where(self.ok, frac, torch.full_like(frac, float("nan")))

    def scale_shift(self, index: int) -> ScaleShift:
        """Frame ``index``'s fit as a :class:`~rsd.calib.ScaleShift` (numpy; inliers in support order).

        The inlier mask is over the frame's support pixels in row-major order, as
        ``fit_scale_shift(relative[support], target[support])`` reports it; ``None`` for ``lsq``.
        """
        estimator = METHODS[self.method].estimator or ""
        n = int(self.n_support[index])
        if not bool(self.ok[index]):
            return ScaleShift.failure(
                self.reasons[index] or "failed", estimator=estimator, n_points=n
            )
        inliers = None
        consensus = None
        if estimator and ESTIMATORS[estimator].consensus:
            sup = self.support[index]
            inliers = self.inliers[index][sup].cpu().numpy()
            consensus = int(self.consensus[index])
        return ScaleShift(
            float(self.scale[index]),
            float(self.shift[index]),
            inliers,
            estimator=estimator,
            n_points=n,
            consensus=consensus,
        )

    def summary(self, index: int) -> dict[str, Any]:
        """JSON-ready scalars of frame ``index`` (the keys of ``CalibrationResult.summary``)."""
        ok = bool(self.ok[index])
        consensus = int(self.consensus[index])
        return {
            "method": self.method,
            "space": self.space,
            "scale": float(self.scale[index]) if ok else None,
            "shift": float(self.shift[index]) if ok else None,
            "threshold": self.threshold,
            "n_pixels": int(self.depth[index].numel()),
            "n_valid": int(self.n_valid[index]),
            "n_support": int(self.n_support[index]),
            "n_nonfinite": int(self.n_nonfinite[index]),
            "n_nonpositive": int(self.n_nonpositive[index]),
            "n_overflow": int(self.n_overflow[index]),
            "fallback": not ok,
            "reason": self.reasons[index],
            "inlier_fraction": float(self.inlier_fraction[index]) if ok else None,
            "consensus": consensus if consensus >= 0 else None,
        }


def to_numpy(result: BatchedCalibration) -> dict[str, NDArray[Any]]:
    """The tensors of ``result`` as numpy arrays on the host (``depth``, ``scale``, ``shift``, ...)."""
    names = (
        "depth", "scale", "shift", "ok", "n_valid", "n_support", "n_nonfinite", "n_nonpositive",
        "n_overflow", "consensus", "n_inliers", "support", "inliers",
    )  # fmt: skip
    return {name: getattr(result, name).cpu().numpy() for name in names}
