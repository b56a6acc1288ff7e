"""Training the student on (RGB, label) pairs, with per-epoch checkpoints and exact resume.

Run folder
----------
::

    RUN/config.json              resolved TrainConfig, data description, versions, device, threads
    RUN/last.pt                  the newest training state (what ``resume`` reads)
    RUN/best.pt                  the training state of the epoch with the lowest mean loss
    RUN/checkpoints/epoch_NNN.pt training state after epoch NNN (1-based), only the newest
                                 ``keep_checkpoints`` of them (default 0: none, last and best only)
    RUN/log.jsonl                one line per finished epoch: loss, lr, images/s, seconds
    RUN/model.pt                 the final weights, written when the last epoch is done

Determinism
-----------
Weights are initialised under a forked RNG seeded with ``seed``. The order of the frames and the
flips of epoch ``e`` come from a generator seeded with ``(seed, e)`` alone, so an epoch does the
same work whether it runs in one go or after a resume; the model, optimizer and schedule states
are restored exactly from the checkpoint of the previous epoch. With the same seed, data, thread
count and machine, two runs — interrupted and resumed or not — give bitwise equal weights on CPU
(``torch.use_deterministic_algorithms`` is on during training), at either precision. On CUDA,
cuDNN is set to deterministic mode, but bitwise equality is not promised.

Precision
---------
``TrainConfig.precision = "bf16"`` runs each training forward under a bfloat16 autocast (mixed
precision: convolutions in bfloat16 where the hardware has it, the head, the depth mapping, the
loss, the weights and AdamW in float32; :func:`rsd.student.precision.mixed_precision`).
``"fp32"`` (the default) is plain float32. The precision is part of the recorded settings (``config.json``), so a run is
resumed only at the precision it started with.
"""

from __future__ import annotations

import json
import math
import platform
import sys
import time
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from rsd import __version__
from rsd._progress import progress_bar
from rsd._validate import RsdInputError
from rsd.io import write_json_atomic
from rsd.student._adamw import AdamW
from rsd.student.checkpoint import (
    atomic_write,
    copy_checkpoint,
    load_checkpoint,
    model_payload,
    save_checkpoint,
)
from rsd.student.config import TrainConfig, checkpoint_train_config, config_diff, read_run_config
from rsd.student.data import SampleSource, StudentDataset, StudentSample
from rsd.student.losses import get_loss
from rsd.student.model import StudentNet, architecture_fingerprint, build_student, count_parameters
from rsd.student.precision import mixed_precision
from rsd.student.schedule import WarmupCosine

__all__ = ["EpochCallback", "TrainResult", "WarmupCosine", "select_frames", "train"]

#: Called after each epoch's checkpoint is saved, with the epoch number (1-based) and its record.
EpochCallback = Callable[[int, dict[str, Any]], None]


@dataclass
class TrainResult:
    """What :func:`train` returns: the run folder, the trained model (eval mode) and the log."""

    run_dir: Path
    model: StudentNet
    history: list[dict[str, Any]]
    config: TrainConfig


def select_frames(n: int, max_frames: int | None) -> list[int]:
    """Indices of at most ``max_frames`` of ``n`` frames, evenly spaced, first frame included."""
    if max_frames is None or max_frames >= n:
        return list(range(n))
    return [int(i) for i in np.linspace(0, n - 1, max_frames).round().astype(int)]


class _Subset:
    def __init__(self, source: Sequence[StudentSample] | SampleSource, indices: list[int]) -> None:
        self.source = source
        self.indices = indices

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, index: int) -> StudentSample:
        return self.source[self.indices[index]]


def _epoch_generator(seed: int, epoch: int) -> torch.Generator:
    # Seed from (seed, epoch) only: an epoch's shuffle and flips do not depend on what ran before.
    mixed = np.random.SeedSequence([int(seed), int(epoch)]).generate_state(1, dtype=np.uint64)[0]
    return torch.Generator().manual_seed(int(mixed) & ((1 << 63) - 1))


def _use_deterministic_algorithms(mode: bool, *, warn_only: bool) -> None:
    """``torch.use_deterministic_algorithms`` without its import of ``torch._inductor.config``
    (3.7 s of imports in a fresh process, paid by every worker that trains a student): the flag
    it sets there only concerns ``torch.compile``, which rsd never uses, and is still set when
    something else has imported inductor."""
    setter = getattr(torch._C, "_set_deterministic_algorithms", None)
    if setter is None:  # another torch: the public function
        torch.use_deterministic_algorithms(mode, warn_only=warn_only)
        return
    inductor = sys.modules.get("torch._inductor.config")
    if inductor is not None:
        inductor.deterministic = mode  # type: ignore[attr-defined]
    setter(mode, warn_only=warn_only)


#: torch's NaN fill of new tensors under deterministic algorithms (a debugging aid: a pass over
#: every buffer, 7-18 % of a ``standard`` step); no training kernel reads unwritten memory, so the
#: weights are the same without it (tested; docs/student.md).
FILL_UNINITIALIZED_MEMORY = False


