"""The compact student: a U-Net-style encoder–decoder for metric depth, in plain torch.

Architecture (defaults in :class:`StudentConfig`)
-------------------------------------------------
* **Stem**: 3×3 convolution, stride 2, to ``base_width`` channels (half resolution).
* **Encoder**: ``levels`` stages; each halves the resolution with a strided 3×3 convolution and
  widens by ``width_growth`` (capped at ``max_width``), followed by ``blocks_per_level`` residual
  blocks (two 3×3 convolutions, GroupNorm, SiLU). Total stride ``2**(levels + 1)``.
* **Decoder**: per stage, bilinear ×2 upsampling, concatenation with the encoder feature of the
  same resolution (skip connection), and one 3×3 convolution block; it ends at half resolution.
* **Head**: a 3×3 convolution to one channel ``x``, bilinearly upsampled to the input size, mapped
  to a depth bounded in ``[min_depth, max_depth]`` through log space::

      depth = exp(log(min_depth) + (log(max_depth) - log(min_depth)) * sigmoid(x))

  so the output is always positive and finite; the head bias starts at ``init_depth``.

GroupNorm (not BatchNorm) keeps the output independent of the batch composition, so training is
reproducible and prediction is the same for any batch size. Weights and activations are kept
channels-last (NHWC), the layout oneDNN's CPU convolutions run fastest in: the same function up
to float rounding, and on the 2-vCPU machine 1.19x the images/s of a ``standard`` training step
at 4 threads (bench/perf_student_layout.py, two runs of six pairs: 95 % intervals 1.13-1.25 and
1.04-1.38; docs/student.md). Any input size works: the input is
padded (edge replication) to a multiple of the stride and the output is cropped back.

Under a bfloat16 autocast (``TrainConfig.precision = "bf16"``) the head and the depth mapping
stay float32, GroupNorm runs contiguous (:class:`_GroupNorm`) and the decoder's upsampling gets a
dense gradient (:class:`_DenseGrad`): together 1.85-1.95x the float32 images/s on the AMX machine
(docs/student.md#precision-trainconfigprecision---precision-student-paramsprecision); a float32
student computes the same numbers with or without them.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from rsd.student.config import StudentConfig

__all__ = [
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "StudentConfig",
    "StudentNet",
    "architecture_fingerprint",
    "build_student",
    "count_parameters",
]

#: Per-channel normalisation of RGB in [0, 1] (the usual ImageNet statistics).
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class _GroupNorm(nn.GroupNorm):
    """GroupNorm that runs a bfloat16 input (a mixed-precision forward) in the contiguous layout.

    torch's CPU GroupNorm on channels-last bfloat16 is slow: 178 ms backward against 25 ms
    contiguous for one (16, 16, 96, 320) activation (torch 2.13, one thread). Two layout copies
    cost less. float32 input takes the plain path (channels-last float32 is faster as it is), so
    a float32 student is computed exactly as before; so is any input off the CPU (not measured
    there). The parameters are nn.GroupNorm's.
    """

    def forward(self, x: Tensor) -> Tensor:
        if x.dtype != torch.bfloat16 or x.device.type != "cpu" or x.is_contiguous():
            return super().forward(x)
        y = F.group_norm(x.contiguous(), self.num_groups, self.weight, self.bias, self.eps)
        return y.contiguous(memory_format=torch.channels_last)


class _DenseGrad(torch.autograd.Function):
    """The identity, whose backward hands on its gradient as a dense channels-last tensor.

    A decoder stage's upsampled feature is concatenated with its skip, so its gradient arrives as
    a channel slice of the concatenation's: not dense, which sends torch's bilinear-upsampling
    backward to a slow generic loop (174 ms against about 20 ms dense, for (16, 32, 96, 320)). A
    copy makes it dense: the same values, and the same weights to the bit (tested).
    """

    @staticmethod
    def forward(ctx: object, x: Tensor) -> Tensor:
        return x.view_as(x)

    @staticmethod
    def backward(ctx: object, grad: Tensor) -> Tensor:
        return grad.contiguous(memory_format=torch.channels_last)


def _groups(channels: int) -> int:
    # The largest of 8, 4, 2, 1 dividing the channel count: GroupNorm needs an exact division.
    for g in (8, 4, 2, 1):
        if channels % g == 0:
            return g
    return 1  # pragma: no cover - 1 always divides


# SiLU is not in place: under autograd an in-place SiLU copies its input first (its backward needs
# it), one pass more than writing a new tensor (about 2 % of a ``standard`` training step); the
# same values either way (tested).


class _ConvBlock(nn.Sequential):
    def __init__(self, cin: int, cout: int, *, stride: int = 1) -> None:
        super().__init__(
            nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False),
            _GroupNorm(_groups(cout), cout),
            nn.SiLU(),
        )


class _ResBlock(nn.Module):
    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv1 = _ConvBlock(channels, channels)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1, bias=False)
        self.norm2 = _GroupNorm(_groups(channels), channels)
        self.act = nn.SiLU()

    def forward(self, x: Tensor) -> Tensor:
        return self.act(x + self.norm2(self.conv2(self.conv1(x))))


class StudentNet(nn.Module):
    """Encoder–decoder mapping RGB to metric depth; see the module docstring.

    ``forward(rgb)`` takes ``rgb`` of shape (B, 3, H, W), float in [0, 1], any H and W, and
    returns depth of shape (B, H, W), float32, metres, in ``[min_depth, max_depth]``.
    """

    def __init__(self, config: StudentConfig | None = None) -> None:
        super().__init__()
        self.config = config or StudentConfig()
        widths = self.config.widths()
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        self.stem = _ConvBlock(3, widths[0], stride=2)
        self.down = nn.ModuleList()
        for cin, cout in itertools.pairwise(widths):
            stage: list[nn.Module] = [_ConvBlock(cin, cout, stride=2)]
            stage += [_ResBlock(cout) for _ in range(self.config.blocks_per_level)]
            self.down.append(nn.Sequential(*stage))
        self.up = nn.ModuleList(
            _ConvBlock(cdeep + cskip, cskip)
            for cdeep, cskip in zip(reversed(widths[1:]), reversed(widths[:-1]))
        )
        self.head = nn.Conv2d(widths[0], 1, 3, padding=1)
        self._log_min = math.log(self.config.min_depth)
        self._log_range = math.log(self.config.max_depth) - self._log_min
        # Start at init_depth: sigmoid(bias) = (log init - log min) / (log max - log min).
        frac = (math.log(self.config.init_depth) - self._log_min) / self._log_range
        nn.init.zeros_(self.head.weight)
        assert self.head.bias is not None
        nn.init.constant_(self.head.bias, math.log(frac / (1.0 - frac)))
        #: The layout of the activations (``forward`` converts its input) and of the weights.
        self.memory_format = torch.channels_last
        self.to(memory_format=self.memory_format)  # type: ignore[call-overload]  # torch accepts it; its stubs omit it

    def forward(self, rgb: Tensor) -> Tensor:
        height, width = rgb.shape[-2:]
        stride = self.config.stride
        pad_h = (-height) % stride
        pad_w = (-width) % stride
        x = (rgb - self.get_buffer("mean")) / self.get_buffer("std")
        if pad_h or pad_w:
            x = F.pad(x, (0, pad_w, 0, pad_h), mode="replicate")
        x = x.contiguous(memory_format=self.memory_format)
        skips = [self.stem(x)]
        for stage in self.down:
            skips.append(stage(skips[-1]))
        y = skips.pop()
        for block in self.up:
            skip = skips.pop()
            y = F.interpolate(y, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            y = block(torch.cat([_DenseGrad.apply(y), skip], dim=1))
        # The head and the depth mapping in float32 also under a bfloat16 autocast (mixed-precision
        # training): a bfloat16 logit has 8 significant bits, a depth from it ~0.4 % steps.
        with torch.autocast(device_type=y.device.type, enabled=False):
            logits = F.interpolate(
                self.head(y.float()), size=x.shape[-2:], mode="bilinear", align_corners=False
            )
        log_depth = self._log_min + self._log_range * torch.sigmoid(logits[:, 0, :height, :width])
        return torch.exp(log_depth)


def build_student(config: StudentConfig | None = None, *, seed: int = 0) -> StudentNet:
    """A freshly initialised student; the same ``config`` and ``seed`` give the same weights.

    The global torch RNG is left as it was (initialisation runs under a forked RNG).
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return StudentNet(config)


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


def architecture_fingerprint(model: nn.Module) -> str:
    """SHA-256 (first 16 hex digits) of the class name and every state tensor's name and shape.

    Two models accept each other's weights exactly when their fingerprints match.
    """
    spec = [type(model).__name__] + [
        [name, list(t.shape)] for name, t in sorted(model.state_dict().items())
    ]
    return hashlib.sha256(json.dumps(spec).encode()).hexdigest()[:16]
