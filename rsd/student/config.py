"""Training configuration of the student and its presets (``PRESETS``; :func:`get_preset`).

========  ======  =====  =======  =========  ==========  ====================================
preset    epochs  batch  lr       input      max frames  purpose
========  ======  =====  =======  =========  ==========  ====================================
quick     8       8      2e-3     128×416    100         a CPU run in about a minute
standard  30      16     1e-3     192×640    all         a CPU/GPU run from scratch, hours
paper     120     32     5e-6     196×644    all         the paper's settings (Section 3.3)
========  ======  =====  =======  =========  ==========  ====================================

All use AdamW (weight decay 0.01), a linear warm-up over the first 5 % of the steps and a
cosine decay to 1 % of the learning rate, random horizontal flips with p = 0.5 and the SILog
loss. The paper fine-tunes a pretrained Depth Anything V2 Small with lr 5e-6; a compact network
trained from scratch needs a larger rate, which is why ``quick`` and ``standard`` use one.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from rsd._registry import Registry
from rsd._validate import RsdInputError, check_range

__all__ = [
    "LOSSES",
    "LOSS_NAMES",
    "PRECISIONS",
    "PRESETS",
    "StudentConfig",
    "TrainConfig",
    "get_preset",
]


def _check_keys(cls: type, data: dict[str, Any], what: str, source: str | None) -> None:
    """Unknown keys of a settings dict are an error that names ``source`` and the known keys."""
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        prefix = f"{source}: " if source else ""
        raise RsdInputError(
            f"{prefix}{what}: unknown keys {unknown}; known: {', '.join(sorted(known))}"
        )


#: Registry of the training losses (``name -> loss(pred, label, valid)``). Its entries are lazy
#: ``"module:attr"`` names, so settings are validated here without importing torch (``rsd`` starts
#: fast); :mod:`rsd.student.losses` holds the functions.
LOSSES: Registry[Any] = Registry("loss")
LOSSES.register("silog", "rsd.student.losses:silog_loss", summary="scale-invariant log loss (BTS)")
LOSSES.register("l1", "rsd.student.losses:l1_loss", summary="mean absolute depth error")
LOSSES.register("log_l1", "rsd.student.losses:log_l1_loss", summary="mean absolute log-depth error")
LOSSES.register(
    "berhu", "rsd.student.losses:berhu_loss", summary="reverse Huber (Laina et al. 2016)"
)
#: Names of the training losses, in registration order.
LOSS_NAMES = LOSSES.names()

#: The training precisions (:attr:`TrainConfig.precision`).
PRECISIONS = ("fp32", "bf16")


@dataclass(frozen=True)
class StudentConfig:
    """Architecture of the student network (serialised into every checkpoint).

    Parameters
    ----------
    base_width : int
        Channels after the stem; stage ``i`` has ``min(base_width * width_growth**(i+1), max_width)``.
    levels : int
        Number of downsampling encoder stages after the stem (total stride ``2**(levels + 1)``).
    blocks_per_level : int
        Residual blocks per encoder stage.
    width_growth : int
        Channel multiplier per stage.
    max_width : int
        Channel cap.
    min_depth, max_depth : float
        Bounds of the predicted depth, metres (``0 < min_depth < init_depth < max_depth``).
    init_depth : float
        Depth the untrained network predicts everywhere, metres (sets the head bias).
    input_height, input_width : int
        The resolution the network is trained and run at; :func:`rsd.student.predict` resizes
        frames to it. It does not change the weights' shapes.
    """

    base_width: int = 16
    levels: int = 4
    blocks_per_level: int = 1
    width_growth: int = 2
    max_width: int = 128
    min_depth: float = 0.1
    max_depth: float = 80.0
    init_depth: float = 10.0
    input_height: int = 128
    input_width: int = 416

    def __post_init__(self) -> None:
        check_range(self.base_width, name="base_width", low=1)
        check_range(self.levels, name="levels", low=1, high=8)
        check_range(self.blocks_per_level, name="blocks_per_level", low=0)
        check_range(self.width_growth, name="width_growth", low=1)
        check_range(self.max_width, name="max_width", low=self.base_width)
        check_range(self.min_depth, name="min_depth", low=0.0, low_open=True)
        check_range(self.max_depth, name="max_depth", low=self.min_depth, low_open=True)
        check_range(
            self.init_depth,
            name="init_depth",
            low=self.min_depth,
            high=self.max_depth,
            low_open=True,
            high_open=True,
        )
        check_range(self.input_height, name="input_height", low=1)
        check_range(self.input_width, name="input_width", low=1)

    @property
    def stride(self) -> int:
        """Total downsampling factor; inputs are padded to a multiple of it."""
        return int(2 ** (self.levels + 1))

    @property
    def input_size(self) -> tuple[int, int]:
        """``(height, width)`` the network runs at."""
        return (self.input_height, self.input_width)

    def widths(self) -> list[int]:
        """Channels of the stem and of each encoder stage."""
        return [
            min(self.base_width * self.width_growth**i, self.max_width)
            for i in range(self.levels + 1)
        ]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str | None = None) -> StudentConfig:
        """Build from a dict (a checkpoint's or ``config.json``'s); unknown keys are an error."""
        _check_keys(cls, data, "student config", source)
        return cls(**data)


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run's result (serialised to ``RUN/config.json``).

    Parameters
    ----------
    model : StudentConfig
        Architecture and input resolution.
    epochs, batch_size : int
        Passes over the data and images per step (the last batch of an epoch may be smaller).
    lr : float
        Peak learning rate of AdamW.
    weight_decay : float
        AdamW's decoupled weight decay.
    warmup_fraction : float
        Share of all steps with a linear warm-up from ``lr / warmup_steps`` to ``lr``.
    min_lr_ratio : float
        The cosine decay ends at ``lr * min_lr_ratio``.
    loss : str
        A name in :data:`rsd.student.losses.LOSSES`.
    flip_prob : float
        Probability of a horizontal flip of each training image per epoch.
    grad_clip : float
        Maximum global gradient norm (0 = no clipping).
    seed : int
        Seeds weight initialisation, shuffling and flips.
    max_frames : int, optional
        Use at most this many training frames, evenly spaced over the source (None = all).
    keep_checkpoints : int
        Keep the newest this many ``checkpoints/epoch_NNN.pt`` (0 = none); ``last.pt`` and
        ``best.pt`` (lowest epoch loss) always.
    precision : str
        ``"fp32"``: every training step in float32. ``"bf16"``: mixed precision, the forward
        pass under a bfloat16 autocast (convolutions in bfloat16; the head, the depth mapping,
        the loss, the weights and AdamW's state in float32); prediction is float32 either way.
        bf16 needs bfloat16 hardware (x86 AVX512-BF16/AMX, a CUDA GPU with bf16): elsewhere
        training warns and is slower than fp32. Measured on an AMX CPU only: 1.85-1.95x fp32's
        images/s when the threads fit the free cores, slower when they do not. docs/student.md
        (Precision) has the speed and why it is not the default (it failed the acceptance set
        for it on ``paper-cpu``).
    """

    model: StudentConfig = field(default_factory=StudentConfig)
    epochs: int = 8
    batch_size: int = 8
    lr: float = 2e-3
    weight_decay: float = 0.01
    warmup_fraction: float = 0.05
    min_lr_ratio: float = 0.01
    loss: str = "silog"
    flip_prob: float = 0.5
    grad_clip: float = 1.0
    seed: int = 0
    max_frames: int | None = 100
    keep_checkpoints: int = 0
    precision: str = "fp32"

    def __post_init__(self) -> None:
        check_range(self.epochs, name="epochs", low=1)
        check_range(self.batch_size, name="batch_size", low=1)
        check_range(self.lr, name="lr", low=0.0, low_open=True)
        check_range(self.weight_decay, name="weight_decay", low=0.0)
        check_range(self.warmup_fraction, name="warmup_fraction", low=0.0, high=1.0, high_open=True)
        check_range(self.min_lr_ratio, name="min_lr_ratio", low=0.0, high=1.0)
        LOSSES.check(self.loss, where="loss: ")
        check_range(self.flip_prob, name="flip_prob", low=0.0, high=1.0)
        check_range(self.grad_clip, name="grad_clip", low=0.0)
        if self.max_frames is not None:
            check_range(self.max_frames, name="max_frames", low=1)
        check_range(self.keep_checkpoints, name="keep_checkpoints", low=0)
        if self.precision not in PRECISIONS:
            raise RsdInputError(
                f"precision: expected one of {', '.join(PRECISIONS)}, got {self.precision!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str | None = None) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error naming ``source``."""
        _check_keys(cls, data, "training config", source)
        values = dict(data)
        values["model"] = StudentConfig.from_dict(dict(values.get("model", {})), source=source)
        return cls(**values)

    def with_overrides(self, **overrides: Any) -> TrainConfig:
        """A copy with the given fields replaced (``None`` values are ignored).

        ``input_size=(h, w)`` sets the model's input resolution.
        """
        values = {k: v for k, v in overrides.items() if v is not None}
        model = self.model
        if "input_size" in values:
            h, w = values.pop("input_size")
            model = replace(model, input_height=int(h), input_width=int(w))
        return replace(self, model=model, **values)


def read_run_config(run_dir: Path) -> TrainConfig | None:
    """The training settings a run folder's ``config.json`` holds (None: no such file)."""
    path = run_dir / "config.json"
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise RsdInputError(f"{path}: not readable JSON: {exc}") from exc
    if not isinstance(data, dict) or "train" not in data:
        raise RsdInputError(f"{path}: expected a student run config with a 'train' field")
    return TrainConfig.from_dict(data["train"], source=str(path))


def config_diff(a: TrainConfig, b: TrainConfig) -> str:
    """The fields in which ``a`` (stored) and ``b`` (given) differ, for an error message."""
    da, db = a.to_dict(), b.to_dict()
    da.update({f"model.{k}": v for k, v in da.pop("model").items()})
    db.update({f"model.{k}": v for k, v in db.pop("model").items()})
    return "; ".join(f"{k}: stored {da[k]!r}, given {db[k]!r}" for k in da if da[k] != db[k])


def checkpoint_train_config(stored: Any, path: Path) -> TrainConfig | None:
    """A checkpoint's training settings (keys added since it was written take their defaults)."""
    if not isinstance(stored, dict):
        return None
    try:
        return TrainConfig.from_dict(stored, source=str(path))
    except (RsdInputError, TypeError):
        return None


#: name -> preset; see the module docstring for the table.
PRESETS: Registry[TrainConfig] = Registry("student preset")
PRESETS.register("quick", TrainConfig(), summary="a CPU run in about a minute")
PRESETS.register(
    "standard",
    TrainConfig(
        model=StudentConfig(input_height=192, input_width=640),
        epochs=30, batch_size=16, lr=1e-3, max_frames=None, keep_checkpoints=3,
    ),
    summary="a CPU/GPU run from scratch, hours",
)  # fmt: skip
PRESETS.register(
    "paper",
    TrainConfig(
        model=StudentConfig(input_height=196, input_width=644),
        epochs=120, batch_size=32, lr=5e-6, max_frames=None, keep_checkpoints=3,
    ),
    summary="the paper's settings (Section 3.3)",
)  # fmt: skip


def get_preset(name: str) -> TrainConfig:
    """The preset registered as ``name``; an unknown name lists the known ones."""
    return PRESETS[name]
