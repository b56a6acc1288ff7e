"""8-bit PNG images: RGB frames and class-id label maps; opening any PNG with clear errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import RsdInputError, check_array
from rsd.io.atomic import _atomic_target
from rsd.io.paths import PathLike, _existing, _path, _suffix


def _open_png(path: Path) -> Any:
    from PIL import Image, UnidentifiedImageError

    try:
        img = Image.open(path)
        img.load()
    except UnidentifiedImageError as exc:
        raise RsdInputError(f"{path}: not a readable image file") from exc
    except Image.DecompressionBombError as exc:
        raise RsdInputError(f"{path}: image too large to read safely: {exc}") from exc
    except (OSError, SyntaxError, ValueError) as exc:  # truncated or corrupt data stream
        raise RsdInputError(f"{path}: corrupt or truncated image: {exc}") from exc
    return img


def _describe_mode(mode: str) -> str:
    names = {
        "L": "8-bit grayscale",
        "P": "8-bit palette",
        "1": "1-bit",
        # PIL keeps colour images at 8 bits per channel, so a 16-bit RGB PNG also shows as "RGB".
        "LA": "grayscale + alpha (2 channels)",
        "RGB": "RGB (3 channels)",
        "RGBA": "RGBA (4 channels)",
        "I": "32-bit integer",
        "F": "32-bit float",
    }
    return f"{names.get(mode, 'mode')} (PIL mode {mode})" if mode in names else f"PIL mode {mode}"


def read_rgb(path: PathLike, *, expected_shape: tuple[int, int] | None = None) -> NDArray[np.uint8]:
    """Read an 8-bit RGB image as ndarray of shape (H, W, 3), uint8."""
    p = _existing(path)
    img = _open_png(p)
    if img.mode != "RGB":
        raise RsdInputError(f"{p}: expected an 8-bit RGB image, got {_describe_mode(img.mode)}")
    arr = np.asarray(img, dtype=np.uint8)
    if expected_shape is not None and arr.shape[:2] != tuple(expected_shape):
        raise RsdInputError(
            f"{p}: expected size (H, W) = {tuple(expected_shape)}, got {arr.shape[:2]}"
        )
    return arr


def write_rgb(path: PathLike, rgb: ArrayLike) -> Path:
    """Write ndarray of shape (H, W, 3), uint8, as an 8-bit RGB PNG, atomically."""
    from PIL import Image

    p = _path(path)
    _suffix(p, {".png": None}, "RGB image")
    arr = check_array(rgb, name="rgb", shape=(None, None, 3), dtype_kind="u", source=p)
    if arr.size == 0:
        raise RsdInputError(f"{p}: rgb: expected a non-empty image, got shape {arr.shape}")
    if arr.dtype != np.uint8:
        raise RsdInputError(f"{p}: rgb: expected dtype uint8, got {arr.dtype}")
    with _atomic_target(p) as tmp:
        Image.fromarray(np.ascontiguousarray(arr)).save(tmp, format="PNG")
    return p


def read_labels(
    path: PathLike, *, expected_shape: tuple[int, int] | None = None
) -> NDArray[np.uint8]:
    """Read an 8-bit class-id PNG (grayscale or palette indices) as (H, W) uint8."""
    p = _existing(path)
    img = _open_png(p)
    if img.mode not in ("L", "P"):
        raise RsdInputError(
            f"{p}: expected an 8-bit single-channel class-id PNG, got {_describe_mode(img.mode)}"
        )
    arr = np.asarray(img, dtype=np.uint8)
    if expected_shape is not None and arr.shape != tuple(expected_shape):
        raise RsdInputError(f"{p}: expected shape {tuple(expected_shape)}, got {arr.shape}")
    return arr


def write_labels(path: PathLike, labels: ArrayLike) -> Path:
    """Write (H, W) integer class ids in 0…255 as an 8-bit grayscale PNG, atomically."""
    from PIL import Image

    p = _path(path)
    _suffix(p, {".png": None}, "label image")
    arr = check_array(labels, name="labels", ndim=2, dtype_kind="iu", source=p)
    if arr.size == 0:
        raise RsdInputError(f"{p}: labels: expected a non-empty image, got shape {arr.shape}")
    if arr.size and (int(arr.min()) < 0 or int(arr.max()) > 255):
        raise RsdInputError(
            f"{p}: labels: expected class ids in 0…255, got range {int(arr.min())}…{int(arr.max())}"
        )
    with _atomic_target(p) as tmp:
        Image.fromarray(np.ascontiguousarray(arr, dtype=np.uint8)).save(tmp, format="PNG")
    return p
