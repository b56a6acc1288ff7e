"""fit_scale_shift: known answers, outliers at known indices, degenerate input, invariances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsd._validate import RsdInputError
from rsd.calib import ESTIMATORS, UnknownNameError, fit_scale_shift
from tests.factories import make_affine_points

ALL = tuple(ESTIMATORS.names())
CONSENSUS = tuple(n for n in ALL if ESTIMATORS[n].consensus)


# --------------------------------------------------------------------------- known answers


def test_lsq_recovers_exact_affine_data_and_equals_polyfit() -> None:
    x, y, _ = make_affine_points(1000, scale=-3.25, shift=7.5)
    fit = fit_scale_shift(x, y, estimator="lsq")
    assert fit
    assert fit.scale == pytest.approx(-3.25, abs=1e-6)
    assert fit.shift == pytest.approx(7.5, abs=1e-6)
    slope, intercept = np.polyfit(x, y, 1)
    assert fit.scale == pytest.approx(slope, rel=1e-12)
    assert fit.shift == pytest.approx(intercept, rel=1e-12)


def test_lsq_equals_polyfit_on_noisy_data_in_float32() -> None:
    x, y, _ = make_affine_points(50_000, noise=0.3, seed=3)
    fit = fit_scale_shift(x.astype(np.float32), y.astype(np.float32), estimator="lsq")
    slope, intercept = np.polyfit(
        x.astype(np.float32).astype(np.float64), y.astype(np.float32).astype(np.float64), 1
    )
    assert fit.scale == pytest.approx(slope, rel=1e-5)
    assert fit.shift == pytest.approx(intercept, rel=1e-5, abs=1e-5)


def test_lsq_of_two_points_is_the_line_through_them() -> None:
    fit = fit_scale_shift([1.0, 3.0], [2.0, 8.0], estimator="lsq")
    assert (fit.scale, fit.shift) == pytest.approx((3.0, -1.0))


@pytest.mark.parametrize("estimator", ALL)
def test_every_estimator_recovers_exact_affine_data(estimator: str) -> None:
    x, y, _ = make_affine_points(5000, scale=2.5, shift=1.5, seed=1)
    fit = fit_scale_shift(x, y, estimator=estimator)
    assert fit, fit.reason
    assert fit.scale == pytest.approx(2.5, abs=1e-6)
    assert fit.shift == pytest.approx(1.5, abs=1e-5)
    if estimator in CONSENSUS:
        assert fit.inliers is not None and fit.inliers.all()


@pytest.mark.parametrize("fraction", [0.1, 0.3, 0.6])
@pytest.mark.parametrize("estimator", CONSENSUS)
def test_consensus_recovers_and_flags_exactly_the_far_outliers(
    estimator: str, fraction: float
) -> None:
    x, y, is_outlier = make_affine_points(4000, outlier_fraction=fraction, noise=0.01, seed=7)
    # Minimal-size samples: with 50-point samples a clean sample is improbable beyond ~10 %
    # outliers (0.9^50 ≈ 0.5 %), which is a property of the paper's setting, not of the code.
    fit = fit_scale_shift(x, y, estimator=estimator, sample_size=2, iterations=300, threshold=0.1)
    assert fit, fit.reason
    assert fit.scale == pytest.approx(2.5, abs=5e-3)
    assert fit.shift == pytest.approx(1.5, abs=5e-2)
    assert fit.inliers is not None
    np.testing.assert_array_equal(fit.inliers, ~is_outlier)
    assert fit.consensus is not None and fit.consensus <= int((~is_outlier).sum())


def test_ransac_with_paper_settings_recovers_with_ten_percent_outliers() -> None:
    x, y, is_outlier = make_affine_points(20_000, outlier_fraction=0.1, noise=0.01, seed=11)
    fit = fit_scale_shift(x, y)  # 1000 hypotheses, 50-point samples, threshold 0.1
    assert fit.scale == pytest.approx(2.5, abs=5e-3)
    np.testing.assert_array_equal(fit.inliers, ~is_outlier)


def test_lo_ransac_repairs_a_contaminated_paper_ransac_winner() -> None:
    # 30 % outliers: no 50-point sample is clean, every hypothesis is biased; iterated
    # least squares on the inliers walks to the true line.
    x, y, is_outlier = make_affine_points(
        20_000, outlier_fraction=0.3, outlier_offset=5.0, noise=0.01, seed=2
    )
    lo = fit_scale_shift(x, y, estimator="lo_ransac")
    assert lo.scale == pytest.approx(2.5, abs=1e-2)
    assert lo.n_inliers == int((~is_outlier).sum())


@pytest.mark.parametrize("estimator", ["huber", "theil_sen", "lsq"])
def test_m_estimators_resist_a_few_outliers_and_lsq_does_not(estimator: str) -> None:
    x, y, _ = make_affine_points(3000, noise=0.05, seed=5)
    y[x > 18.0] += 30.0  # ~10 % one-sided outliers at high leverage tilt least squares
    fit = fit_scale_shift(x, y, estimator=estimator)
    err = abs(fit.scale - 2.5)
    if estimator == "lsq":
        assert err > 0.05
    else:
        assert err < 0.05


def test_msac_recovers_noisy_line_with_outliers() -> None:
    x, y, is_outlier = make_affine_points(2000, outlier_fraction=0.4, noise=0.02, seed=4)
    fit = fit_scale_shift(x, y, estimator="msac", sample_size=2, iterations=200)
    assert fit.scale == pytest.approx(2.5, abs=2e-3)
    assert fit.shift == pytest.approx(1.5, abs=2e-2)
    np.testing.assert_array_equal(fit.inliers, ~is_outlier)


# --------------------------------------------------------------------------- determinism


@pytest.mark.parametrize("estimator", ALL)
def test_same_seed_same_result_different_seed_runs(estimator: str) -> None:
    x, y, _ = make_affine_points(3000, outlier_fraction=0.2, noise=0.05, seed=9)
    a = fit_scale_shift(x, y, estimator=estimator, seed=123)
    b = fit_scale_shift(x, y, estimator=estimator, seed=123)
    assert (a.scale, a.shift) == (b.scale, b.shift)
    if a.inliers is not None:
        np.testing.assert_array_equal(a.inliers, b.inliers)
    c = fit_scale_shift(x, y, estimator=estimator, seed=np.random.default_rng(5))
    assert c


def test_brute_force_schedule_picks_the_exhaustive_best() -> None:
    from rsd.calib._hypotheses import draw_hypotheses

    x, y, _ = make_affine_points(5000, outlier_fraction=0.5, noise=0.05, seed=8)
    fit = fit_scale_shift(x, y, sample_size=3, iterations=200, schedule=(), seed=4)
    hyp = draw_hypotheses(x, y, iterations=200, sample_size=3, rng=np.random.default_rng(4))
    r = np.abs(y[None, :] - (hyp.scale[:, None] * x[None, :] + hyp.shift[:, None]))
    counts = np.where(hyp.ok, (r <= 0.1).sum(axis=1), -1)
    assert fit.hypothesis is not None
    assert counts[fit.hypothesis] == counts.max()
    assert fit.consensus == counts.max()


# --------------------------------------------------------------------------- invariances


@settings(max_examples=40, deadline=None)
@given(
    a=st.floats(0.05, 20.0) | st.floats(-20.0, -0.05),
    b=st.floats(-100.0, 100.0),
    estimator=st.sampled_from(["lsq", "ransac", "theil_sen"]),
)
def test_fit_is_equivariant_under_affine_changes_of_x(a: float, b: float, estimator: str) -> None:
    """Fitting against x' = a·x + b gives scale s/a and shift t - s·b/a, and the same map."""
    x, y, _ = make_affine_points(400, outlier_fraction=0.2, noise=0.02, seed=1)
    kw = {"estimator": estimator, "sample_size": 2, "iterations": 100, "seed": 3}
    base = fit_scale_shift(x, y, **kw)
    moved = fit_scale_shift(a * x + b, y, **kw)
    assert moved.scale == pytest.approx(base.scale / a, rel=1e-6, abs=1e-9)
    assert moved.shift == pytest.approx(base.shift - base.scale * b / a, rel=1e-6, abs=1e-6)


