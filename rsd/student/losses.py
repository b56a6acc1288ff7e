"""Training losses over valid label pixels, in a registry (``LOSSES``; :func:`get_loss`).

Every loss takes ``pred`` (B, H, W) positive depth, ``label`` (B, H, W) depth with 0 = invalid,
and ``valid`` (B, H, W) bool, and returns a scalar: the per-image loss averaged over the images
of the batch (each image weighs the same, whatever its number of valid pixels). Every image of a
batch must have at least one valid pixel (the dataset guarantees it).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from rsd.student.config import LOSSES

__all__ = ["LOSSES", "LossFn", "berhu_loss", "get_loss", "l1_loss", "log_l1_loss", "silog_loss"]

LossFn = Callable[[Tensor, Tensor, Tensor], Tensor]

#: Variance focus λ of the SILog training loss (BTS, Lee et al. 2019).
SILOG_LAMBDA = 0.85
_EPS = 1e-6


def _per_image_mean(values: Tensor, valid: Tensor) -> Tensor:
    weights = valid.to(values.dtype)
    return (values * weights).flatten(1).sum(1) / weights.flatten(1).sum(1)


def _log_residual(pred: Tensor, label: Tensor, valid: Tensor) -> Tensor:
    # Invalid pixels get log(1) - log(1) = 0 so no NaN reaches the masked sums.
    safe_label = torch.where(valid, label, torch.ones_like(label))
    safe_pred = torch.where(valid, pred, torch.ones_like(pred))
    return torch.log(safe_pred) - torch.log(safe_label)


def silog_loss(pred: Tensor, label: Tensor, valid: Tensor) -> Tensor:
    r"""Scale-invariant log loss (Eigen et al. 2014, with BTS's variance focus λ = 0.85).

    Per image, with :math:`g = \log \hat d - \log d` over the valid pixels:
    :math:`L = \sqrt{\overline{g^2} - \lambda\,\bar g^2 + \epsilon}`. With λ < 1 a share
    :math:`1-\lambda` of the global log-scale error remains, so metric scale is learned.
    """
    g = _log_residual(pred, label, valid)
    mean_sq = _per_image_mean(g * g, valid)
    mean = _per_image_mean(g, valid)
    return torch.sqrt(torch.clamp(mean_sq - SILOG_LAMBDA * mean * mean, min=0.0) + _EPS).mean()


def l1_loss(pred: Tensor, label: Tensor, valid: Tensor) -> Tensor:
    r"""Mean absolute depth error, metres: :math:`L = \overline{|\hat d - d|}` per image."""
    return _per_image_mean(torch.abs(pred - label), valid).mean()


def log_l1_loss(pred: Tensor, label: Tensor, valid: Tensor) -> Tensor:
    r"""Mean absolute log-depth error: :math:`L = \overline{|\log \hat d - \log d|}` per image."""
    return _per_image_mean(torch.abs(_log_residual(pred, label, valid)), valid).mean()


def berhu_loss(pred: Tensor, label: Tensor, valid: Tensor) -> Tensor:
    r"""Reverse Huber (berHu) depth loss (Laina et al. 2016).

    Per image, with :math:`r = |\hat d - d|` and :math:`c = 0.2 \max r` over the valid pixels
    (detached): :math:`B(r) = r` for :math:`r \le c`, :math:`(r^2 + c^2) / (2c)` otherwise.
    """
    r = torch.abs(pred - label) * valid.to(pred.dtype)
    c = (0.2 * r.flatten(1).amax(1)).clamp(min=_EPS).detach().view(-1, 1, 1)
    b = torch.where(r <= c, r, (r * r + c * c) / (2 * c))
    return _per_image_mean(b, valid).mean()


def get_loss(name: str) -> LossFn:
    """The loss registered as ``name`` in :data:`rsd.student.config.LOSSES`; an unknown name lists the known ones.

    A new loss is ``LOSSES.register(name, fn)`` (or a lazy ``"module:attr"``).
    """
    fn: LossFn = LOSSES[name]
    return fn
