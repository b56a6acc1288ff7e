"""Training precision: bf16 mixed precision trains, records itself and resumes exactly; the layout
helpers it needs leave a float32 student's numbers unchanged."""

from __future__ import annotations

import json
import warnings

import pytest
import torch
import torch.nn.functional as F

from rsd._validate import RsdInputError
from rsd.student import TrainConfig, build_student, train
from rsd.student import model as model_module
from rsd.student.precision import SlowPrecisionWarning, mixed_precision, native_bf16
from tests.student.conftest import TINY_MODEL, as_samples, tiny_config

THREADS = 1


def _weights(model: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def test_precision_is_validated_and_defaults_to_fp32() -> None:
    assert TrainConfig().precision == "fp32"
    with pytest.raises(RsdInputError, match="precision: expected one of fp32, bf16, got 'fp16'"):
        TrainConfig(precision="fp16")
    old = TrainConfig().to_dict()
    del old["precision"]  # a config.json written before the field existed
    assert TrainConfig.from_dict(old).precision == "fp32"


def test_group_norm_runs_bf16_channels_last_in_the_contiguous_layout() -> None:
    torch.manual_seed(0)
    norm = model_module._GroupNorm(4, 16)
    torch.nn.init.normal_(norm.weight)
    torch.nn.init.normal_(norm.bias)
    x = torch.randn(2, 16, 6, 10)
    # float32 (any layout): exactly nn.GroupNorm
    cl = x.contiguous(memory_format=torch.channels_last)
    plain = F.group_norm(cl, 4, norm.weight, norm.bias, norm.eps)
    assert torch.equal(norm(cl), plain)
    # bfloat16 channels-last: the contiguous computation, handed back channels-last
    xb = cl.to(torch.bfloat16)
    out = norm(xb)
    assert out.dtype == torch.bfloat16
    assert out.is_contiguous(memory_format=torch.channels_last)
    expected = F.group_norm(xb.contiguous(), 4, norm.weight, norm.bias, norm.eps)
    assert torch.equal(out, expected)


def test_dense_gradient_copy_changes_no_gradient(monkeypatch: pytest.MonkeyPatch) -> None:
    gen = torch.Generator().manual_seed(3)
    rgb = torch.rand(2, 3, 32, 96, generator=gen)

    def grads() -> dict[str, torch.Tensor]:
        model = build_student(TINY_MODEL, seed=0)
        model(rgb).log().mean().backward()
        return {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}

    with_copy = grads()
    monkeypatch.setattr(model_module._DenseGrad, "apply", staticmethod(lambda x: x))
    without = grads()
    assert with_copy.keys() == without.keys()
    assert all(torch.equal(with_copy[k], without[k]) for k in with_copy)


@pytest.mark.skipif(not native_bf16(torch.device("cpu")), reason="no bfloat16 hardware")
def test_bf16_trains_records_itself_and_resumes_exactly(tmp_path, train_frames: list) -> None:
    samples = as_samples(train_frames[:16])
    config = tiny_config(epochs=4, precision="bf16")
    full = train(samples, tmp_path / "full", config=config, threads=THREADS)
    losses = [r["loss"] for r in full.history]
    assert losses[-1] < losses[0]
    assert all(v.dtype == torch.float32 for v in full.model.state_dict().values())
    stored = json.loads((tmp_path / "full" / "config.json").read_text())
    assert stored["train"]["precision"] == "bf16"
    # not the float32 student: the forward ran in bfloat16
    fp32 = train(samples, tmp_path / "fp32", config=tiny_config(epochs=4), threads=THREADS)
    assert [r["loss"] for r in fp32.history] != losses

    def stop_after_two(epoch: int, record: dict) -> None:
        if epoch == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(samples, tmp_path / "cut", config=config, threads=THREADS,
              on_epoch_end=stop_after_two)  # fmt: skip
    resumed = train(samples, tmp_path / "cut", resume=True, threads=THREADS)
    wf, wr = _weights(full.model), _weights(resumed.model)
    assert all(torch.equal(wf[k], wr[k]) for k in wf)
    # the precision is a setting of the run: resuming at another one is refused
    with pytest.raises(RsdInputError, match="precision"):
        train(samples, tmp_path / "cut", config=tiny_config(epochs=4), resume=True)


def test_checkpoint_written_before_the_precision_field_resumes(
    tmp_path, train_frames: list
) -> None:
    samples = as_samples(train_frames[:8])
    config = tiny_config(epochs=2)

    def stop_after_one(epoch: int, record: dict) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(samples, tmp_path / "run", config=config, threads=THREADS,
              on_epoch_end=stop_after_one)  # fmt: skip
    last = tmp_path / "run" / "last.pt"
    state = torch.load(last, map_location="cpu", weights_only=True)
    del state["train_config"]["precision"]
    torch.save(state, last)
    meta = json.loads((tmp_path / "run" / "config.json").read_text())
    del meta["train"]["precision"]
    (tmp_path / "run" / "config.json").write_text(json.dumps(meta))
    resumed = train(samples, tmp_path / "run", resume=True, threads=THREADS)
    assert [r["epoch"] for r in resumed.history] == [1, 2]


def test_bf16_without_hardware_warns(monkeypatch: pytest.MonkeyPatch) -> None:
    from rsd.student import precision

    monkeypatch.setattr(precision, "native_bf16", lambda device: False)
    with pytest.warns(SlowPrecisionWarning, match="no bfloat16 hardware"):
        context = precision.mixed_precision("bf16", torch.device("cpu"))
    assert isinstance(context, torch.autocast)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mixed_precision("fp32", torch.device("cpu"))


def test_autocast_forward_gives_float32_depth() -> None:
    model = build_student(TINY_MODEL, seed=0)
    rgb = torch.rand(2, 3, 32, 96, generator=torch.Generator().manual_seed(0))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        depth = model(rgb)
    assert depth.dtype == torch.float32
    assert torch.isfinite(depth).all()
