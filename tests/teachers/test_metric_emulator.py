from __future__ import annotations

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.metrics import compute
from rsd.teachers import MetricTeacherParams, TeacherFrame, create, emulate_metric

EXACT = MetricTeacherParams(
    blur="none", scale_sigma=0.0, far_compression=0.0, field_sigma=0.0, artefact_rate=0.0
)


def test_error_free_configuration_returns_the_exact_depth(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, _ = small_street
    pred, draws = emulate_metric(depths[0], EXACT, np.random.default_rng(0))
    valid = depths[0] > 0
    assert np.allclose(pred[valid], np.clip(depths[0][valid], 0.5, 80.0), rtol=1e-6)
    assert np.all(pred[~valid] == np.float32(80.0))  # sky saturates at the cap
    assert draws == {"log_scale": 0.0, "scale": 1.0, "artefacts": 0}


def test_global_scale_error_is_one_factor(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, _ = small_street
    params = MetricTeacherParams(
        blur="none",
        scale_bias=0.2,
        scale_sigma=0.0,
        far_compression=0.0,
        field_sigma=0.0,
        artefact_rate=0.0,
        max_depth_m=1e4,
    )
    pred, draws = emulate_metric(depths[0], params, np.random.default_rng(0))
    valid = depths[0] > 0
    assert np.allclose(pred[valid] / depths[0][valid], np.exp(0.2), rtol=1e-5)
    assert draws["scale"] == pytest.approx(np.exp(0.2))


def test_far_range_is_compressed(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, _ = small_street
    params = MetricTeacherParams(
        blur="none",
        scale_sigma=0.0,
        far_compression=0.3,
        far_pivot_m=20.0,
        field_sigma=0.0,
        artefact_rate=0.0,
    )
    pred, _ = emulate_metric(depths[0], params, np.random.default_rng(0))
    d = depths[0]
    near, far = (d > 1) & (d < 8), d > 60
    assert np.allclose(pred[near], d[near], rtol=0.01)
    assert np.all(pred[far] < 0.8 * d[far])


def test_edge_preserving_blur_keeps_edges_sharper_than_gaussian(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, _ = small_street
    base = dict(
        scale_sigma=0.0, far_compression=0.0, field_sigma=0.0, artefact_rate=0.0, blur_radius_px=8.0
    )
    guided, _ = emulate_metric(
        depths[0],
        MetricTeacherParams(blur="edge-preserving", blur_eps=0.002, **base),
        np.random.default_rng(0),
    )  # type: ignore[arg-type]
    plain, _ = emulate_metric(
        depths[0], MetricTeacherParams(blur="gaussian", **base), np.random.default_rng(0)
    )  # type: ignore[arg-type]
    g, p = compute(guided, depths[0], crop="none"), compute(plain, depths[0], crop="none")
    assert g["abs_rel"] < p["abs_rel"]
    assert p["abs_rel"] > 0.01  # the plain blur does lose detail


def test_teacher_needs_exact_depth_and_is_seeded(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, _ = small_street
    t = create("metric-emulator", preset="kitti-vkitti2")
    with pytest.raises(RsdInputError, match="exact depth"):
        t.predict(TeacherFrame("000000"))
    a = t.predict(TeacherFrame("000000", 0, depth=depths[0]), seed=1)
    b = t.predict(TeacherFrame("000000", 0, depth=depths[0]), seed=1)
    c = t.predict(TeacherFrame("000000", 0, depth=depths[0]), seed=2)
    assert a.prediction.tobytes() == b.prediction.tobytes() != c.prediction.tobytes()
    assert a.kind == "metric" and np.all(np.isfinite(a.prediction)) and a.prediction.min() > 0