@contextmanager
def _deterministic_torch(threads: int | None, device: torch.device):
    prev_threads = torch.get_num_threads()
    prev_det = torch.are_deterministic_algorithms_enabled()
    prev_warn = torch.is_deterministic_algorithms_warn_only_enabled()
    # torch.utils.deterministic's flag is a property of its module's class: typed stubs lack it
    fill_flag = (torch.utils.deterministic, "fill_uninitialized_memory")
    prev_fill = getattr(*fill_flag)
    prev_cudnn = (torch.backends.cudnn.deterministic, torch.backends.cudnn.benchmark)
    if threads is not None:
        torch.set_num_threads(int(threads))
    # On CUDA some kernels have no deterministic version: warn instead of failing there.
    _use_deterministic_algorithms(True, warn_only=device.type != "cpu")
    setattr(*fill_flag, FILL_UNINITIALIZED_MEMORY)
    torch.backends.cudnn.deterministic, torch.backends.cudnn.benchmark = True, False
    try:
        yield
    finally:
        torch.set_num_threads(prev_threads)
        _use_deterministic_algorithms(prev_det, warn_only=prev_warn)
        setattr(*fill_flag, prev_fill)
        torch.backends.cudnn.deterministic, torch.backends.cudnn.benchmark = prev_cudnn


