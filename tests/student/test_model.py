"""The student network: size, output range, any input size, batch independence, seeding."""

from __future__ import annotations

import pytest
import torch

from rsd._validate import RsdInputError
from rsd.student import (
    StudentConfig,
    StudentNet,
    architecture_fingerprint,
    build_student,
    count_parameters,
)


def test_default_is_compact() -> None:
    # The issue asks for "a few million parameters at most"; the documented count is 1,369,473.
    assert count_parameters(build_student()) == 1_369_473


@pytest.mark.parametrize("size", [(32, 96), (37, 101), (1, 1), (64, 33)])
def test_any_input_size_gives_bounded_positive_depth(size: tuple[int, int]) -> None:
    config = StudentConfig(base_width=8, max_width=16, levels=2)
    model = build_student(config, seed=3).eval()
    with torch.no_grad():
        depth = model(torch.rand(2, 3, *size, generator=torch.Generator().manual_seed(0)))
    assert depth.shape == (2, *size)
    assert torch.isfinite(depth).all()
    assert (depth >= config.min_depth).all() and (depth <= config.max_depth).all()


def test_untrained_output_is_init_depth() -> None:
    config = StudentConfig(base_width=8, max_width=16, levels=2, init_depth=12.5)
    with torch.no_grad():
        depth = build_student(config)(torch.rand(1, 3, 16, 48))
    torch.testing.assert_close(depth, torch.full_like(depth, 12.5), rtol=1e-5, atol=0)


def test_extreme_logits_stay_inside_bounds() -> None:
    config = StudentConfig(base_width=8, max_width=16, levels=2)
    model = build_student(config)
    assert model.head.bias is not None
    with torch.no_grad():
        model.head.bias.fill_(1e4)
        high = model(torch.rand(1, 3, 8, 8))
        model.head.bias.fill_(-1e4)
        low = model(torch.rand(1, 3, 8, 8))
    torch.testing.assert_close(high, torch.full_like(high, 80.0))
    torch.testing.assert_close(low, torch.full_like(low, 0.1))


def test_output_does_not_depend_on_batch_composition() -> None:
    model = build_student(StudentConfig(base_width=8, max_width=16, levels=2), seed=1)
    for p in model.parameters():  # make the weights non-trivial
        p.data.add_(0.05 * torch.randn(p.shape, generator=torch.Generator().manual_seed(p.numel())))
    x = torch.rand(4, 3, 24, 40, generator=torch.Generator().manual_seed(5))
    with torch.no_grad():
        together = model(x)
        alone = torch.cat([model(x[i : i + 1]) for i in range(4)])
    torch.testing.assert_close(together, alone, rtol=1e-5, atol=1e-5)


def test_same_seed_same_weights_and_global_rng_untouched() -> None:
    config = StudentConfig(base_width=8, max_width=16, levels=2)
    state = torch.get_rng_state()
    a, b, c = (
        build_student(config, seed=7),
        build_student(config, seed=7),
        build_student(config, seed=8),
    )
    assert torch.equal(torch.get_rng_state(), state)
    for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.equal(pa, pb), name
    assert any(not torch.equal(pa, pc) for pa, pc in zip(a.parameters(), c.parameters()))


def test_width_and_depth_are_configurable() -> None:
    small = build_student(StudentConfig(base_width=8, levels=2, max_width=32))
    large = build_student(StudentConfig(base_width=32, levels=5, blocks_per_level=2, max_width=256))
    assert count_parameters(small) < 100_000 < 1_000_000 < count_parameters(large)
    assert architecture_fingerprint(small) != architecture_fingerprint(large)
    # The input size is not part of the architecture: same weights shapes, same fingerprint.
    a = StudentNet(StudentConfig(input_height=64, input_width=64))
    b = StudentNet(StudentConfig(input_height=128, input_width=416))
    assert architecture_fingerprint(a) == architecture_fingerprint(b)


def test_config_round_trip_and_bad_values() -> None:
    config = StudentConfig(base_width=12, levels=3)
    assert StudentConfig.from_dict(config.to_dict()) == config
    with pytest.raises(RsdInputError, match="unknown keys"):
        StudentConfig.from_dict({"base_width": 8, "colour": "red"}, source="x.json")
    with pytest.raises(RsdInputError, match="init_depth"):
        StudentConfig(init_depth=100.0)
    with pytest.raises(RsdInputError, match="levels"):
        StudentConfig(levels=0)


def test_weights_and_activations_are_channels_last_and_compute_the_same_function() -> None:
    """The student runs NHWC (oneDNN's fast CPU layout): every convolution weight is stored
    channels-last and forward converts its input, whatever layout the caller passes; the same
    weights in the default (NCHW) layout compute the same depth and gradients to rounding."""
    config = StudentConfig(base_width=8, max_width=32)
    model = build_student(config, seed=3)
    convs = [m for m in model.modules() if isinstance(m, torch.nn.Conv2d)]
    assert convs
    assert all(c.weight.is_contiguous(memory_format=torch.channels_last) for c in convs)
    assert not all(c.weight.is_contiguous() for c in convs)

    nchw = build_student(config, seed=3)
    nchw.memory_format = torch.contiguous_format
    nchw.to(memory_format=torch.contiguous_format)
    assert all(m.weight.is_contiguous() for m in nchw.modules() if isinstance(m, torch.nn.Conv2d))
    rgb = torch.rand(2, 3, 40, 72, generator=torch.Generator().manual_seed(0))
    out_cl, out_ref = model(rgb), nchw(rgb)
    torch.testing.assert_close(out_cl, out_ref, rtol=1e-5, atol=1e-5)
    out_cl.log().mean().backward()
    out_ref.log().mean().backward()
    for a, b in zip(model.parameters(), nchw.parameters(), strict=True):
        assert a.grad is not None and b.grad is not None
        torch.testing.assert_close(a.grad, b.grad, rtol=1e-4, atol=1e-6)


def test_silu_is_not_in_place_and_computes_what_in_place_does() -> None:
    """The activations are written to new tensors (an in-place SiLU under autograd copies its
    input first): the same depth and gradients to the bit as with in-place SiLU."""
    config = StudentConfig(base_width=8, max_width=32)
    model, in_place = build_student(config, seed=3), build_student(config, seed=3)
    silus = [m for m in in_place.modules() if isinstance(m, torch.nn.SiLU)]
    assert silus and not any(m.inplace for m in model.modules() if isinstance(m, torch.nn.SiLU))
    for m in silus:
        m.inplace = True
    rgb = torch.rand(2, 3, 40, 72, generator=torch.Generator().manual_seed(0))
    out, out_ref = model(rgb), in_place(rgb)
    assert torch.equal(out, out_ref)
    out.log().mean().backward()
    out_ref.log().mean().backward()
    for a, b in zip(model.parameters(), in_place.parameters(), strict=True):
        assert a.grad is not None and b.grad is not None and torch.equal(a.grad, b.grad)
