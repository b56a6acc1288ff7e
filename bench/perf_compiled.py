"""What compiled kernels would buy the pseudo-label task, measured on prototypes (a script, not a test).

rsd's two hottest pieces of a pseudo-label task are sequences of numpy passes near the memory's
speed: one iteration of Huber's IRLS (:mod:`rsd.calib._huber`: residuals, the MAD scale, the
weights, the weighted least squares; about a quarter of a ``standard`` task) and the scoring of
one label against one ground truth (:func:`rsd.metrics.pixel_errors` and
:meth:`~rsd.metrics.PixelErrors.metrics`, the ``all`` region; about 40 % of it with the other
regions). This script times each beside a prototype that fuses its passes into compiled loops
(numba, ``fastmath`` off): the Huber iteration as three loops around numpy's own partitions for
the two medians, the scoring as one loop over the valid pixels. The prototypes are **not** part
of rsd (numba is not one of its dependencies); they answer how far compiling would take the
suites (docs/bench.md, Suites). They sum in another order, so each also prints its largest
relative difference from rsd's answer.

Blocks of ``--calls`` calls of each version alternate ``--pairs`` times after a warm-up (and the
compilation); the result per case is the mean ratio numpy / compiled with a 95 % t-interval
over the pairs.

Usage::

    pip install numba            # into the venv; not an rsd dependency
    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/perf_compiled.py [--pairs 7] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

#: Huber's k (rsd's default ``huber_k``) and the points of the two fits timed: the sweep's frame
#: (621×188, its valid pixels) and standard's (1242×375).
HUBER_K = 1.345
HUBER_POINTS = (100_000, 400_000)


def _kernels() -> dict[str, Callable[..., Any]]:
    """The compiled prototypes (imported and compiled here, so the script loads without numba)."""
    try:
        import numba
    except ImportError:
        sys.exit(
            "bench/perf_compiled.py needs numba (pip install numba); rsd itself does not use it"
        )

    @numba.njit(cache=False)
    def residuals(x, y, s, t, r, a):  # type: ignore[no-untyped-def]
        for i in range(x.shape[0]):
            ri = y[i] - (s * x[i] + t)
            r[i] = ri
            a[i] = ri

    @numba.njit(cache=False)
    def deviations(r, c, a):  # type: ignore[no-untyped-def]
        for i in range(r.shape[0]):
            a[i] = abs(r[i] - c)

    @numba.njit(cache=False)
    def weighted_fit(x, y, r, delta, w):  # type: ignore[no-untyped-def]
        sw = swx = swy = 0.0
        for i in range(x.shape[0]):
            ar = abs(r[i])
            wi = 1.0 if ar == 0.0 else min(1.0, delta / ar)
            w[i] = wi
            sw += wi
            swx += wi * x[i]
            swy += wi * y[i]
        mx, my = swx / sw, swy / sw
        sxx = sxy = 0.0
        for i in range(x.shape[0]):
            dx = x[i] - mx
            sxx += w[i] * dx * dx
            sxy += w[i] * dx * (y[i] - my)
        scale = sxy / sxx
        return scale, my - scale * mx

    @numba.njit(cache=False)
    def score(pred, index, g, lo, hi):  # type: ignore[no-untyped-def]
        n = index.shape[0]
        ar = sr = sq = lg = lg2 = lga = 0.0
        h1 = h2 = h3 = 0
        for i in range(n):
            p = min(max(float(pred[index[i]]), lo), hi)
            gi = g[i]
            ratio = max(p / gi, gi / p)
            d = gi - p
            ar += abs(d) / gi
            sr += d * d / gi
            sq += d * d
            e = math.log(p / gi)
            lg += e
            lg2 += e * e
            lga += abs(e)
            h1 += ratio < 1.25
            h2 += ratio < 1.25**2
            h3 += ratio < 1.25**3
        return h1 / n, h2 / n, h3 / n, ar / n, sr / n, sq / n, lg / n, lg2 / n, lga / n

    return {"residuals": residuals, "deviations": deviations, "weighted_fit": weighted_fit,
            "score": score}  # fmt: skip


def _huber_case(n: int, k: dict[str, Callable[..., Any]]) -> tuple[Callable[[], Any], ...]:
    """One IRLS iteration at ``n`` points, rsd's and the prototype's, on an affine cloud with
    20 % gross outliers at a start near the answer (as the iteration spends most of its steps)."""
    from rsd.calib._fits import _median_in_place
    from rsd.calib._huber import _HuberBuffers
    from rsd.calib._linear import weighted_lsq_fit

    rng = np.random.default_rng(n)
    x = rng.uniform(0.01, 1.0, n)
    y = 2.0 * x + 0.1 + rng.standard_normal(n) * 0.01
    out = rng.random(n) < 0.2
    y[out] += rng.standard_normal(int(out.sum()))
    buf = _HuberBuffers(n)
    r, a, w = np.empty(n), np.empty(n), np.empty(n)
    s, t = 2.0, 0.1

    def rsd_iteration() -> tuple[float, float] | None:
        res = buf.residuals(x, y, s, t)
        delta = HUBER_K * 1.4826 * buf.mad(res)
        return weighted_lsq_fit(x, y, buf.weights(res, delta), work=(buf.a, buf.b, buf.c))

    def compiled_iteration() -> tuple[float, float]:
        k["residuals"](x, y, s, t, r, a)
        center = _median_in_place(a)
        k["deviations"](r, center, a)
        delta = HUBER_K * 1.4826 * _median_in_place(a)
        return k["weighted_fit"](x, y, r, delta, w)  # type: ignore[no-any-return]

    return rsd_iteration, compiled_iteration


def _score_case(k: dict[str, Callable[..., Any]]) -> tuple[Callable[[], Any], ...]:
    """One prediction scored on the ``all`` pixels of a dense 1242×375 ground truth (55 % valid),
    rsd's (:func:`rsd.metrics.pixel_errors` on :func:`rsd.metrics.valid_pixels`, as the bench
    scores) and the prototype's on the same pixels."""
    from rsd.metrics import pixel_errors, valid_pixels
    from rsd.metrics.errors import METRIC_KEYS, _from_means

    rng = np.random.default_rng(0)
    pred = rng.uniform(1.0, 80.0, (375, 1242)).astype(np.float32)
    gt = np.where(rng.random(pred.shape) < 0.55, rng.uniform(1.0, 80.0, pred.shape), 0.0)
    pixels = valid_pixels(gt.astype(np.float32), crop="none")
    flat = pred.ravel()
    names = ("d1", "d2", "d3", "abs_rel", "sq_rel", "sq", "log", "log_sq", "log_abs")

    def rsd_score() -> list[float]:
        m = pixel_errors(pred, pixels).metrics()
        return [float(m[key]) for key in METRIC_KEYS]

    def compiled_score() -> list[float]:
        got = k["score"](flat, pixels.index, pixels.gt, pixels.min_depth, pixels.max_depth)
        m = _from_means(dict(zip(names, got, strict=True)), METRIC_KEYS, pixels.index.size)
        return [float(m[key]) for key in METRIC_KEYS]

    return rsd_score, compiled_score


