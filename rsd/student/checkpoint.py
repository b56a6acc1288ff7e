"""Student checkpoints: atomic saving, validated loading, architecture and version checks.

Two kinds of file, both ``torch.save`` dicts of plain types and tensors (loaded with
``weights_only=True``):

* a **training state** (``RUN/last.pt``, ``RUN/best.pt`` — the epoch with the lowest loss — and,
  when ``keep_checkpoints > 0``, ``RUN/checkpoints/epoch_NNN.pt``): model, optimizer and schedule
  state, RNG states, epoch, global step, training config and history;
* a **model** (``RUN/model.pt``): model weights and architecture only.

Both carry ``format`` (:data:`CHECKPOINT_FORMAT`), ``kind``, the rsd version that wrote them, the
student config and the architecture fingerprint. Loading checks each and raises
:class:`rsd._validate.RsdInputError` naming the file and what was expected.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from rsd import __version__
from rsd._validate import RsdInputError
from rsd.student.model import StudentConfig, StudentNet, architecture_fingerprint

__all__ = [
    "CHECKPOINT_FORMAT",
    "atomic_write",
    "copy_checkpoint",
    "load_checkpoint",
    "load_student",
    "model_payload",
    "resolve_model_file",
    "save_checkpoint",
]

#: Version of the checkpoint layout; files with another number are refused.
CHECKPOINT_FORMAT = 1
_KINDS = ("train_state", "model")


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it onto ``path``.

    A reader never sees a half-written file; after a crash the previous file is still there.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> Path:
    """Save ``payload`` atomically with ``torch.save``."""
    return atomic_write(path, lambda tmp: torch.save(payload, tmp))


def copy_checkpoint(source: str | Path, path: str | Path) -> Path:
    """Make ``path`` hold the bytes of the checkpoint ``source``, atomically: a hard link where the
    file system allows one, else a copy. Cheaper than saving the same payload twice (a training
    state is ~17 MB of pickled tensors); ``source`` replaced later (every save renames a new file
    onto its path) leaves ``path`` as it was."""

    def link_or_copy(tmp: Path) -> None:
        tmp.unlink()
        try:
            os.link(source, tmp)
        except OSError:
            shutil.copyfile(source, tmp)

    return atomic_write(path, link_or_copy)


def model_payload(model: StudentNet, *, kind: str = "model", **extra: Any) -> dict[str, Any]:
    """The common header (format, kind, version, config, fingerprint) plus the model weights."""
    return {
        "format": CHECKPOINT_FORMAT,
        "kind": kind,
        "rsd_version": __version__,
        "model_config": model.config.to_dict(),
        "fingerprint": architecture_fingerprint(model),
        "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        **extra,
    }


def load_checkpoint(
    path: str | Path, *, kind: str | None = None, expected_config: StudentConfig | None = None
) -> dict[str, Any]:
    """Load and validate a checkpoint written by :func:`save_checkpoint`.

    Parameters
    ----------
    path : path
        The ``.pt`` file.
    kind : {"train_state", "model"}, optional
        Required kind; a model file cannot resume training.
    expected_config : StudentConfig, optional
        The architecture the caller will load the weights into; another one is an error.

    Returns
    -------
    dict
        The payload, with ``model_config`` parsed into a :class:`StudentConfig`.
    """
    path = Path(path)
    if not path.is_file():
        raise RsdInputError(f"{path}: checkpoint not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise RsdInputError(
            f"{path}: not a readable rsd student checkpoint (expected a torch.save file of format "
            f"{CHECKPOINT_FORMAT}): {type(exc).__name__}: {str(exc)[:200]}"
        ) from exc
    if not isinstance(payload, dict) or "format" not in payload:
        raise RsdInputError(f"{path}: not an rsd student checkpoint (no 'format' field)")
    if payload["format"] != CHECKPOINT_FORMAT:
        raise RsdInputError(
            f"{path}: checkpoint format {payload['format']!r} (written by rsd "
            f"{payload.get('rsd_version', '?')}); this rsd {__version__} reads format {CHECKPOINT_FORMAT}"
        )
    missing = [k for k in ("kind", "model_config", "fingerprint", "model") if k not in payload]
    if missing:
        raise RsdInputError(f"{path}: checkpoint lacks fields {missing}")
    if payload["kind"] not in _KINDS or (kind is not None and payload["kind"] != kind):
        want = kind or " or ".join(_KINDS)
        raise RsdInputError(f"{path}: checkpoint kind {payload['kind']!r}, expected {want}")
    config = StudentConfig.from_dict(dict(payload["model_config"]), source=str(path))
    fingerprint = architecture_fingerprint(StudentNet(config))
    if payload["fingerprint"] != fingerprint:
        raise RsdInputError(
            f"{path}: architecture fingerprint {payload['fingerprint']} does not match its own "
            f"config (expected {fingerprint}); the file comes from another student architecture"
        )
    if expected_config is not None:
        diff = _arch_diff(config, expected_config)
        if diff:
            raise RsdInputError(f"{path}: checkpoint of another architecture: {diff}")
    payload["model_config"] = config
    return payload


def _arch_diff(found: StudentConfig, expected: StudentConfig) -> str:
    a, b = found.to_dict(), expected.to_dict()
    return "; ".join(f"{k} is {a[k]!r}, expected {b[k]!r}" for k in a if a[k] != b[k])


def resolve_model_file(path: str | Path) -> Path:
    """The checkpoint a run folder stands for (``model.pt``, else ``last.pt``), or ``path`` itself."""
    path = Path(path)
    if not path.is_dir():
        return path
    found = next((p for p in (path / "model.pt", path / "last.pt") if p.is_file()), None)
    if found is None:
        raise RsdInputError(f"{path}: expected a student run folder with model.pt or last.pt")
    return found


def load_student(path: str | Path, *, device: str | torch.device = "cpu") -> StudentNet:
    """A trained student in eval mode, from a run folder or a ``.pt`` file.

    A run folder gives ``RUN/model.pt`` when training finished, else ``RUN/last.pt``.
    """
    path = resolve_model_file(path)
    payload = load_checkpoint(path)
    model = StudentNet(payload["model_config"])
    try:
        model.load_state_dict(payload["model"])
    except RuntimeError as exc:
        raise RsdInputError(f"{path}: weights do not fit the stored architecture: {exc}") from exc
    return model.to(device).eval()