@settings(max_examples=30, deadline=None)
@given(c=st.floats(0.1, 10.0), d=st.floats(-50.0, 50.0))
def test_fit_is_equivariant_under_affine_changes_of_y(c: float, d: float) -> None:
    x, y, _ = make_affine_points(300, noise=0.01, seed=2)
    base = fit_scale_shift(x, y, estimator="lsq")
    moved = fit_scale_shift(x, c * y + d, estimator="lsq")
    assert moved.scale == pytest.approx(c * base.scale, rel=1e-9)
    assert moved.shift == pytest.approx(c * base.shift + d, rel=1e-9, abs=1e-9)


# --------------------------------------------------------------------------- degenerate input


@pytest.mark.parametrize("estimator", ALL)
def test_constant_x_is_a_falsy_failure(estimator: str) -> None:
    fit = fit_scale_shift(np.full(200, 3.7), np.arange(200.0), estimator=estimator)
    assert not fit
    assert "constant" in (fit.reason or "")


@pytest.mark.parametrize("estimator", CONSENSUS)
def test_fewer_points_than_a_sample_is_a_falsy_failure(estimator: str) -> None:
    fit = fit_scale_shift(np.arange(49.0), np.arange(49.0), estimator=estimator)
    assert not fit and "sample_size" in (fit.reason or "")


