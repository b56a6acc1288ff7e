"""AdamW for the student, computed as ``torch.optim.AdamW`` computes it, without ``torch.optim``.

Why not ``torch.optim.AdamW`` itself: constructing any ``torch.optim`` optimizer imports torch's
compiler stack (``torch._dynamo``, through the ``_disable_dynamo`` wrappers of
``Optimizer.add_param_group``, ``step`` and ``state_dict``): 1.35–1.6 s of CPU in every process
that trains a student (each suite worker, each ``rsd student train``), for a compiler the student
never uses. The update below is the one of torch's single-tensor AdamW path (the path it takes
for CPU tensors, ``foreach`` and ``fused`` unset), operation for operation, so the parameters are
the same to the bit (tested against ``torch.optim.AdamW`` over many steps, with weight decay and
a changing learning rate). Its :meth:`AdamW.state_dict` has ``torch.optim.AdamW``'s layout, so
training states written by either load into either.

Loshchilov & Hutter, "Decoupled Weight Decay Regularization", ICLR 2019; Kingma & Ba, "Adam: A
Method for Stochastic Optimization", ICLR 2015. For a parameter ``θ`` with gradient ``g`` at step
``t`` (learning rate ``η``, weight decay ``λ``)::

    θ ← θ·(1 − η·λ)
    m ← m + (1 − β₁)·(g − m)            (torch's lerp)
    v ← β₂·v + (1 − β₂)·g²
    θ ← θ − η/(1 − β₁ᵗ) · m / (sqrt(v)/sqrt(1 − β₂ᵗ) + ε)
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import torch

__all__ = ["AdamW"]

#: ``torch.optim.AdamW``'s group options besides lr, betas, eps and weight decay, with the values
#: this update implements (stored in the state dict so that torch's optimizer loads it as is).
_FIXED_OPTIONS: dict[str, Any] = {
    "amsgrad": False,
    "maximize": False,
    "foreach": None,
    "capturable": False,
    "differentiable": False,
    "fused": None,
    "decoupled_weight_decay": True,
}


class AdamW:
    """AdamW over one group of parameters (module docstring); ``param_groups[0]["lr"]`` is the
    learning rate a schedule sets.

    Parameters
    ----------
    params : iterable of torch.nn.Parameter
    lr : float
    betas : (float, float), default (0.9, 0.999)
    eps : float, default 1e-8
    weight_decay : float, default 0.01
    """

    def __init__(
        self,
        params: Iterable[torch.nn.Parameter],
        *,
        lr: float,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
        weight_decay: float = 0.01,
    ) -> None:
        self.params = list(params)
        if not self.params:
            raise ValueError("AdamW: empty parameter list")
        self.param_groups = [
            {"lr": lr, "betas": tuple(betas), "eps": eps, "weight_decay": weight_decay,
             **_FIXED_OPTIONS}
        ]  # fmt: skip
        # per parameter: step (float32 CPU tensor, as torch keeps it), first and second moments
        self.state: list[dict[str, torch.Tensor]] = [{} for _ in self.params]

    def zero_grad(self) -> None:
        """Drop every gradient (``set_to_none=True``)."""
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self) -> None:
        """One update of every parameter that has a gradient."""
        group = self.param_groups[0]
        lr, (beta1, beta2) = group["lr"], group["betas"]
        eps, weight_decay = group["eps"], group["weight_decay"]
        for p, state in zip(self.params, self.state, strict=True):
            grad = p.grad
            if grad is None:
                continue
            if not state:
                state["step"] = torch.tensor(0.0, dtype=torch.float32)
                state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            step_t, exp_avg, exp_avg_sq = state["step"], state["exp_avg"], state["exp_avg_sq"]
            step_t += 1
            if weight_decay != 0:
                p.mul_(1 - lr * weight_decay)
            exp_avg.lerp_(grad, 1 - beta1)
            exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
            step = step_t.item()
            bias_correction1 = 1 - beta1**step
            bias_correction2 = 1 - beta2**step
            step_size = lr / bias_correction1
            denom = (exp_avg_sq.sqrt() / bias_correction2**0.5).add_(eps)
            p.addcdiv_(exp_avg, denom, value=-step_size)

    def state_dict(self) -> dict[str, Any]:
        """``torch.optim.AdamW.state_dict()``'s layout: states by parameter position, one group."""
        return {
            "state": {i: dict(s) for i, s in enumerate(self.state) if s},
            "param_groups": [{**self.param_groups[0], "params": list(range(len(self.params)))}],
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Load a :meth:`state_dict` (or one of ``torch.optim.AdamW`` over the same parameters)."""
        groups = state_dict["param_groups"]
        if len(groups) != 1 or len(groups[0]["params"]) != len(self.params):
            raise ValueError(
                f"AdamW.load_state_dict: expected one group of {len(self.params)} parameters, "
                f"got {[len(g['params']) for g in groups]}"
            )
        positions = {pid: i for i, pid in enumerate(groups[0]["params"])}
        self.param_groups[0].update({k: v for k, v in groups[0].items() if k != "params"})
        self.param_groups[0]["betas"] = tuple(self.param_groups[0]["betas"])
        self.state = [{} for _ in self.params]
        for pid, saved in state_dict["state"].items():
            p = self.params[positions[pid]]
            self.state[positions[pid]] = {
                "step": saved["step"].detach().to(torch.float32).cpu().clone(),
                "exp_avg": saved["exp_avg"].detach().to(p.device, p.dtype).clone(),
                "exp_avg_sq": saved["exp_avg_sq"].detach().to(p.device, p.dtype).clone(),
            }
