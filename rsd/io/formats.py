"""The depth file formats, one reader and writer each: OpenEXR, KITTI's 16-bit PNG, NumPy ``.npy``.

See :data:`DEPTH_FORMATS` and the :mod:`rsd.io` docstring for each format's conventions. The
functions here read or write raw values; :mod:`rsd.io.depth` adds the shape checks, the value
policy and the atomic write.
"""

from __future__ import annotations

import errno
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rsd._validate import RsdInputError, _nearly_full
from rsd.io.encoding import PNG_DEPTH_SCALE, PNG_MAX_DEPTH, DepthEncoding
from rsd.io.images import _describe_mode, _open_png
from rsd.io.values import DepthValueWarning


def _read_exr(path: Path, channel: str) -> NDArray[Any]:
    import OpenEXR

    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            channels = f.channels()
            if channel not in channels:
                raise RsdInputError(
                    f"{path}: expected an EXR channel {channel!r}, found {sorted(channels) or 'none'}"
                )
            pixels = np.array(channels[channel].pixels)
    except RsdInputError:
        raise
    except Exception as exc:  # the binding raises RuntimeError/ValueError/TypeError on bad files
        raise RsdInputError(
            f"{path}: not a readable EXR file (corrupt or truncated?): {exc}"
        ) from exc
    if pixels.dtype.kind != "f":
        raise RsdInputError(f"{path}: expected a float EXR channel {channel!r}, got {pixels.dtype}")
    return pixels


def _write_exr(tmp: Path, depth: NDArray[np.float32]) -> None:
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    try:
        with OpenEXR.File(header, {"Z": np.ascontiguousarray(depth, dtype=np.float32)}) as f:
            f.write(str(tmp))
    except RuntimeError as exc:  # the binding's error for a failed write (full disk, I/O)
        code = (
            errno.ENOSPC if "No space left" in str(exc) or _nearly_full(tmp.parent) else errno.EIO
        )
        raise OSError(code, os.strerror(code)) from exc


def _verify_exr(tmp: Path, shape: tuple[int, ...]) -> None:
    """Read the written EXR back: the binding reports no error when the disk fills up."""
    back = _read_exr(tmp, "Z")
    if back.shape != shape:
        raise RsdInputError(f"read back shape {back.shape}, wrote {shape}")


_PNG16_MODES = ("I;16", "I;16B", "I;16L")


def _read_png_depth(path: Path, encoding: DepthEncoding | None = None) -> NDArray[Any]:
    enc = encoding or DepthEncoding()
    img = _open_png(path)
    if img.format != "PNG":
        raise RsdInputError(f"{path}: expected a PNG file, got {img.format}")
    if img.mode not in _PNG16_MODES:
        raise RsdInputError(
            f"{path}: expected a 16-bit single-channel PNG (KITTI depth, value = depth·256), "
            f"got {_describe_mode(img.mode)}"
        )
    stored = np.asarray(img)
    values = stored.astype(np.float32) / np.float32(enc.png_scale)
    if enc.png_invalid:
        values[np.isin(stored, enc.png_invalid)] = 0.0
    return values


def _png_values(depth: NDArray[np.float32], *, overflow: str, source: Path) -> NDArray[np.uint16]:
    scaled = np.rint(depth.astype(np.float64) * PNG_DEPTH_SCALE)
    over = scaled > 65535
    n_over = int(np.count_nonzero(over))
    if n_over:
        if overflow == "raise":
            raise RsdInputError(
                f"{source}: {n_over} depths exceed the KITTI PNG maximum {PNG_MAX_DEPTH:.4f} m "
                f"(max {float(depth.max()):g} m); use .exr, or png_overflow='clip'"
            )
        scaled[over] = 65535
        warnings.warn(
            f"{source}: {n_over} depths above {PNG_MAX_DEPTH:.4f} m clipped to it",
            DepthValueWarning,
            stacklevel=4,
        )
    return scaled.astype(np.uint16)


def _write_png_depth(tmp: Path, depth: NDArray[np.float32], *, overflow: str, source: Path) -> None:
    from PIL import Image

    Image.fromarray(_png_values(depth, overflow=overflow, source=source)).save(tmp, format="PNG")


def _read_npy(path: Path) -> NDArray[Any]:
    try:
        arr = np.load(path, allow_pickle=False)
    except Exception as exc:  # ValueError / EOFError / OSError / UnpicklingError on bad files
        raise RsdInputError(
            f"{path}: not a readable .npy file (corrupt, truncated or pickled?): {exc}"
        ) from exc
    if not isinstance(arr, np.ndarray):
        raise RsdInputError(f"{path}: expected a single .npy array, got {type(arr).__name__}")
    if arr.dtype.kind != "f":
        raise RsdInputError(f"{path}: expected a float depth array, got dtype {arr.dtype}")
    return arr


def _write_npy(tmp: Path, depth: NDArray[np.float32]) -> None:
    with open(tmp, "wb") as fh:
        np.save(fh, np.ascontiguousarray(depth, dtype=np.float32), allow_pickle=False)


#: Depth formats by extension (lower case): a short description of each.
DEPTH_FORMATS: dict[str, str] = {
    ".exr": "OpenEXR, float32 channel 'Z', metres",
    ".png": "KITTI 16-bit PNG, value = round(depth·256), 0 = invalid",
    ".npy": "NumPy float32 2-D array, metres",
}