@pytest.mark.parametrize("estimator", ALL)
@pytest.mark.parametrize("n", [0, 1])
def test_too_few_points_is_a_falsy_failure(estimator: str, n: int) -> None:
    fit = fit_scale_shift(np.arange(float(n)), np.arange(float(n)), estimator=estimator)
    assert not fit and fit.reason


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("where", ["x", "y"])
def test_non_finite_values_are_a_falsy_failure(bad: float, where: str) -> None:
    x, y, _ = make_affine_points(100)
    (x if where == "x" else y)[10] = bad
    fit = fit_scale_shift(x, y, estimator="ransac")
    assert not fit
    assert "non-finite" in (fit.reason or "")


def test_exactly_sample_size_points_gives_the_lsq_fit() -> None:
    x, y, _ = make_affine_points(50, noise=0.01, seed=6)
    fit = fit_scale_shift(x, y)
    lsq = fit_scale_shift(x, y, estimator="lsq")
    assert fit.scale == pytest.approx(lsq.scale, rel=1e-9)


def test_no_consensus_at_a_tiny_threshold_is_a_falsy_failure() -> None:
    x, y, _ = make_affine_points(500, noise=1.0, seed=3)
    fit = fit_scale_shift(x, y, threshold=1e-9)
    assert not fit and "inliers" in (fit.reason or "")


def test_two_valued_x_where_samples_can_be_constant() -> None:
    x = np.r_[np.zeros(1000), np.ones(3)]
    y = 2.0 * x + 1.0
    fit = fit_scale_shift(x, y, sample_size=2, iterations=50, seed=0)
    # Most 2-point samples have constant x and are skipped; any valid one gives the exact line.
    assert not fit or fit.scale == pytest.approx(2.0)


def test_integer_and_bool_inputs_are_accepted() -> None:
    fit = fit_scale_shift(np.arange(10), 2 * np.arange(10) + 1, estimator="lsq")
    assert (fit.scale, fit.shift) == pytest.approx((2.0, 1.0))


# --------------------------------------------------------------------------- API misuse


@pytest.mark.parametrize(
    ("x", "y", "match"),
    [
        (np.zeros((3, 3)), np.zeros((3, 3)), "1-D"),
        (np.zeros(3), np.zeros(4), "same length"),
        (np.array(["a", "b"]), np.zeros(2), "dtype"),
    ],
)
def test_bad_arrays_raise(x: np.ndarray, y: np.ndarray, match: str) -> None:
    with pytest.raises(RsdInputError, match=match):
        fit_scale_shift(x, y)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"estimator": "nope"}, "known: lsq"),
        ({"iterations": 0}, "iterations"),
        ({"sample_size": 1}, "sample_size"),
        ({"threshold": 0.0}, "threshold"),
        ({"threshold": -1.0}, "threshold"),
        ({"bogus_option": 1}, "known:"),
        ({"seed": "abc"}, "seed"),
        ({"iterations": 2.5}, "int"),
        ({"huber_delta": -1.0}, "huber_delta"),
    ],
)
def test_bad_options_raise(kwargs: dict, match: str) -> None:  # type: ignore[type-arg]
    x, y, _ = make_affine_points(100)
    with pytest.raises(RsdInputError, match=match):
        fit_scale_shift(x, y, **kwargs)


def test_unknown_estimator_is_an_unknown_name_error() -> None:
    with pytest.raises(UnknownNameError):
        fit_scale_shift([1.0, 2.0], [1.0, 2.0], estimator="svd")


