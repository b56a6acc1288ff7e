"""Teacher ``transformers``: Depth Anything V1/V2 or any depth-estimation model transformers loads.

Models load from a local folder (``save_pretrained`` output) or from the local Hugging Face cache
only: rsd passes ``local_files_only=True`` and sets ``HF_HUB_OFFLINE=1``, so nothing is downloaded
at run time. Preprocessing is rsd's own (Pillow bicubic resize + ImageNet normalisation), driven
by the model's ``preprocessor_config.json`` when present, because transformers 5's
``DPTImageProcessor`` needs torchvision, which rsd does not install. The resize follows DPT's
rule: both sides scale by whichever of ``size/H``, ``size/W`` is closer to 1, then round to a
multiple of ``ensure_multiple_of`` (14 for ViT-14 backbones).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from rsd._validate import RsdInputError, check_choice, check_range
from rsd.teachers.base import TeacherFrame, TeacherOutput

__all__ = ["TransformersTeacher", "preprocess"]

_MEAN = (0.485, 0.456, 0.406)
_STD = (0.229, 0.224, 0.225)


def _resized_size(h: int, w: int, size: int, multiple: int) -> tuple[int, int]:
    sh, sw = size / h, size / w
    s = sw if abs(1 - sw) < abs(1 - sh) else sh

    def snap(x: float) -> int:
        return max(multiple, int(round(x / multiple) * multiple))

    return snap(h * s), snap(w * s)


def preprocess(
    rgb: NDArray[np.uint8],
    *,
    size: int = 518,
    multiple: int = 14,
    mean: Sequence[float] = _MEAN,
    std: Sequence[float] = _STD,
) -> NDArray[np.float32]:
    """RGB (H, W, 3) uint8 → normalised (3, h, w) float32 network input (see module docstring)."""
    h, w = rgb.shape[:2]
    nh, nw = _resized_size(h, w, size, multiple)
    img = Image.fromarray(np.asarray(rgb, dtype=np.uint8)).resize(
        (nw, nh), Image.Resampling.BICUBIC
    )
    scaled = np.asarray(img, dtype=np.float32) / np.float32(255.0)
    normalised = (scaled - np.asarray(mean, dtype=np.float32)) / np.asarray(std, dtype=np.float32)
    return np.ascontiguousarray(normalised.transpose(2, 0, 1), dtype=np.float32)


class TransformersTeacher:
    """A transformers depth-estimation model as a teacher.

    Parameters
    ----------
    model : str or path
        A local folder, or a model id already in the local Hugging Face cache
        (e.g. ``depth-anything/Depth-Anything-V2-Large-hf``).
    output : {"auto", "relative", "metric"}
        ``"auto"`` reads the config's ``depth_estimation_type`` (relative when absent). Relative
        output is taken as affine in disparity (Depth Anything's convention).
    device : {"auto", "cpu", "cuda"}
    batch_size : int
        Frames per forward pass (frames of one size are batched together).
    input_size : int, optional
        Network input size; default from the preprocessor config, else 518.
    cache_dir : path, optional
        Hugging Face cache to look in (default: the usual HF_HOME / HF_HUB_CACHE).
    """

    name = "transformers"
    #: Frame inputs the teacher reads.
    needs: tuple[str, ...] = ("rgb",)

    def __init__(
        self,
        model: str | Path,
        *,
        output: Literal["auto", "relative", "metric"] = "auto",
        device: str = "auto",
        batch_size: int = 4,
        input_size: int | None = None,
        cache_dir: str | Path | None = None,
    ) -> None:
        check_choice(output, ("auto", "relative", "metric"), name="output")
        check_choice(device, ("auto", "cpu", "cuda"), name="device")
        check_range(batch_size, name="batch_size", low=1)
        os.environ.setdefault("HF_HUB_OFFLINE", "1")
        import torch
        from transformers import AutoConfig, AutoModelForDepthEstimation

        self.model_name = str(model)
        try:
            config = AutoConfig.from_pretrained(
                self.model_name, local_files_only=True, cache_dir=cache_dir
            )
            net = AutoModelForDepthEstimation.from_pretrained(
                self.model_name, local_files_only=True, cache_dir=cache_dir
            )
        except (OSError, ValueError) as exc:
            raise RsdInputError(
                f"transformers teacher: model {self.model_name!r} is neither a local folder nor in the local "
                "Hugging Face cache, and rsd never downloads at run time. Provide it: on a connected machine run "
                f"`huggingface-cli download {self.model_name} --local-dir DIR` (or `save_pretrained(DIR)`), copy DIR "
                "here and pass its path as the model; or fill the cache (HF_HOME) and copy it here."
                f" ({type(exc).__name__}: {exc})"
            ) from exc
        if device == "auto":
            device = "cuda" if torch.cuda.is_available() else "cpu"
        if device == "cuda" and not torch.cuda.is_available():
            raise RsdInputError("transformers teacher: device='cuda' but torch sees no CUDA device")
        self.device = device
        self.net = net.to(device).eval()
        declared = getattr(config, "depth_estimation_type", None)
        resolved = (declared or "relative") if output == "auto" else output
        self.kind: Literal["metric", "relative"] = "metric" if resolved == "metric" else "relative"
        self.space: Literal["depth", "disparity"] = (
            "depth" if self.kind == "metric" else "disparity"
        )
        self.batch_size = batch_size
        pre = self._preprocessor_config()
        size_cfg = pre.get("size", {})
        default_size = size_cfg.get("height", 518) if isinstance(size_cfg, dict) else int(size_cfg)
        self.input_size = int(input_size or default_size)
        self.multiple = int(pre.get("ensure_multiple_of", 14) or 1)
        self.mean = tuple(pre.get("image_mean", _MEAN))
        self.std = tuple(pre.get("image_std", _STD))

    def _preprocessor_config(self) -> dict[str, Any]:
        path = Path(self.model_name) / "preprocessor_config.json"
        if path.is_file():
            data = json.loads(path.read_text())
            return data if isinstance(data, dict) else {}
        return {}

    def params(self) -> dict[str, Any]:
        return {
            "teacher": self.name,
            "model": self.model_name,
            "kind": self.kind,
            "space": self.space,
            "device": self.device,
            "batch_size": self.batch_size,
            "input_size": self.input_size,
            "ensure_multiple_of": self.multiple,
        }

    def predict(self, frame: TeacherFrame, *, seed: int = 0) -> TeacherOutput:
        return self.predict_batch([frame], seed=seed)[0]

    def predict_batch(
        self, frames: Sequence[TeacherFrame], *, seed: int = 0
    ) -> list[TeacherOutput]:
        import torch

        for f in frames:
            if f.rgb is None:
                raise RsdInputError(f"transformers teacher: frame {f.name!r} has no RGB image")
        results: list[TeacherOutput | None] = [None] * len(frames)
        by_size: dict[tuple[int, int], list[int]] = {}
        for i, f in enumerate(frames):
            assert f.rgb is not None
            by_size.setdefault((f.rgb.shape[0], f.rgb.shape[1]), []).append(i)
        for (h, w), idx in by_size.items():
            for start in range(0, len(idx), self.batch_size):
                chunk = idx[start : start + self.batch_size]
                batch = np.stack(
                    [
                        preprocess(
                            frames[i].rgb,  # type: ignore[arg-type]
                            size=self.input_size,
                            multiple=self.multiple,
                            mean=self.mean,
                            std=self.std,
                        )
                        for i in chunk
                    ]
                )
                with torch.inference_mode():
                    out = self.net(
                        pixel_values=torch.from_numpy(batch).to(self.device)
                    ).predicted_depth
                    out = torch.nn.functional.interpolate(
                        out[:, None].float(), size=(h, w), mode="bilinear", align_corners=False
                    )[:, 0]
                preds = out.cpu().numpy().astype(np.float32)
                for j, i in enumerate(chunk):
                    results[i] = TeacherOutput(
                        preds[j],
                        self.kind,
                        self.space,
                        info={"frame": frames[i].name, "model": self.model_name},
                    )
        return [r for r in results if r is not None]
