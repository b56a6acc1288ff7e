"""Running a trained student on frames of any size."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import nn

from rsd._validate import RsdInputError, check_array, check_range
from rsd.student.data import resize_rgb

__all__ = ["predict"]


def _model_input_size(model: nn.Module) -> tuple[int, int] | None:
    config = getattr(model, "config", None)
    size = getattr(config, "input_size", None)
    return None if size is None else (int(size[0]), int(size[1]))


def predict(
    model: nn.Module,
    images: NDArray[np.uint8] | Sequence[NDArray[np.uint8]],
    *,
    input_size: tuple[int, int] | None = None,
    batch_size: int = 8,
    device: str | torch.device | None = None,
) -> NDArray[np.float32] | list[NDArray[np.float32]]:
    """Metric depth for each image, at the image's own size.

    Each frame is resized (bilinear, antialiased) to the model's input resolution, run through the
    model without gradients in eval mode, and the prediction is resized back to the frame's size
    (bilinear). Frames of different sizes may be mixed; they are batched ``batch_size`` at a time.

    Parameters
    ----------
    model : nn.Module
        Maps (B, 3, h, w) RGB in [0, 1] to (B, h, w) depth, e.g. :class:`StudentNet`.
    images : ndarray of shape (H, W, 3) or (N, H, W, 3), uint8, or a list of (H_i, W_i, 3) uint8
        The frames.
    input_size : (int, int), optional
        Network resolution ``(h, w)``; default ``model.config.input_size``, else each frame's own.
    batch_size : int
        Frames per forward pass.
    device : str or torch.device, optional
        Default: the device of the model's parameters.

    Returns
    -------
    ndarray of shape (H, W) or (N, H, W), float32, metres — for array input — or a list of
    (H_i, W_i) float32 arrays for list input.
    """
    check_range(batch_size, name="batch_size", low=1)
    single = isinstance(images, np.ndarray) and images.ndim == 3
    stacked = isinstance(images, np.ndarray) and images.ndim == 4
    if isinstance(images, np.ndarray) and not (single or stacked):
        raise RsdInputError(
            f"images: expected (H, W, 3) or (N, H, W, 3) uint8, got shape {images.shape}"
        )
    frames = [images] if single else list(images)
    checked = []
    for i, frame in enumerate(frames):
        arr = check_array(frame, name=f"images[{i}]", ndim=3, dtype_kind="u")
        if arr.shape[2] != 3 or arr.dtype != np.uint8:
            raise RsdInputError(
                f"images[{i}]: expected (H, W, 3) uint8, got {arr.shape} {arr.dtype}"
            )
        checked.append(arr)
    size = input_size or _model_input_size(model)
    params = next(model.parameters(), None)
    dev = (
        torch.device(device)
        if device is not None
        else (params.device if params is not None else torch.device("cpu"))
    )
    was_training = model.training
    model.eval()
    outputs: list[NDArray[np.float32]] = [np.empty(0, np.float32)] * len(checked)
    try:
        with torch.no_grad():
            # Group frames by size so each batch is one tensor.
            by_size: dict[tuple[int, int], list[int]] = {}
            for i, arr in enumerate(checked):
                by_size.setdefault((arr.shape[0], arr.shape[1]), []).append(i)
            for (h, w), idx in by_size.items():
                net_size = size or (h, w)
                for start in range(0, len(idx), batch_size):
                    chunk = idx[start : start + batch_size]
                    rgb = torch.from_numpy(np.stack([checked[i] for i in chunk])).permute(
                        0, 3, 1, 2
                    )
                    rgb = resize_rgb(rgb.to(dev, torch.float32) / 255.0, net_size)
                    depth = model(rgb)[:, None]
                    if tuple(depth.shape[-2:]) != (h, w):
                        depth = F.interpolate(
                            depth, size=(h, w), mode="bilinear", align_corners=False
                        )
                    out = depth[:, 0].float().cpu().numpy()
                    for j, i in enumerate(chunk):
                        outputs[i] = out[j]
    finally:
        model.train(was_training)
    if single:
        return outputs[0]
    if stacked:
        return np.stack(outputs)
    return outputs
