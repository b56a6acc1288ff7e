"""Training: the student learns, labels matter, determinism, resume, the run folder, bad input."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import torch

from rsd import metrics
from rsd._validate import RsdInputError
from rsd.student import (
    CHECKPOINT_FORMAT,
    StudentConfig,
    TrainConfig,
    get_preset,
    load_checkpoint,
    load_student,
    predict,
    train,
)
from rsd.student import checkpoint as checkpoint_module
from rsd.student._adamw import AdamW
from rsd.student.checkpoint import copy_checkpoint, save_checkpoint
from rsd.student.training import WarmupCosine, select_frames
from tests.factories import corrupt_depth_labels
from tests.student.conftest import TINY_MODEL, as_samples, tiny_config

THREADS = 1  # other work shares the CPU; one thread keeps timings and results stable


def _abs_rel(preds: list, frames: list) -> float:
    rows = [metrics.compute(p, d, crop="none") for p, (_, d) in zip(preds, frames)]
    return float(metrics.aggregate(rows, n_boot=10)["abs_rel"])


def _weights(model: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


@pytest.fixture(scope="module")
def exact_run(tmp_path_factory, train_frames: list):  # type: ignore[no-untyped-def]
    run = tmp_path_factory.mktemp("exact") / "run"
    return train(as_samples(train_frames), run, config=tiny_config(epochs=15), threads=THREADS)


def test_student_learns_and_beats_a_constant(
    exact_run, train_frames: list, heldout_frames: list
) -> None:
    losses = [r["loss"] for r in exact_run.history]
    assert losses[-1] < 0.5 * losses[0]
    assert all(
        b <= a * 1.05 for a, b in itertools.pairwise(losses)
    )  # falls, allowing a little noise
    preds = predict(exact_run.model, [rgb for rgb, _ in heldout_frames])
    mean_depth = float(np.mean(np.concatenate([d[d > 0] for _, d in train_frames])))
    constant = _abs_rel([np.full_like(d, mean_depth) for _, d in heldout_frames], heldout_frames)
    student = _abs_rel(preds, heldout_frames)
    # Measured: student ≈ 0.07, constant ≈ 0.72 on these frames.
    assert student < 0.4 * constant, (student, constant)


def test_labels_matter(tmp_path, exact_run, train_frames: list, heldout_frames: list) -> None:
    corrupted = [(rgb, corrupt_depth_labels(d, seed=i)) for i, (rgb, d) in enumerate(train_frames)]
    bad = train(
        as_samples(corrupted), tmp_path / "bad", config=tiny_config(epochs=15), threads=THREADS
    )
    images = [rgb for rgb, _ in heldout_frames]
    good_err = _abs_rel(predict(exact_run.model, images), heldout_frames)
    bad_err = _abs_rel(predict(bad.model, images), heldout_frames)
    # Measured: exact ≈ 0.07, shuffled labels ≈ 0.5.
    assert good_err < 0.5 * bad_err, (good_err, bad_err)


def test_run_folder_layout(exact_run) -> None:
    run = exact_run.run_dir
    config = json.loads((run / "config.json").read_text())
    assert config["train"] == tiny_config(epochs=15).to_dict()
    assert config["frames"] == 48 and config["threads"] == THREADS
    assert config["parameters"] > 0 and config["fingerprint"]
    lines = (run / "log.jsonl").read_text().splitlines()
    assert [json.loads(line)["epoch"] for line in lines] == list(range(1, 16))
    assert all(
        {"loss", "lr", "images_per_s", "seconds"} <= json.loads(line).keys() for line in lines
    )
    assert not (run / "checkpoints").exists()  # by default: last.pt and best.pt only
    assert sorted(p.name for p in run.glob("*.pt")) == ["best.pt", "last.pt", "model.pt"]
    assert not list(run.rglob("*.tmp"))
    state = load_checkpoint(run / "last.pt", kind="train_state")
    assert state["epoch"] == 15 and state["global_step"] == 15 * 6
    loaded = load_student(run)
    for k, v in exact_run.model.state_dict().items():
        assert torch.equal(v, loaded.state_dict()[k])


def test_same_seed_same_weights_other_seed_other_weights(tmp_path, train_frames: list) -> None:
    samples = as_samples(train_frames[:16])
    a = train(samples, tmp_path / "a", config=tiny_config(epochs=2), threads=THREADS)
    b = train(samples, tmp_path / "b", config=tiny_config(epochs=2), threads=THREADS)
    c = train(samples, tmp_path / "c", config=tiny_config(epochs=2, seed=1), threads=THREADS)
    wa, wb, wc = _weights(a.model), _weights(b.model), _weights(c.model)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)
    assert [r["loss"] for r in a.history] == [r["loss"] for r in b.history]


def test_spilled_training_gives_the_same_weights(tmp_path, train_frames: list) -> None:
    samples = as_samples(train_frames[:8])
    a = train(samples, tmp_path / "a", config=tiny_config(epochs=2), threads=THREADS)
    b = train(
        samples,
        tmp_path / "b",
        config=tiny_config(epochs=2),
        threads=THREADS,
        spill=tmp_path / "spill",
    )
    wa, wb = _weights(a.model), _weights(b.model)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert (tmp_path / "spill" / "spill.json").is_file()


class _Interrupt(Exception):
    pass


def test_resume_equals_uninterrupted(tmp_path, train_frames: list) -> None:
    samples = as_samples(train_frames[:20])  # 20 frames, batch 8: a partial last batch too
    config = tiny_config(epochs=4)
    full = train(samples, tmp_path / "full", config=config, threads=THREADS)

    def stop_after_two(epoch: int, record: dict) -> None:
        if epoch == 2:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        train(
            samples, tmp_path / "cut", config=config, threads=THREADS, on_epoch_end=stop_after_two
        )
    # A failed run keeps its checkpoints and writes no final model.
    assert load_checkpoint(tmp_path / "cut" / "last.pt")["epoch"] == 2
    assert not (tmp_path / "cut" / "model.pt").exists()
    resumed = train(samples, tmp_path / "cut", resume=True, threads=THREADS)
    wf, wr = _weights(full.model), _weights(resumed.model)
    assert all(torch.equal(wf[k], wr[k]) for k in wf)
    assert [r["loss"] for r in full.history] == [r["loss"] for r in resumed.history]
    cut_log = (tmp_path / "cut" / "log.jsonl").read_text().splitlines()
    assert [json.loads(x)["epoch"] for x in cut_log] == [1, 2, 3, 4]
    # Resuming a finished run changes nothing.
    again = train(samples, tmp_path / "cut", resume=True, threads=THREADS)
    assert all(torch.equal(wf[k], v) for k, v in _weights(again.model).items())


def test_interruption_inside_an_epoch_resumes_from_the_last_checkpoint(
    tmp_path, train_frames: list
) -> None:
    samples = as_samples(train_frames[:16])
    config = tiny_config(epochs=3)
    full = train(samples, tmp_path / "full", config=config, threads=THREADS)

    class Exploding:
        """Frames that fail on the 40th read: in epoch 3 of a lazily loaded run."""

        def __init__(self) -> None:
            self.reads = 0

        def __len__(self) -> int:
            return len(samples)

        def __getitem__(self, i: int):  # type: ignore[no-untyped-def]
            self.reads += 1
            if self.reads == 40:
                raise KeyboardInterrupt
            return samples[i]

    with pytest.raises(KeyboardInterrupt):
        train(Exploding(), tmp_path / "cut", config=config, threads=THREADS, preload=False)
    assert load_checkpoint(tmp_path / "cut" / "last.pt")["epoch"] == 2
    resumed = train(samples, tmp_path / "cut", resume=True, threads=THREADS)
    assert all(
        torch.equal(v, resumed.model.state_dict()[k]) for k, v in full.model.state_dict().items()
    )


def test_existing_run_needs_resume_and_same_settings(tmp_path, train_frames: list) -> None:
    samples = as_samples(train_frames[:8])
    train(samples, tmp_path / "run", config=tiny_config(epochs=1), threads=THREADS)
    with pytest.raises(RsdInputError, match="already holds a student run"):
        train(samples, tmp_path / "run", config=tiny_config(epochs=1), threads=THREADS)
    with pytest.raises(RsdInputError, match=r"different settings \(epochs: stored 1, given 2\)"):
        train(samples, tmp_path / "run", config=tiny_config(epochs=2), resume=True, threads=THREADS)
    with pytest.raises(RsdInputError, match="trained on 8 frames, expected 4"):
        train(samples[:4], tmp_path / "run", resume=True, threads=THREADS)


def test_checkpoint_of_another_architecture_or_version(tmp_path, train_frames: list) -> None:
    samples = as_samples(train_frames[:8])
    train(samples, tmp_path / "run", config=tiny_config(epochs=1), threads=THREADS)
    last = tmp_path / "run" / "last.pt"
    with pytest.raises(
        RsdInputError,
        match=r"last\.pt: checkpoint of another architecture: base_width is 8, expected 16",
    ):
        load_checkpoint(last, expected_config=StudentConfig(max_width=32, levels=3))
    payload = torch.load(last, weights_only=True)

    payload["format"] = CHECKPOINT_FORMAT + 1
    torch.save(payload, tmp_path / "future.pt")
    with pytest.raises(
        RsdInputError,
        match=rf"future\.pt: checkpoint format {CHECKPOINT_FORMAT + 1}.*reads format {CHECKPOINT_FORMAT}",
    ):
        load_student(tmp_path / "future.pt")

    payload["format"] = CHECKPOINT_FORMAT
    payload["model_config"] = {
        **payload["model_config"],
        "base_width": 16,
    }  # config says 16, weights are 8
    torch.save(payload, tmp_path / "mixed.pt")
    with pytest.raises(RsdInputError, match=r"mixed\.pt: architecture fingerprint"):
        load_student(tmp_path / "mixed.pt")

    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(RsdInputError, match=r"junk\.pt: not a readable rsd student checkpoint"):
        load_student(tmp_path / "junk.pt")
    torch.save({"weights": torch.zeros(3)}, tmp_path / "foreign.pt")
    with pytest.raises(RsdInputError, match=r"foreign\.pt: not an rsd student checkpoint"):
        load_student(tmp_path / "foreign.pt")
    with pytest.raises(RsdInputError, match="checkpoint not found"):
        load_student(tmp_path / "absent.pt")
    with pytest.raises(RsdInputError, match=r"model\.pt or last\.pt"):
        load_student(tmp_path)

    # A model file cannot resume training; the resume path checks the checkpoint's kind.
    with pytest.raises(RsdInputError, match="kind 'model', expected train_state"):
        load_checkpoint(tmp_path / "run" / "model.pt", kind="train_state")

    # Resuming into another architecture is refused, naming the file.
    bad = torch.load(last, weights_only=True)
    bad["train_config"] = {**bad["train_config"], "epochs": 9}
    torch.save(bad, last)
    with pytest.raises(RsdInputError, match=r"last\.pt: checkpoint written with other settings"):
        train(samples, tmp_path / "run", resume=True, threads=THREADS)


def test_non_finite_loss_stops_and_keeps_the_checkpoint(tmp_path, train_frames: list) -> None:
    samples = as_samples(train_frames[:8])
    config = tiny_config(epochs=2)

    def poison(epoch: int, record: dict) -> None:
        if epoch == 1:
            model_path = tmp_path / "run" / "last.pt"
            assert model_path.exists()
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        train(samples, tmp_path / "run", config=config, threads=THREADS, on_epoch_end=poison)
    assert load_checkpoint(tmp_path / "run" / "last.pt")["epoch"] == 1


def test_default_keeps_last_and_best_only(tmp_path, train_frames: list) -> None:
    run = tmp_path / "run"
    result = train(as_samples(train_frames[:8]), run, config=tiny_config(epochs=3), threads=THREADS)
    assert sorted(p.name for p in run.glob("*.pt")) == ["best.pt", "last.pt", "model.pt"]
    assert not (run / "checkpoints").exists() or not list((run / "checkpoints").iterdir())
    losses = [h["loss"] for h in result.history]
    best = load_checkpoint(run / "best.pt", kind="train_state")
    assert best["epoch"] == 1 + max(i for i, v in enumerate(losses) if v == min(losses))


@pytest.mark.parametrize("can_link", [True, False])
def test_copied_checkpoint_keeps_its_bytes_when_the_source_is_saved_again(
    tmp_path, monkeypatch, can_link: bool
) -> None:
    if not can_link:  # a file system without hard links: the bytes are copied
        monkeypatch.setattr(checkpoint_module.os, "link", _no_link)
    last, best = tmp_path / "last.pt", tmp_path / "best.pt"
    save_checkpoint(last, {"epoch": 1, "w": torch.arange(4.0)})
    copy_checkpoint(last, best)
    first = last.read_bytes()
    assert best.read_bytes() == first
    save_checkpoint(last, {"epoch": 2, "w": torch.zeros(4)})
    assert best.read_bytes() == first != last.read_bytes()
    assert torch.load(best)["epoch"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best.pt", "last.pt"]  # no temporaries


def _no_link(source: object, target: object) -> None:
    raise OSError("hard links not supported")


def test_keep_checkpoints_prunes_old_epochs(tmp_path, train_frames: list) -> None:
    config = tiny_config(epochs=3, keep_checkpoints=2)
    train(as_samples(train_frames[:8]), tmp_path / "run", config=config, threads=THREADS)
    assert sorted(p.name for p in (tmp_path / "run" / "checkpoints").iterdir()) == [
        "epoch_002.pt",
        "epoch_003.pt",
    ]
    epoch_3 = load_checkpoint(tmp_path / "run" / "checkpoints" / "epoch_003.pt")
    epoch_2 = load_checkpoint(tmp_path / "run" / "checkpoints" / "epoch_002.pt")
    assert (epoch_2["epoch"], epoch_3["epoch"]) == (2, 3)
    assert (tmp_path / "run" / "checkpoints" / "epoch_003.pt").read_bytes() == (
        tmp_path / "run" / "last.pt"
    ).read_bytes()


@pytest.mark.parametrize("loss", ["l1", "log_l1", "berhu"])
def test_other_losses_train(tmp_path, train_frames: list, loss: str) -> None:
    result = train(
        as_samples(train_frames[:16]),
        tmp_path / loss,
        config=tiny_config(epochs=3, loss=loss),
        threads=THREADS,
    )
    assert result.history[-1]["loss"] < result.history[0]["loss"]


def test_schedule_warmup_then_cosine() -> None:
    opt = AdamW([torch.nn.Parameter(torch.zeros(1))], lr=1.0)
    sched = WarmupCosine(opt, total_steps=10, warmup_steps=2, min_lr_ratio=0.1)
    lrs = [sched.lr]
    for _ in range(10):
        sched.step()
        lrs.append(sched.lr)
    assert lrs[0] == pytest.approx(0.5) and lrs[1] == pytest.approx(1.0)
    assert lrs[2:] == sorted(lrs[2:], reverse=True)
    assert lrs[10] == pytest.approx(0.1)
    restored = WarmupCosine(opt, total_steps=10, warmup_steps=2, min_lr_ratio=0.1)
    restored.load_state_dict(sched.state_dict())
    assert restored.lr == pytest.approx(lrs[10])


def test_presets_and_frame_selection() -> None:
    paper = get_preset("paper")
    assert (paper.epochs, paper.batch_size, paper.lr, paper.flip_prob) == (120, 32, 5e-6, 0.5)
    assert paper.model.input_size == (196, 644)
    quick = get_preset("quick")
    assert quick.model.input_size == (128, 416) and quick.max_frames == 100
    assert get_preset("quick").with_overrides(input_size=(64, 208), lr=None).model.input_size == (
        64,
        208,
    )
    with pytest.raises(RsdInputError, match="quick"):
        get_preset("fast")
    assert select_frames(10, None) == list(range(10))
    assert select_frames(10, 3) == [0, 4, 9] or select_frames(10, 3) == [0, 5, 9]
    assert len(set(select_frames(1000, 100))) == 100
    assert TrainConfig.from_dict(quick.to_dict()) == quick
    with pytest.raises(RsdInputError, match="unknown keys"):
        TrainConfig.from_dict({**quick.to_dict(), "optimiser": "sgd"})
    with pytest.raises(RsdInputError, match="loss"):
        TrainConfig(loss="nope")
    assert TINY_MODEL.stride == 16


def test_training_is_deterministic_without_importing_inductor() -> None:
    """The deterministic-algorithms switch is set and restored, without torch.use_deterministic_
    algorithms' import of torch._inductor (seconds per worker process)."""
    import subprocess
    import sys

    code = (
        "import sys, torch\n"
        "from rsd.student.training import _deterministic_torch\n"
        "with _deterministic_torch(1, torch.device('cpu')):\n"
        "    assert torch.are_deterministic_algorithms_enabled()\n"
        "    assert not torch.is_deterministic_algorithms_warn_only_enabled()\n"
        "assert not torch.are_deterministic_algorithms_enabled()\n"
        "assert 'torch._inductor.config' not in sys.modules\n"
        "import torch._inductor.config as inductor\n"
        "with _deterministic_torch(1, torch.device('cpu')):\n"
        "    assert inductor.deterministic\n"
        "assert not inductor.deterministic\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_training_skips_the_nan_fill_and_gives_the_same_weights(
    tmp_path, train_frames: list, monkeypatch
) -> None:
    """New tensors are not NaN-filled while a student trains (an extra pass over every buffer);
    the weights are the same to the bit as with the fill, and the setting is restored after."""
    from rsd.student import training as training_module

    samples = as_samples(train_frames[:16])
    seen: list[bool] = []

    def record(epoch: int, record: dict) -> None:
        seen.append(torch.utils.deterministic.fill_uninitialized_memory)

    before = torch.utils.deterministic.fill_uninitialized_memory
    fast = train(
        samples, tmp_path / "fast", config=tiny_config(epochs=2), threads=THREADS,
        on_epoch_end=record,
    )  # fmt: skip
    assert seen == [False, False]
    assert torch.utils.deterministic.fill_uninitialized_memory == before
    monkeypatch.setattr(training_module, "FILL_UNINITIALIZED_MEMORY", True)
    filled = train(
        samples, tmp_path / "filled", config=tiny_config(epochs=2), threads=THREADS,
        on_epoch_end=record,
    )  # fmt: skip
    assert seen[2:] == [True, True]
    wa, wb = _weights(fast.model), _weights(filled.model)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert [r["loss"] for r in fast.history] == [r["loss"] for r in filled.history]