def test_overflowing_values_are_named_as_the_cause() -> None:
    from rsd.calib import fit_scale_shift

    x = np.linspace(1.0, 2.0, 30) * 1e300
    fit = fit_scale_shift(x, x, estimator="lsq")
    assert not fit and "overflow" in fit.reason and "constant" not in fit.reason


def test_negative_seed_is_an_input_error() -> None:
    from rsd._validate import RsdInputError
    from rsd.calib import fit_scale_shift

    with pytest.raises(RsdInputError, match="seed"):
        fit_scale_shift(np.arange(60.0), np.arange(60.0), seed=-1)


# --------------------------------------------------------------------------- the fast median


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=1, max_size=400),
    st.booleans(),
)
def test_the_one_partition_median_equals_numpy_to_the_bit(values: list, round_them: bool) -> None:
    from rsd.calib._fits import _median

    a = np.asarray(values, np.float64)
    if round_them:  # ties at the middle ranks
        a = np.round(a / (np.abs(a).max() + 1.0), 1)
    with np.errstate(over="ignore"):  # two middle values near the float64 limit: inf, as numpy's
        assert _median(a) == float(np.median(a))
        assert _median(a) == _median(a[::-1].copy())


def _huber_reference(
    x: np.ndarray, y: np.ndarray, k: float = 1.345, tol: float = 1e-10, iterations: int = 50
) -> tuple[float, float, int]:
    """Plain IRLS (np.median, weighted_lsq_fit, fresh arrays): ``(scale, shift, iterations)``."""
    from rsd.calib._linear import lsq_fit, weighted_lsq_fit

    start = lsq_fit(x, y)
    assert start is not None
    scale, shift = start
    xd, yd = x.astype(np.float64), y.astype(np.float64)
    done = 0
    for done in range(1, iterations + 1):  # noqa: B007 - returned
        r = yd - (scale * xd + shift)
        sigma = 1.4826 * float(np.median(np.abs(r - np.median(r))))
        if sigma == 0.0:
            break
        with np.errstate(divide="ignore"):
            w = np.minimum(1.0, k * sigma / np.abs(r))
        fit = weighted_lsq_fit(xd, yd, w)
        assert fit is not None
        ds, dt = abs(fit[0] - scale), abs(fit[1] - shift)
        scale, shift = fit
        if ds <= tol * (1 + abs(scale)) and dt <= tol * (1 + abs(shift)):
            break
    return scale, shift, done


def _outlying_points(n: int, dtype: type) -> tuple[np.ndarray, np.ndarray]:
    x, y, _ = make_affine_points(n, scale=0.8, shift=-2.0, noise=0.2, seed=5)
    y[::7] += 40.0  # outliers, so the fit iterates
    return x.astype(dtype), y.astype(dtype)


@pytest.mark.parametrize("n", [20_001, 20_000])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_huber_and_theil_sen_equal_their_plain_numpy_forms_to_the_bit(
    n: int, dtype: type, monkeypatch: pytest.MonkeyPatch
) -> None:
    """One and two Huber iterations (reused buffers, one-partition medians; the first step is
    never extrapolated) equal plain IRLS's; Theil-Sen with the one-partition median equals it with
    numpy's; odd and even point counts."""
    from rsd.calib import _fits

    x, y = _outlying_points(n, dtype)
    for iterations in (1, 2):
        huber = fit_scale_shift(x, y, estimator="huber", max_irls_iterations=iterations)
        assert huber.iterations == iterations
        assert (huber.scale, huber.shift) == _huber_reference(x, y, iterations=iterations)[:2]
    fast = fit_scale_shift(x, y, estimator="theil_sen", seed=1)
    monkeypatch.setattr(_fits, "_median", lambda a: float(np.median(a)))
    slow = fit_scale_shift(x, y, estimator="theil_sen", seed=1)
    assert (fast.scale, fast.shift) == (slow.scale, slow.shift)


