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

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from rsd._validate import RsdInputError, check_choice, check_range
from rsd.student.losses import LOSSES
from rsd.student.model import StudentConfig

__all__ = ["PRESETS", "TrainConfig", "get_preset"]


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
        Keep the newest this many ``checkpoints/epoch_NNN.pt`` (0 = all); ``last.pt`` always.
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

    def __post_init__(self) -> None:
        check_range(self.epochs, name="epochs", low=1)
        check_range(self.batch_size, name="batch_size", low=1)
        check_range(self.lr, name="lr", low=0.0, low_open=True)
        check_range(self.weight_decay, name="weight_decay", low=0.0)
        check_range(self.warmup_fraction, name="warmup_fraction", low=0.0, high=1.0, high_open=True)
        check_range(self.min_lr_ratio, name="min_lr_ratio", low=0.0, high=1.0)
        check_choice(self.loss, LOSSES, name="loss")
        check_range(self.flip_prob, name="flip_prob", low=0.0, high=1.0)
        check_range(self.grad_clip, name="grad_clip", low=0.0)
        if self.max_frames is not None:
            check_range(self.max_frames, name="max_frames", low=1)
        check_range(self.keep_checkpoints, name="keep_checkpoints", low=0)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str | None = None) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error naming ``source``."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            prefix = f"{source}: " if source else ""
            raise RsdInputError(f"{prefix}training config: unknown keys {unknown}; known: {', '.join(sorted(known))}")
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


#: name -> preset; see the module docstring for the table.
PRESETS: dict[str, TrainConfig] = {
    "quick": TrainConfig(),
    "standard": TrainConfig(
        model=StudentConfig(input_height=192, input_width=640),
        epochs=30, batch_size=16, lr=1e-3, max_frames=None, keep_checkpoints=3,
    ),
    "paper": TrainConfig(
        model=StudentConfig(input_height=196, input_width=644),
        epochs=120, batch_size=32, lr=5e-6, max_frames=None, keep_checkpoints=3,
    ),
}


def get_preset(name: str) -> TrainConfig:
    """The preset registered as ``name``; an unknown name lists the known ones."""
    check_choice(name, PRESETS, name="preset")
    return PRESETS[name]
