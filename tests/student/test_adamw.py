"""The student's AdamW: torch.optim.AdamW's parameters to the bit, its state-dict layout both
ways, and no import of torch's compiler stack."""

from __future__ import annotations

import subprocess
import sys

import pytest
import torch

from rsd.student._adamw import AdamW
from rsd.student.model import build_student
from tests.student.conftest import TINY_MODEL


def _model_and_batches(seed: int = 0) -> tuple[torch.nn.Module, list[torch.Tensor]]:
    model = build_student(TINY_MODEL, seed=seed)
    gen = torch.Generator().manual_seed(seed)
    batches = [torch.rand(4, 3, 32, 96, generator=gen) for _ in range(3)]
    return model, batches


def _train(model: torch.nn.Module, opt, batches, steps: int, lrs: list[float]) -> None:  # type: ignore[no-untyped-def]
    for i in range(steps):
        opt.param_groups[0]["lr"] = lrs[i % len(lrs)]
        loss = model(batches[i % len(batches)]).square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()


@pytest.mark.parametrize("weight_decay", [0.0, 0.01])
def test_same_parameters_as_torch_adamw(weight_decay: float) -> None:
    lrs = [1e-3, 3e-3, 2e-4]  # a changing rate, as the schedule sets it
    ours, batches = _model_and_batches()
    theirs, _ = _model_and_batches()
    _train(ours, AdamW(ours.parameters(), lr=1e-3, weight_decay=weight_decay), batches, 12, lrs)
    ref = torch.optim.AdamW(theirs.parameters(), lr=1e-3, weight_decay=weight_decay)
    _train(theirs, ref, batches, 12, lrs)
    for (name, a), (_, b) in zip(ours.state_dict().items(), theirs.state_dict().items()):
        assert torch.equal(a, b), name
    # the training moved the weights (the comparison is not of two untouched models)
    start, _ = _model_and_batches()
    assert not torch.equal(next(iter(start.parameters())), next(iter(ours.parameters())))


def test_state_dict_loads_both_ways() -> None:
    lrs = [1e-3]
    ours, batches = _model_and_batches()
    theirs, _ = _model_and_batches()
    opt = AdamW(ours.parameters(), lr=1e-3)
    ref = torch.optim.AdamW(theirs.parameters(), lr=1e-3, weight_decay=0.01)
    _train(ours, opt, batches, 3, lrs)
    _train(theirs, ref, batches, 3, lrs)
    ours_sd, ref_sd = opt.state_dict(), ref.state_dict()
    assert ours_sd["param_groups"] == ref_sd["param_groups"]
    assert ours_sd["state"].keys() == ref_sd["state"].keys()
    # resume each from the other's state: both continue as the uninterrupted torch run
    resumed_ours, _ = _model_and_batches()
    resumed_ours.load_state_dict(theirs.state_dict())
    opt2 = AdamW(resumed_ours.parameters(), lr=1.0)
    opt2.load_state_dict(ref_sd)
    resumed_ref, _ = _model_and_batches()
    resumed_ref.load_state_dict(ours.state_dict())
    ref2 = torch.optim.AdamW(resumed_ref.parameters(), lr=1.0)
    ref2.load_state_dict(ours_sd)
    _train(theirs, ref, batches, 3, lrs)
    _train(resumed_ours, opt2, batches, 3, lrs)
    _train(resumed_ref, ref2, batches, 3, lrs)
    for a, b, c in zip(theirs.parameters(), resumed_ours.parameters(), resumed_ref.parameters()):
        assert torch.equal(a, b) and torch.equal(a, c)


def test_load_state_dict_of_other_parameters_is_refused() -> None:
    model, _ = _model_and_batches()
    opt = AdamW(model.parameters(), lr=1e-3)
    other = AdamW([torch.nn.Parameter(torch.zeros(2))], lr=1e-3)
    with pytest.raises(ValueError, match="expected one group of 1 parameters"):
        other.load_state_dict(opt.state_dict())


def test_training_does_not_import_torch_dynamo() -> None:
    code = (
        "import sys, torch\n"
        "from rsd.student._adamw import AdamW\n"
        "p = torch.nn.Parameter(torch.ones(3)); opt = AdamW([p], lr=0.1)\n"
        "p.square().sum().backward(); opt.step(); opt.state_dict()\n"
        "print('torch._dynamo' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
