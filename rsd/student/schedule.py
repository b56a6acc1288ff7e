"""The student's learning-rate schedule: linear warm-up, then cosine decay (:class:`WarmupCosine`)."""

from __future__ import annotations

import math
from typing import Any, Protocol

__all__ = ["WarmupCosine"]


class _Optimizer(Protocol):
    """What the schedule needs of an optimizer: its parameter groups, each with an ``"lr"``."""

    param_groups: list[dict[str, Any]]


class WarmupCosine:
    r"""Learning-rate factor: linear warm-up, then cosine decay, as a function of the step.

    For step :math:`s` (0-based) of :math:`S` with :math:`W` warm-up steps:
    :math:`f(s) = (s+1)/W` for :math:`s < W`, else
    :math:`f(s) = r + (1-r)\,\tfrac12\,(1 + \cos(\pi\,(s-W)/\max(1, S-W)))`, with
    :math:`r` = ``min_lr_ratio``. Its whole state is the step counter.
    """

    def __init__(
        self,
        optimizer: _Optimizer,
        *,
        total_steps: int,
        warmup_steps: int,
        min_lr_ratio: float,
    ) -> None:
        self.optimizer = optimizer
        self.total_steps = total_steps
        self.warmup_steps = warmup_steps
        self.min_lr_ratio = min_lr_ratio
        self.base_lrs = [float(g["lr"]) for g in optimizer.param_groups]
        self.step_count = 0
        self._apply()

    def factor(self, step: int) -> float:
        if step < self.warmup_steps:
            return (step + 1) / self.warmup_steps
        span = max(1, self.total_steps - self.warmup_steps)
        t = min(1.0, (step - self.warmup_steps) / span)
        return self.min_lr_ratio + (1.0 - self.min_lr_ratio) * 0.5 * (1.0 + math.cos(math.pi * t))

    def _apply(self) -> None:
        f = self.factor(self.step_count)
        for group, base in zip(self.optimizer.param_groups, self.base_lrs):
            group["lr"] = base * f

    def step(self) -> None:
        self.step_count += 1
        self._apply()

    @property
    def lr(self) -> float:
        return float(self.optimizer.param_groups[0]["lr"])

    def state_dict(self) -> dict[str, Any]:
        return {
            "step_count": self.step_count,
            "total_steps": self.total_steps,
            "warmup_steps": self.warmup_steps,
            "min_lr_ratio": self.min_lr_ratio,
            "base_lrs": list(self.base_lrs),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.step_count = int(state["step_count"])
        self.total_steps = int(state["total_steps"])
        self.warmup_steps = int(state["warmup_steps"])
        self.min_lr_ratio = float(state["min_lr_ratio"])
        self.base_lrs = [float(x) for x in state["base_lrs"]]
        self._apply()
