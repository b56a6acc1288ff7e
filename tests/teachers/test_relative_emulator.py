from __future__ import annotations

import numpy as np
import pytest

from rsd.calib import fit_scale_shift
from rsd.classes import SemanticClass
from rsd.teachers import RelativeTeacherParams, TeacherFrame, create, emulate_relative


def _target(depth: np.ndarray, space: str) -> np.ndarray:
    return 1.0 / depth if space == "disparity" else depth


@pytest.mark.parametrize("space", ["disparity", "depth"])
def test_lsq_recovers_the_affine_map_exactly_without_noise(small_street: tuple, space: str) -> None:  # type: ignore[type-arg]
    _, _, _, depths, _ = small_street
    out = emulate_relative(
        depths[0],
        RelativeTeacherParams(space=space, noise_sigma=0.0),  # type: ignore[arg-type]
        np.random.default_rng(4),
    )
    valid = depths[0] > 0
    x = out.prediction[valid].astype(np.float64)
    y = _target(depths[0][valid].astype(np.float64), space)
    fit = fit_scale_shift(x, y, estimator="lsq")
    assert out.affine is not None and out.affine.space == space and out.space == space
    assert fit.scale == pytest.approx(out.affine.scale, rel=1e-4)
    assert fit.shift == pytest.approx(out.affine.shift, rel=1e-4, abs=1e-6)
    assert np.allclose(out.affine.apply(out.prediction)[valid], depths[0][valid], rtol=1e-4)


def test_outliers_are_gross_and_the_rest_is_exact(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, labels = small_street
    params = RelativeTeacherParams(
        noise_sigma=0.0, outlier_rate=0.3, outlier_model="patches", patch_radius_px=5
    )
    out = emulate_relative(depths[0], params, np.random.default_rng(0), semantics=labels[0])
    assert out.outliers is not None and out.population is not None and out.affine is not None
    n_valid = int((depths[0] > 0).sum())
    assert out.outliers.sum() == round(0.3 * n_valid) and out.info["outliers"]["n_valid"] == n_valid
    recovered = out.affine.apply(out.prediction)
    clean = (depths[0] > 0) & ~out.outliers
    assert np.allclose(recovered[clean], depths[0][clean], rtol=1e-4)
    ratio = recovered[out.outliers] / depths[0][out.outliers]
    assert np.all((ratio <= 1 / 1.5 + 1e-4) | (ratio >= 1.5 - 1e-4))


def test_semantic_sky_outliers_predict_sky_as_near(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, labels = small_street
    params = RelativeTeacherParams(
        noise_sigma=0.0, outlier_rate=0.02, outlier_model="semantic", outlier_classes=("sky",)
    )
    out = emulate_relative(depths[0], params, np.random.default_rng(0), semantics=labels[0])
    assert out.population is not None and out.outliers is not None and out.affine is not None
    sky = labels[0] == SemanticClass.SKY
    assert out.population.sum() == (depths[0] > 0).sum() + sky.sum()
    assert out.outliers.sum() == round(0.02 * out.population.sum())
    assert np.all(sky[out.outliers])
    assert np.all(out.affine.apply(out.prediction)[out.outliers] > 0)  # finite depth on sky


def test_seeded_per_frame_and_reproducible(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, _ = small_street
    t = create("relative-emulator", preset="depth-anything-v2-large", outlier_rate=0.1)
    f0 = TeacherFrame("000000", 0, depth=depths[0])
    f1 = TeacherFrame("000001", 1, depth=depths[0])
    a, b, c = t.predict(f0, seed=3), t.predict(f0, seed=3), t.predict(f1, seed=3)
    assert a.prediction.tobytes() == b.prediction.tobytes()
    assert a.prediction.tobytes() != c.prediction.tobytes()  # another frame draws another map
    assert a.info["affine"] != c.info["affine"]
    assert [o.prediction.tobytes() for o in t.predict_batch([f0, f1], seed=3)] == [
        a.prediction.tobytes(),
        c.prediction.tobytes(),
    ]


@pytest.mark.parametrize("model", ["uniform", "patches", "edges"])
def test_an_outlier_sweep_changes_only_the_outliers(small_street: tuple, model: str) -> None:  # type: ignore[type-arg]
    depths, labels = small_street[3], small_street[4]
    base = RelativeTeacherParams(noise_sigma=0.02, field_sigma=0.05, outlier_model=model)
    clean = emulate_relative(depths[0], base, np.random.default_rng(7), semantics=labels[0])
    for rate in (0.1, 0.4):
        params = RelativeTeacherParams(
            noise_sigma=0.02, field_sigma=0.05, outlier_model=model, outlier_rate=rate
        )
        out = emulate_relative(depths[0], params, np.random.default_rng(7), semantics=labels[0])
        assert out.affine == clean.affine
        keep = ~out.outliers
        assert np.array_equal(out.prediction[keep], clean.prediction[keep])
        assert not np.array_equal(out.prediction[out.outliers], clean.prediction[out.outliers])
