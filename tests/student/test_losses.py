"""Training losses: closed-form values, masking, the registry."""

from __future__ import annotations

import math

import pytest
import torch

from rsd._validate import RsdInputError
from rsd.student import LOSSES, get_loss
from rsd.student.losses import SILOG_LAMBDA


def _label() -> torch.Tensor:
    return torch.linspace(2.0, 40.0, 2 * 6 * 8).reshape(2, 6, 8)


def test_silog_of_a_global_scale_error() -> None:
    # pred = c·label: g = log c everywhere, so L = sqrt((1 - λ) log² c).
    label = _label()
    loss = get_loss("silog")(1.5 * label, label, label > 0)
    expected = math.sqrt((1 - SILOG_LAMBDA) * math.log(1.5) ** 2 + 1e-6)
    assert loss.item() == pytest.approx(expected, rel=1e-5)


def test_silog_hand_computed() -> None:
    label = torch.tensor([[[1.0, 2.0, 4.0, 0.0]]])
    pred = torch.tensor([[[1.0, 4.0, 2.0, 99.0]]])
    g = torch.tensor([0.0, math.log(2.0), -math.log(2.0)])
    expected = math.sqrt(float((g * g).mean()) - SILOG_LAMBDA * float(g.mean()) ** 2 + 1e-6)
    assert get_loss("silog")(pred, label, label > 0).item() == pytest.approx(expected, rel=1e-6)


def test_l1_log_l1_and_berhu_known_values() -> None:
    label = torch.tensor([[[1.0, 2.0, 4.0, 0.0]]])
    pred = torch.tensor([[[2.0, 2.0, 1.0, 50.0]]])
    valid = label > 0
    assert get_loss("l1")(pred, label, valid).item() == pytest.approx((1 + 0 + 3) / 3)
    assert get_loss("log_l1")(pred, label, valid).item() == pytest.approx(
        (math.log(2) + 0 + math.log(4)) / 3
    )
    # berHu with c = 0.2·max r = 0.6: r=1 -> (1 + 0.36)/1.2, r=0 -> 0, r=3 -> (9 + 0.36)/1.2.
    expected = ((1 + 0.36) / 1.2 + 0 + (9 + 0.36) / 1.2) / 3
    assert get_loss("berhu")(pred, label, valid).item() == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("name", sorted(LOSSES))
def test_invalid_pixels_do_not_matter(name: str) -> None:
    label = _label()
    label[:, :, :3] = 0.0
    pred = 0.8 * _label() + 1.0
    valid = label > 0
    other = pred.clone()
    other[~valid] = 1e3  # whatever sits on invalid pixels
    loss_fn = get_loss(name)
    a, b = loss_fn(pred, label, valid), loss_fn(other, label, valid)
    assert torch.isfinite(a) and a.item() == pytest.approx(b.item(), rel=1e-6)
    pred.requires_grad_(True)
    loss_fn(pred, label, valid).backward()
    assert pred.grad is not None and (pred.grad[~valid] == 0).all()


@pytest.mark.parametrize("name", sorted(LOSSES))
def test_perfect_prediction_is_minimal(name: str) -> None:
    label = _label()
    perfect = get_loss(name)(label, label, label > 0).item()
    off = get_loss(name)(label * 1.3 + 0.5, label, label > 0).item()
    assert perfect < off
    assert perfect == pytest.approx(0.0, abs=1.1e-3)


def test_images_weigh_the_same() -> None:
    # Image 0 has 1 valid pixel, image 1 has 47: the batch loss is the mean of the two per-image losses.
    label = torch.full((2, 6, 8), 10.0)
    label[0] = 0.0
    label[0, 0, 0] = 10.0
    pred = torch.full_like(label, 12.0)
    pred[1] = 10.0
    assert get_loss("l1")(pred, label, label > 0).item() == pytest.approx((2.0 + 0.0) / 2)


def test_unknown_loss_lists_known() -> None:
    with pytest.raises(RsdInputError, match="silog"):
        get_loss("huber_v9")
