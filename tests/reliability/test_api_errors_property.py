"""One exception hierarchy: public functions given random bad arguments raise rsd's own errors
(RsdError, i.e. RsdInputError and subclasses) or return a documented result — never a bare
TypeError/ValueError/MemoryError/AssertionError/OSError."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rsd._validate import RsdError
from rsd.io import DepthValueWarning, read_depth, write_depth
from rsd.metrics import EmptyFrameWarning

# Values that are not what the functions document: wrong types, shapes, dtypes, sizes.
bad_scalars = st.one_of(
    st.none(),
    st.text(max_size=5),
    st.booleans(),
    st.integers(-5, 5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.just(object()),
)
bad_arrays = st.one_of(
    st.builds(np.zeros, st.sampled_from([(0,), (0, 0), (3,), (2, 3, 4), (1, 0), (0, 5)])),
    st.builds(lambda n: np.full((4, 5), n), st.sampled_from([np.nan, np.inf, -1.0, 1e300, 0.0])),
    st.builds(
        lambda k: np.zeros((4, 5), dtype=k), st.sampled_from(["U3", "O", "b", "c16", "M8[s]"])
    ),
    st.lists(st.one_of(st.text(max_size=2), st.none()), max_size=3),
)
anything = st.one_of(bad_scalars, bad_arrays)
SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def _accepts_only_rsd_errors(fn, *args, **kwargs):  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DepthValueWarning)
        warnings.simplefilter(
            "ignore", EmptyFrameWarning
        )  # an accepted map may have no valid pixel
        try:
            return fn(*args, **kwargs)
        except RsdError:
            return None
        except Exception as exc:  # pragma: no cover - the failure this test exists to find
            pytest.fail(f"{fn.__name__}{args!r:.120} raised {type(exc).__name__}: {exc}")


@SETTINGS
@given(value=anything, ext=st.sampled_from([".exr", ".png", ".npy"]))
def test_write_depth_with_bad_arrays(tmp_path: Path, value, ext: str) -> None:  # type: ignore[no-untyped-def]
    out = _accepts_only_rsd_errors(write_depth, tmp_path / f"d{ext}", value)
    if out is not None:  # accepted: a valid (H, W) map, read back finite and non-negative
        back = read_depth(out)
        assert back.ndim == 2 and back.size and np.isfinite(back).all() and (back >= 0).all()


@SETTINGS
@given(
    path=st.one_of(st.none(), st.integers(), st.text(max_size=8), st.just(b"x.exr")),
    nonfinite=st.one_of(st.just("zero"), bad_scalars),
)
def test_read_depth_with_bad_arguments(tmp_path: Path, path, nonfinite) -> None:  # type: ignore[no-untyped-def]
    _accepts_only_rsd_errors(read_depth, path, nonfinite=nonfinite)


@SETTINGS
@given(pred=anything, gt=anything)
def test_metrics_compute_with_bad_arrays(pred, gt) -> None:  # type: ignore[no-untyped-def]
    from rsd.metrics import compute

    _accepts_only_rsd_errors(compute, pred, gt)
    _accepts_only_rsd_errors(compute, np.ones((4, 5)), gt)


@SETTINGS
@given(
    x=anything,
    iterations=st.one_of(st.just(10), bad_scalars),
    seed=st.one_of(st.just(0), bad_scalars),
)
def test_fit_scale_shift_with_bad_arguments(x, iterations, seed) -> None:  # type: ignore[no-untyped-def]
    from rsd.calib import fit_scale_shift

    y = np.linspace(1.0, 2.0, 20)
    _accepts_only_rsd_errors(fit_scale_shift, x, y)
    _accepts_only_rsd_errors(
        fit_scale_shift, np.linspace(0.5, 1.0, 20), y, iterations=iterations, seed=seed
    )