def _block(f: Callable[[], Any], calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        f()
    return (time.perf_counter() - start) / calls


def _measure(
    name: str, rsd_f: Callable[[], Any], comp_f: Callable[[], Any], pairs: int, calls: int
) -> dict[str, Any]:
    from _intervals import t_interval

    a, b = np.asarray(rsd_f(), dtype=np.float64), np.asarray(comp_f(), dtype=np.float64)
    rel = float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1e-300)))
    for f in (rsd_f, comp_f):  # warm-up (the compilation happened in the calls above)
        _block(f, 3)
    numpy_s, compiled_s = [], []
    for i in range(pairs):
        order = (rsd_f, comp_f) if i % 2 == 0 else (comp_f, rsd_f)
        got = {id(f): _block(f, calls) for f in order}
        numpy_s.append(got[id(rsd_f)])
        compiled_s.append(got[id(comp_f)])
    ratio, half = t_interval([n / c for n, c in zip(numpy_s, compiled_s, strict=True)])
    row = {
        "case": name,
        "numpy_ms": [round(v * 1e3, 4) for v in numpy_s],
        "compiled_ms": [round(v * 1e3, 4) for v in compiled_s],
        "speedup_mean": ratio,
        "speedup_ci95": [ratio - half, ratio + half],
        "max_rel_diff": rel,
    }
    print(
        f"{name:<24} numpy {np.median(numpy_s) * 1e3:7.3f} ms  compiled "
        f"{np.median(compiled_s) * 1e3:7.3f} ms  {ratio:.2f}x [{ratio - half:.2f}, "
        f"{ratio + half:.2f}]  max rel. diff {rel:.1e}"
    )
    return row


def main() -> None:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "bench"))
    from rsd.provenance import environment, load_average

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--pairs", type=int, default=7, help="alternating blocks (default 7)")
    parser.add_argument("--calls", type=int, default=20, help="calls per block (default 20)")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()

    env = environment()
    kernels = _kernels()
    import numba

    rows = [
        _measure(f"huber iteration, {n:,} points", *_huber_case(n, kernels), args.pairs, args.calls)
        for n in HUBER_POINTS
    ]
    rows.append(_measure("score all, 1242x375", *_score_case(kernels), args.pairs, args.calls))
    if args.json:
        out = {"env": env, "numba": numba.__version__, "pairs": args.pairs, "calls": args.calls,
               "cases": rows, "load_after": load_average()}  # fmt: skip
        args.json.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
