"""Batched calibration in torch: many frames at once, on the CPU or a CUDA device.

:func:`calibrate_batch` runs the paper's calibration methods on a batch of frames with the same
definitions as the numpy engine (:func:`rsd.calib.calibrate`):

=================  =========  ============  =====================================================
method             estimator  support       what is fitted
=================  =========  ============  =====================================================
``mse``            lsq        all           closed-form least squares on every valid pixel
``masked_mse``     lsq        percentile    least squares on pixels ``<= p10`` or ``>= p90``
``ransac``         ransac     all           RANSAC: ``iterations`` hypotheses, each the lsq fit
                                            of ``sample_size`` points drawn without replacement;
                                            inlier ⇔ ``|y - (s·x + t)| <= threshold``; largest
                                            consensus wins; final lsq refit on its inliers
``masked_ransac``  ransac     percentile    the same on the percentile support
=================  =========  ============  =====================================================

in ``depth`` space (``d ≈ s·rel + t``) or ``disparity`` space (``1/d ≈ s·rel + t``), with the
paper's settings by default (1000 hypotheses, 50-point samples, threshold 0.1 in the space's
unit: 0.1 m in depth space, 0.1 1/m in disparity space).

How a batch is laid out
-----------------------
Frames share their size ``(H, W)`` but not their number of support pixels ``n_b``. The support
pixels of every frame are packed, in row-major pixel order, into the first ``n_b`` columns of a
``(B, N_max)`` tensor; the padding holds NaN, so a padded point is never an inlier (every
comparison with NaN is false) and least-squares sums mask it out explicitly. Hypothesis samples
index ``[0, n_b)`` of their own frame. Frames that need a different sequence of preemptive
stages (below) are processed as separate sub-batches, so a small frame never widens the tensors
of a large one.

Scoring (as the numpy engine): preemptive (Nistér, ICCV 2003) with
:data:`rsd.calib._hypotheses.DEFAULT_SCHEDULE` — all hypotheses are scored on a random
subsample, the best few survive to a larger one, and the last survivors are scored exactly on
every support point (float32 residuals); ties go to the lowest hypothesis index.
``schedule=()`` scores every hypothesis exactly.

Agreement with the numpy engine
-------------------------------
* Support masks are identical (the same order statistics and ``numpy.percentile``'s linear
  interpolation, compared against the bounds exactly).
* ``lsq``: sums are float64 on float32 data here and float32-centred in numpy; ``(s, t)`` agree
  to ~1e-6 relative.
* ``ransac``: the random streams differ (torch generators, not numpy's), so single hypotheses
  differ. Where the outliers are well separated from the inliers both paths find the same inlier
  set and, after the refit, the same ``(s, t)`` to rounding; on hard data (many biased regions,
  every 50-point sample contaminated) the consensus agrees statistically — within 0.5 % of the
  numpy result in ``tests/calib/test_batched.py``.

Randomness: ``seed`` seeds a ``torch.Generator`` on the device; the same inputs, seed and device
give the same result (tested on the CPU). The frames of a batch share that one stream, so a
frame's RANSAC draw depends on the batch it is in (its position, the other frames' support
counts); results are statistically, not bitwise, independent of the batching.

Layout: :mod:`~rsd.calib.torch.engine` (validation through :class:`rsd.calib.CalibrationOptions`,
packing, dispatch), :mod:`~rsd.calib.torch.kernels` (the torch kernels, in the registries
``TORCH_ESTIMATORS`` and ``TORCH_SUPPORTS``), :mod:`~rsd.calib.torch.result`
(:class:`BatchedCalibration`). Importing this package imports torch; ``import rsd.calib`` does not.
"""

from rsd.calib.torch.engine import BATCHED_METHODS, calibrate_batch
from rsd.calib.torch.kernels import TORCH_ESTIMATORS, TORCH_SUPPORTS
from rsd.calib.torch.result import BatchedCalibration, default_device, to_numpy

__all__ = [
    "BATCHED_METHODS",
    "TORCH_ESTIMATORS",
    "TORCH_SUPPORTS",
    "BatchedCalibration",
    "calibrate_batch",
    "default_device",
    "to_numpy",
]