def _write_log(path: Path, history: list[dict[str, Any]]) -> None:
    text = "".join(json.dumps(r, sort_keys=True) + "\n" for r in history)
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _rng_states() -> dict[str, Any]:
    states: dict[str, Any] = {"torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        states["cuda"] = torch.cuda.get_rng_state_all()
    return states


def _restore_rng(states: dict[str, Any]) -> None:
    torch.set_rng_state(states["torch"])
    if "cuda" in states and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(states["cuda"])


def _pick_device(device: str | torch.device | None) -> torch.device:
    if device is None:
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


def _batches(dataset: StudentDataset, order: Tensor, flips: Tensor, batch_size: int):
    for start in range(0, len(order), batch_size):
        idx = order[start : start + batch_size].tolist()
        items = [dataset[i] for i in idx]
        rgb = torch.stack([it[0] for it in items])
        label = torch.stack([it[1] for it in items])
        flip = flips[start : start + batch_size]
        if bool(flip.any()):
            rgb[flip] = rgb[flip].flip(-1)
            label[flip] = label[flip].flip(-1)
        yield rgb, label


def train(
    source: Sequence[StudentSample] | SampleSource,
    run_dir: str | Path,
    *,
    config: TrainConfig | None = None,
    resume: bool = False,
    device: str | torch.device | None = None,
    threads: int | None = None,
    preload: bool = True,
    spill: str | Path | None = None,
    data_description: dict[str, Any] | None = None,
    on_epoch_end: EpochCallback | None = None,
    show_progress: bool = True,
) -> TrainResult:
    """Train a student on ``source`` into ``run_dir`` (see the module docstring for the layout).

    Parameters
    ----------
    source : sequence of StudentSample or SampleSource
        Training frames: RGB (H, W, 3) uint8 and label (H, W) float32 metres, 0 = invalid.
    run_dir : path
        The run folder; it must be new or empty unless ``resume`` is set.
    config : TrainConfig, optional
        Settings (default: the ``quick`` preset). On resume, default the stored one; a given one
        must equal it.
    resume : bool
        Continue from ``run_dir/last.pt``; a finished run returns at once. Without a checkpoint
        the run starts from scratch.
    device : str or torch.device, optional
        Default CUDA when available, else CPU.
    threads : int, optional
        CPU threads for torch during training (restored afterwards); default unchanged.
    preload : bool
        Load, validate and resize every frame before the first step (see :class:`StudentDataset`).
    spill : path, optional
        With ``preload``, keep the resized frames in memory-mapped files in this folder, not in
        RAM (flat memory for large training sets; see :class:`StudentDataset`).
    data_description : dict, optional
        Recorded in ``config.json`` (e.g. dataset folders and label source).
    on_epoch_end : callable, optional
        ``f(epoch, record)`` after each epoch's checkpoint is written; an exception it raises
        stops training and leaves that checkpoint in place.
    show_progress : bool
        Show a progress bar (see :mod:`rsd._progress`).

    Returns
    -------
    TrainResult
    """
    run_dir = Path(run_dir)
    stored = read_run_config(run_dir)
    last = run_dir / "last.pt"
    if not resume and (stored is not None or last.exists()):
        raise RsdInputError(
            f"{run_dir}: already holds a student run (config.json or last.pt); "
            "resume it or choose a new folder"
        )
    if resume and stored is not None:
        if config is not None and config != stored:
            raise RsdInputError(
                f"{run_dir / 'config.json'}: resume with different settings ({config_diff(stored, config)}); "
                "expected the stored ones"
            )
        config = stored
    config = config or TrainConfig()
    dev = _pick_device(device)

    indices = select_frames(len(source), config.max_frames)
    source_names = getattr(
        source, "names", None
    )  # FolderSamples, KittiTrainSamples: record them in a spill
    names = [str(source_names[i]) for i in indices] if source_names is not None else None
    dataset = StudentDataset(
        _Subset(source, indices),
        size=config.model.input_size,
        preload=preload,
        spill=spill,
        names=names,
        show_progress=show_progress,
    )
    n = len(dataset)
    steps_per_epoch = math.ceil(n / config.batch_size)
    total_steps = steps_per_epoch * config.epochs
    loss_fn = get_loss(config.loss)

    autocast = mixed_precision(config.precision, dev)
    with _deterministic_torch(threads, dev):
        model = build_student(config.model, seed=config.seed).to(dev)
        optimizer = AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
        schedule = WarmupCosine(
            optimizer,
            total_steps=total_steps,
            warmup_steps=max(1, round(config.warmup_fraction * total_steps)),
            min_lr_ratio=config.min_lr_ratio,
        )
        history: list[dict[str, Any]] = []
        start_epoch = 0
        if resume and last.exists():
            state = load_checkpoint(last, kind="train_state", expected_config=config.model)
            if checkpoint_train_config(state.get("train_config"), last) != config:
                raise RsdInputError(
                    f"{last}: checkpoint written with other settings than {run_dir / 'config.json'}"
                )
            if state.get("frames") != n:
                raise RsdInputError(
                    f"{last}: checkpoint trained on {state.get('frames')} frames, expected {n}"
                )
            model.load_state_dict(state["model"])
            optimizer.load_state_dict(state["optimizer"])
            schedule.load_state_dict(state["schedule"])
            _restore_rng(state["rng"])
            history = list(state["history"])
            start_epoch = int(state["epoch"])
        meta = {
            "train": config.to_dict(),
            "data": data_description or {"frames": n},
            "frames": n,
            "rsd_version": __version__,
            "torch_version": torch.__version__,
            "python": platform.python_version(),
            "device": str(dev),
            "threads": torch.get_num_threads(),
            "parameters": count_parameters(model),
            "fingerprint": architecture_fingerprint(model),
        }
        write_json_atomic(run_dir / "config.json", meta)

        for epoch in range(start_epoch, config.epochs):
            model.train()
            gen = _epoch_generator(config.seed, epoch)
            order = torch.randperm(n, generator=gen)
            flips = torch.rand(n, generator=gen) < config.flip_prob
            total_loss, seen = 0.0, 0
            t0 = time.perf_counter()
            bar = progress_bar(
                _batches(dataset, order, flips, config.batch_size),
                desc=f"epoch {epoch + 1}/{config.epochs}",
                total=steps_per_epoch,
                unit="batch",
                disable=not show_progress,
            )
            for rgb, label in bar:
                rgb, label = rgb.to(dev), label.to(dev)
                valid = label > 0
                with autocast:  # the forward only; the prediction comes out float32
                    pred = model(rgb)
                loss = loss_fn(pred, label, valid)
                if not torch.isfinite(loss):
                    raise RsdInputError(
                        f"{run_dir}: training loss became {loss.item()} in epoch {epoch + 1}; "
                        f"the last checkpoint is kept in {last}"
                    )
                optimizer.zero_grad()
                loss.backward()
                if config.grad_clip > 0:
                    torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
                optimizer.step()
                schedule.step()
                total_loss += float(loss.item()) * rgb.shape[0]
                seen += rgb.shape[0]
                elapsed = time.perf_counter() - t0
                bar.set_postfix(
                    loss=f"{total_loss / seen:.4f}", img_s=f"{seen / max(elapsed, 1e-9):.1f}"
                )
            seconds = time.perf_counter() - t0
            record = {
                "epoch": epoch + 1,
                "loss": total_loss / seen,
                "lr": schedule.lr,
                "images": seen,
                "seconds": seconds,
                "images_per_s": seen / max(seconds, 1e-9),
            }
            history.append(record)
            state_payload = model_payload(
                model,
                kind="train_state",
                optimizer=optimizer.state_dict(),
                schedule=schedule.state_dict(),
                rng=_rng_states(),
                epoch=epoch + 1,
                global_step=schedule.step_count,
                train_config=config.to_dict(),
                frames=n,
                history=history,
            )
            # One serialisation per epoch: the epoch's and the best state are the same bytes.
            save_checkpoint(last, state_payload)
            if config.keep_checkpoints > 0:
                copy_checkpoint(last, run_dir / "checkpoints" / f"epoch_{epoch + 1:03d}.pt")
            if record["loss"] <= min(
                h["loss"] for h in history
            ):  # the best epoch so far, ties to the newest
                copy_checkpoint(last, run_dir / "best.pt")
            _write_log(run_dir / "log.jsonl", history)
            _prune(run_dir / "checkpoints", config.keep_checkpoints)
            if on_epoch_end is not None:
                on_epoch_end(epoch + 1, record)

        save_checkpoint(run_dir / "model.pt", model_payload(model, kind="model", history=history))
    return TrainResult(run_dir=run_dir, model=model.eval(), history=history, config=config)


def _prune(folder: Path, keep: int) -> None:
    if keep <= 0:
        return
    for old in sorted(folder.glob("epoch_*.pt"))[:-keep]:
        old.unlink()
