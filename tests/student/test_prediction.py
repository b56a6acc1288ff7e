"""Prediction at any frame size: shapes, resizing, batching, no gradients, mode restored."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rsd._validate import RsdInputError
from rsd.student import StudentConfig, build_student, predict


@pytest.fixture(scope="module")
def model() -> torch.nn.Module:
    net = build_student(
        StudentConfig(base_width=8, max_width=16, levels=2, input_height=16, input_width=48), seed=2
    )
    gen = torch.Generator().manual_seed(0)
    for p in net.parameters():  # non-trivial weights so outputs vary over the image
        p.data.add_(0.1 * torch.randn(p.shape, generator=gen))
    return net


def _images(n: int, h: int, w: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, size=(n, h, w, 3), dtype=np.uint8)


def test_shapes_follow_the_input(model) -> None:
    single = predict(model, _images(1, 30, 70)[0])
    assert (
        isinstance(single, np.ndarray) and single.shape == (30, 70) and single.dtype == np.float32
    )
    stacked = predict(model, _images(3, 20, 64))
    assert isinstance(stacked, np.ndarray) and stacked.shape == (3, 20, 64)
    mixed = predict(model, [_images(1, 20, 64)[0], _images(1, 45, 11)[0]])
    assert isinstance(mixed, list) and [m.shape for m in mixed] == [(20, 64), (45, 11)]
    assert all(np.isfinite(m).all() and (m > 0).all() for m in mixed)


def test_runs_at_the_model_resolution_and_resizes_back(model) -> None:
    # A frame of exactly the model's input size is not resampled: same as calling the network.
    img = _images(1, 16, 48)[0]
    with torch.no_grad():
        direct = model.eval()(torch.from_numpy(img).permute(2, 0, 1)[None].float() / 255.0)[
            0
        ].numpy()
    np.testing.assert_allclose(predict(model, img), direct, rtol=1e-5, atol=1e-5)
    # A larger frame: antialiased bilinear down to 16×48, the network, bilinear back up.
    big = _images(1, 40, 100, seed=9)[0]
    small = torch.nn.functional.interpolate(
        torch.from_numpy(big).permute(2, 0, 1)[None].float() / 255.0,
        size=(16, 48),
        mode="bilinear",
        align_corners=False,
        antialias=True,
    )
    with torch.no_grad():
        low = model(small)[:, None]
    up = torch.nn.functional.interpolate(low, size=(40, 100), mode="bilinear", align_corners=False)[
        0, 0
    ].numpy()
    np.testing.assert_allclose(predict(model, big), up, rtol=1e-5, atol=1e-5)


def test_batch_size_does_not_change_results(model) -> None:
    imgs = _images(5, 20, 60, seed=3)
    a = predict(model, imgs, batch_size=1)
    b = predict(model, imgs, batch_size=4)
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-5)


def test_no_grad_and_mode_restored(model) -> None:
    model.train()
    predict(model, _images(1, 16, 48)[0])
    assert model.training
    assert all(p.grad is None for p in model.parameters())


def test_bad_images(model) -> None:
    with pytest.raises(RsdInputError, match="images"):
        predict(model, np.zeros((4, 4), np.uint8))
    with pytest.raises(RsdInputError, match=r"images\[1\]: expected dtype kind"):
        predict(model, [np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4, 3), np.float32)])
    with pytest.raises(RsdInputError, match="batch_size"):
        predict(model, np.zeros((4, 4, 3), np.uint8), batch_size=0)
