"""The relative emulator's clean target, kept per process across outlier settings: same outputs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rsd.teachers.relative import RELATIVE_PRESETS, emulate_relative
from rsd.teachers.relative_target import CLEAN_TARGETS, clean_key
from rsd.testing import make_calibration_frame


def _rng() -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([0, 3, 7]))


@pytest.mark.parametrize("model", ["uniform", "edges", "patches", "semantic"])
def test_a_kept_clean_target_gives_the_fresh_outputs_to_the_bit(
    model: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    d = make_calibration_frame(height=60, width=200, space="depth", seed=2).true_depth
    sem = (np.arange(d.size).reshape(d.shape) % 7).astype(np.uint8)
    base = RELATIVE_PRESETS["depth-anything-v2-large"]
    settings = [replace(base, outlier_model=model, outlier_rate=r) for r in (0.0, 0.2, 0.4)]
    kept = [emulate_relative(d, p, _rng(), semantics=sem) for p in settings]
    key = clean_key(d.astype(np.float64), settings[0], _rng())
    assert key is not None and key in CLEAN_TARGETS  # the sweep reused it
    monkeypatch.setattr(CLEAN_TARGETS, "get", lambda key, compute: compute())  # every call afresh
    for p, k in zip(settings, kept, strict=True):
        fresh = emulate_relative(d, p, _rng(), semantics=sem)
        assert np.array_equal(fresh.prediction, k.prediction)
        assert np.array_equal(fresh.outliers, k.outliers)
        assert fresh.info == k.info and fresh.affine == k.affine


def test_the_key_changes_with_the_depth_the_parameters_and_the_seed() -> None:
    d = make_calibration_frame(height=30, width=100, space="depth", seed=1).true_depth
    d = d.astype(np.float64)
    p = RELATIVE_PRESETS["default"]
    key = clean_key(d, p, _rng())
    assert key == clean_key(d, replace(p, outlier_rate=0.3, outlier_model="edges"), _rng())
    other = d.copy()
    other[0, 0] += 1e-9
    assert key != clean_key(other, p, _rng())
    assert key != clean_key(d, replace(p, noise_sigma=p.noise_sigma * 2), _rng())
    assert key != clean_key(d, p, np.random.default_rng(np.random.SeedSequence([0, 3, 8])))
    used = _rng()
    used.spawn(3)  # a generator that spawned already gives other streams
    assert key != clean_key(d, p, used)
