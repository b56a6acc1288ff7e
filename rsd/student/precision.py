"""The training precision of a student: plain float32 or bfloat16 mixed precision.

``TrainConfig.precision`` names it; :func:`mixed_precision` is the autocast context a training
forward runs in, and :func:`native_bf16` whether a device computes bfloat16 in hardware (where it
does not, bf16 training works, emulated and slower than fp32, and says so with a
:class:`SlowPrecisionWarning`). docs/student.md (Precision) has the speed and the evidence on
whether it trains the same students.
"""

from __future__ import annotations

import warnings

import torch

__all__ = ["SlowPrecisionWarning", "mixed_precision", "native_bf16"]


class SlowPrecisionWarning(UserWarning):
    """A training precision the device has no hardware for (it works, slower)."""


def native_bf16(device: torch.device) -> bool:
    """Whether ``device`` computes bfloat16 in hardware (CPU: AVX512-BF16 or AMX; CUDA: bf16 support)."""
    if device.type == "cuda":
        return bool(torch.cuda.is_bf16_supported())
    if device.type == "cpu":
        return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())
    return False


def mixed_precision(precision: str, device: torch.device) -> torch.autocast:
    """The autocast context of a training forward at ``precision`` (disabled for ``"fp32"``).

    ``"bf16"`` on a device without bfloat16 hardware (:func:`native_bf16`) warns once per run:
    it trains, emulated, slower than ``"fp32"``.
    """
    enabled = precision == "bf16"
    if enabled and not native_bf16(device):
        warnings.warn(
            f"student precision 'bf16' on {device}, which has no bfloat16 hardware (AVX512-BF16, "
            "AMX or a CUDA bf16 GPU): training is emulated and slower than precision 'fp32'",
            SlowPrecisionWarning,
            stacklevel=3,
        )
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=enabled)
