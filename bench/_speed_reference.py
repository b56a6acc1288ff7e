"""A fixed workload that says how fast this machine is today, beside the benchmarks' figures.

The 2-vCPU VM these benchmarks run on has changed speed between days: the same scikit-learn fit
took 1,173 ms on 2026-12-13 and about 5.5 s on 2026-12-16/17. Speed targets were written against
the figures of 2026-12-13, so ``bench/perf_bench.py`` times this workload before and after its
runs and reports the ratio to that day's time. The workload is not rsd's code (no change to rsd
moves it): scikit-learn's ``RANSACRegressor`` configured as ``bench/perf_calib.py`` configures it
(1000 trials of 50 points, threshold 0.1, no early stop) on the p10/p90 support of
:func:`rsd.testing.make_calibration_frame` at 1242×375 (93,150 points).

One reference is an approximation: a machine slowed by memory bandwidth slows numpy's passes
more than Mitsuba's ray tracing. The targets are judged on the measured times; the ratio only
says how far today's machine is from the one the targets were written on.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

#: The workload's median time on 2026-12-13 15:13 UTC (bench/perf_calib.py at 3c346f3,
#: bench/results/perf_calib.json of bd2aea0: masked_ransac's scikit-learn median).
AT_FILING_MS = 1172.9
AT_FILING = "2026-12-13 15:13 UTC (bench/perf_calib.py at 3c346f3)"

ITERATIONS = 1000
SAMPLE_SIZE = 50
THRESHOLD = 0.1


def sklearn_ransac(seed: int = 0) -> Any:
    """scikit-learn's RANSACRegressor configured as rsd's RANSAC: every trial run, no early stop."""
    from sklearn.linear_model import LinearRegression, RANSACRegressor

    return RANSACRegressor(
        estimator=LinearRegression(),
        min_samples=SAMPLE_SIZE,
        residual_threshold=THRESHOLD,
        max_trials=ITERATIONS,
        stop_n_inliers=np.inf,
        stop_score=np.inf,
        stop_probability=1.0,
        random_state=seed,
    )


def measure(repeats: int = 3) -> dict[str, Any]:
    """The workload's median wall time over ``repeats`` fits (ms) and its ratio to 2026-12-13."""
    from rsd.calib import select_support
    from rsd.testing import make_calibration_frame

    frame = make_calibration_frame(seed=0)
    support = select_support(frame.metric)
    x, y = frame.relative[support].reshape(-1, 1), frame.metric[support]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sklearn_ransac().fit(x, y)
        times.append((time.perf_counter() - t0) * 1e3)
    median = float(np.median(times))
    return {
        "workload": "scikit-learn RANSACRegressor, 1000 trials, 93,150 points (bench/_speed_reference.py)",
        "median_ms": median,
        "times_ms": times,
        "at_filing_ms": AT_FILING_MS,
        "at_filing": AT_FILING,
        "slower_than_at_filing": median / AT_FILING_MS,
    }