@pytest.mark.parametrize(
    ("outlier_every", "offset"), [(7, 40.0), (3, 25.0), (4, -15.0), (11, 400.0)]
)
def test_accelerated_huber_reaches_plain_irls_fixed_point_in_fewer_iterations(
    outlier_every: int, offset: float
) -> None:
    """The secant-accelerated IRLS stops at the fixed point plain IRLS converges to (run to 1e-13,
    as long as it needs), to 1e-9 relative, in fewer iterations than plain IRLS needs at the
    default tolerance."""
    x, y, _ = make_affine_points(30_000, scale=0.8, shift=-2.0, noise=0.2, seed=9)
    y[::outlier_every] += offset * (1.0 + x[::outlier_every] / 10.0)
    x, y = x.astype(np.float32), y.astype(np.float32)
    huber = fit_scale_shift(x, y, estimator="huber")
    *_, plain_iterations = _huber_reference(x, y)
    scale, shift, deep = _huber_reference(x, y, tol=1e-13, iterations=5000)
    assert deep < 5000 and plain_iterations > 6
    assert huber.iterations < plain_iterations
    assert abs(huber.scale - scale) <= 1e-9 * (1 + abs(scale))
    assert abs(huber.shift - shift) <= 1e-9 * (1 + abs(shift))


def _theil_sen_reference(x: np.ndarray, y: np.ndarray, pairs: int, seed: int):  # type: ignore[no-untyped-def]
    """The plain Theil-Sen the fast one must equal: fancy indexing, ``% n``, fresh temporaries."""
    from rsd.calib._linear import is_degenerate_spread

    n = len(x)
    rng = np.random.default_rng(seed)
    xd, yd = x.astype(np.float64), y.astype(np.float64)
    if n * (n - 1) // 2 <= pairs:
        i, j = np.triu_indices(n, k=1)
    else:
        i = rng.integers(0, n, size=pairs)
        j = (i + rng.integers(1, n, size=pairs)) % n
    dx = xd[j] - xd[i]
    keep = ~np.asarray(is_degenerate_spread(dx * dx, 1, 0.5 * (xd[i] + xd[j])))
    if not keep.any():
        return None
    scale = float(np.median((yd[j][keep] - yd[i][keep]) / dx[keep]))
    return scale, float(np.median(yd - scale * xd))


@pytest.mark.parametrize(
    ("n", "ties"),
    [(30_000, False), (30_000, True), (40, False), (40, True), (3, True)],
)
def test_theil_sen_equals_its_plain_form_to_the_bit(n: int, ties: bool) -> None:
    """Sampled pairs and all pairs, with repeated x values (degenerate pairs dropped) or without."""
    from rsd.calib._fits import _fit_theil_sen
    from rsd.calib.estimators import FitConfig

    x, y, _ = make_affine_points(n, scale=1.3, shift=0.5, noise=0.1, seed=11)
    y[::5] -= 25.0
    if ties:
        x = np.round(x, 1)  # many pairs with equal x
        x[: min(n, 3)] = 7.0
    for dtype in (np.float32, np.float64):
        xs, ys = x.astype(dtype), y.astype(dtype)
        cfg = FitConfig(theil_sen_pairs=20_000)
        fast = _fit_theil_sen(xs, ys, cfg, np.random.default_rng(4))
        want = _theil_sen_reference(xs, ys, 20_000, 4)
        if want is None:
            assert not fast
        else:
            assert (fast.scale, fast.shift) == want


def test_theil_sen_of_constant_x_fails_as_before() -> None:
    from rsd.calib import fit_scale_shift

    fit = fit_scale_shift(np.full(500, 3.0), np.arange(500.0), estimator="theil_sen")
    assert not fit and "x is constant" in fit.reason


def test_weighted_lsq_degeneracy_is_judged_on_the_points_with_weight() -> None:
    """x constant to rounding among the weighted points: the floor is that of the nonzero
    weights' count (the fit skips counting them when even all points' floor is exceeded)."""
    from rsd.calib._linear import _sum, is_degenerate_spread, weighted_lsq_fit

    rng = np.random.default_rng(3)
    decided = {True: 0, False: 0}
    for trial in range(400):
        n = int(rng.integers(2, 3000))
        x = np.full(n, 1e3) * (1 + rng.standard_normal(n) * 10.0 ** rng.uniform(-17, -12))
        y = rng.standard_normal(n)
        w = np.where(rng.random(n) < rng.uniform(0.0, 1.0), 0.0, rng.random(n))
        if not w.any():
            w[0] = 1.0
        wsum = float(w.sum())
        mx = _sum(w * x) / wsum
        sxx = _sum((w * (x - mx)) * (x - mx))
        degenerate = bool(is_degenerate_spread(sxx, int(np.count_nonzero(w)), mx))
        decided[degenerate] += 1
        assert (weighted_lsq_fit(x, y, w) is None) == degenerate, trial
    assert min(decided.values()) > 20  # both outcomes were tested
