"""The depth value policy, applied on read and on write.

NaN/inf (``nonfinite``) and negative depths (``negative``) are counted; ``"zero"`` (default) sets
them to 0 (invalid) with a :class:`DepthValueWarning` naming the file and the count, ``"raise"``
raises :class:`~rsd._validate.RsdInputError`. ``negative`` also accepts ``"keep"``, for
affine-invariant *relative* maps where negative values are legal.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import RsdInputError, check_array, check_choice, where
from rsd.io.paths import PathLike

NONFINITE_POLICIES = ("zero", "raise")
NEGATIVE_POLICIES = ("zero", "raise", "keep")
PNG_OVERFLOW_POLICIES = ("raise", "clip")


class DepthValueWarning(UserWarning):
    """Depth values were changed by policy (NaN/inf or negative set to 0, PNG overflow clipped)."""


def sanitize_depth(
    depth: ArrayLike,
    *,
    nonfinite: str = "zero",
    negative: str = "zero",
    source: PathLike | None = None,
) -> NDArray[np.float32]:
    """Apply the NaN/inf and negative-value policy; return a float32 (H, W) copy-free when clean.

    Parameters
    ----------
    depth : ndarray of shape (H, W), float, metres
    nonfinite : {"zero", "raise"}, default "zero"
        NaN and ±inf: set to 0 with a :class:`DepthValueWarning`, or raise.
    negative : {"zero", "raise", "keep"}, default "zero"
        Negative values: set to 0 with a warning, raise, or keep (relative maps only).
    source : path, optional
        File the values belong to, for messages.

    Returns
    -------
    ndarray of shape (H, W), float32, finite
    """
    check_choice(nonfinite, NONFINITE_POLICIES, name="nonfinite")
    check_choice(negative, NEGATIVE_POLICIES, name="negative")
    src = None if source is None else Path(source)
    arr = check_array(depth, name="depth", ndim=2, dtype_kind="fiu", source=src)
    with np.errstate(over="ignore"):  # float64 beyond float32's range becomes inf, handled below
        out = arr.astype(np.float32, copy=False)
    prefix = where(src)
    bad = ~np.isfinite(out)
    n_bad = int(np.count_nonzero(bad))
    if n_bad:
        if nonfinite == "raise":
            raise RsdInputError(
                f"{prefix}depth: expected finite values, got {n_bad} NaN/inf pixels"
            )
        out = out.copy() if out is arr else out
        out[bad] = 0.0
        warnings.warn(
            f"{prefix}{n_bad} NaN/inf depth pixels set to 0 (invalid)",
            DepthValueWarning,
            stacklevel=3,
        )
    if negative != "keep":
        neg = out < 0
        n_neg = int(np.count_nonzero(neg))
        if n_neg:
            if negative == "raise":
                raise RsdInputError(
                    f"{prefix}depth: expected values >= 0, got {n_neg} negative pixels"
                )
            out = out.copy() if out is arr else out
            out[neg] = 0.0
            warnings.warn(
                f"{prefix}{n_neg} negative depth pixels set to 0 (invalid)",
                DepthValueWarning,
                stacklevel=3,
            )
    return out
