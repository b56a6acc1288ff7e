"""Depth maps: :func:`read_depth`, :func:`read_depth_stack` and :func:`write_depth` (checked, atomic)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import RsdInputError, check_array, check_choice
from rsd.io.atomic import _atomic_target
from rsd.io.encoding import DepthEncoding
from rsd.io.formats import (
    DEPTH_FORMATS,
    _read_exr,
    _read_npy,
    _read_png_depth,
    _verify_exr,
    _write_exr,
    _write_npy,
    _write_png_depth,
)
from rsd.io.paths import PathLike, _existing, _path, _suffix
from rsd.io.values import (
    NEGATIVE_POLICIES,
    NONFINITE_POLICIES,
    PNG_OVERFLOW_POLICIES,
    sanitize_depth,
)


def _check_shape(arr: NDArray[Any], expected: tuple[int, int] | None, path: Path) -> None:
    if arr.ndim != 2:
        raise RsdInputError(f"{path}: expected a 2-D depth map (H, W), got shape {arr.shape}")
    if arr.size == 0:
        raise RsdInputError(f"{path}: expected a non-empty depth map, got shape {arr.shape}")
    if expected is not None and tuple(arr.shape) != tuple(expected):
        raise RsdInputError(f"{path}: expected shape {tuple(expected)}, got {arr.shape}")


def read_depth(
    path: PathLike,
    *,
    nonfinite: str = "zero",
    negative: str = "zero",
    expected_shape: tuple[int, int] | None = None,
    channel: str | None = None,
    encoding: DepthEncoding | None = None,
) -> NDArray[np.float32]:
    """Read a depth map from ``.exr``, ``.png`` (KITTI uint16) or ``.npy``.

    Parameters
    ----------
    path : path
        The file; its extension picks the format (:data:`DEPTH_FORMATS`).
    nonfinite : {"zero", "raise"}, default "zero"
        What to do with NaN/inf values (see the module docstring).
    negative : {"zero", "raise", "keep"}, default "zero"
        What to do with negative values; ``"keep"`` for relative (affine-invariant) maps.
    expected_shape : (H, W), optional
        Raise unless the map has this shape.
    channel : str, optional
        EXR channel to read (default: ``encoding.channel``, ``"Z"``).
    encoding : DepthEncoding, optional
        How stored values become metres (default KITTI's: PNG value / 256, EXR channel "Z").
        The caller picks it, e.g. from :data:`DEPTH_ENCODINGS` or :func:`sidecar_encoding`.

    Returns
    -------
    ndarray of shape (H, W), float32, metres, 0 = invalid, finite

    Raises
    ------
    RsdInputError
        Missing, corrupt or truncated file; wrong dtype (8-bit or colour PNG, integer EXR or
        .npy); not 2-D or not ``expected_shape``; NaN/inf or negative values under ``"raise"``.
    """
    check_choice(nonfinite, NONFINITE_POLICIES, name="nonfinite")
    check_choice(negative, NEGATIVE_POLICIES, name="negative")
    ext = _suffix(_path(path), DEPTH_FORMATS, "depth")
    p = _existing(path)
    enc = encoding or DepthEncoding()
    if ext == ".exr":
        raw = _read_exr(p, channel or enc.channel)
    elif ext == ".png":
        raw = _read_png_depth(p, enc)
    else:
        raw = _read_npy(p)
    _check_shape(raw, expected_shape, p)
    return sanitize_depth(raw, nonfinite=nonfinite, negative=negative, source=p)


#: Files that hold several frames: a 3-D .npy, or an .npz (e.g. monodepth2's gt_depths.npz).
STACK_FORMATS = (".npy", ".npz")


def read_depth_stack(
    path: PathLike,
    *,
    allow_pickle: bool = False,
    nonfinite: str = "zero",
    negative: str = "zero",
) -> list[NDArray[np.float32]]:
    """Read the frames of a stacked depth file: a ``(N, H, W)`` float ``.npy``, or an ``.npz``
    whose array (``data``, or its only array) is ``(N, H, W)`` float or, as monodepth2's
    ``gt_depths.npz``, a 1-D object array of ``(H, W)`` maps of differing sizes.

    Parameters
    ----------
    path : path
    allow_pickle : bool, default False
        Object arrays are pickles and can run code when loaded: they are refused unless the
        caller trusts the file.
    nonfinite, negative : str
        Value policy per frame, as for :func:`read_depth`.

    Returns
    -------
    list of ndarray of shape (H, W), float32
    """
    p = _existing(path)
    ext = _suffix(p, dict.fromkeys(STACK_FORMATS), "stacked depth")
    try:
        loaded = np.load(p, allow_pickle=allow_pickle, encoding="latin1")
        if ext == ".npz":
            with loaded as archive:
                names = list(archive.files)
                key = "data" if "data" in names else (names[0] if len(names) == 1 else None)
                if key is None:
                    raise RsdInputError(
                        f"{p}: expected an array named 'data' (or a single array), found {names}"
                    )
                arr = archive[key]
        else:
            arr = loaded
    except RsdInputError:
        raise
    except ValueError as exc:
        if "pickle" in str(exc).lower():
            raise RsdInputError(
                f"{p}: holds a pickled object array (as monodepth2's gt_depths.npz); loading a pickle can "
                "run code, so it is refused unless you trust the file (--allow-pickle)"
            ) from exc
        raise RsdInputError(f"{p}: not a readable {ext} file: {exc}") from exc
    except Exception as exc:
        raise RsdInputError(
            f"{p}: not a readable {ext} file (corrupt or truncated?): {exc}"
        ) from exc
    if arr.dtype == object:
        frames = list(arr)
    elif arr.ndim == 3:
        frames = list(arr)
    else:
        raise RsdInputError(f"{p}: expected a stack of depth maps (N, H, W), got shape {arr.shape}")
    out = []
    for i, frame in enumerate(frames):
        frame = np.asarray(frame)
        src = Path(f"{p}[{i}]")
        if frame.ndim != 2 or frame.dtype.kind != "f":
            raise RsdInputError(
                f"{src}: expected a 2-D float depth map, got shape {frame.shape}, dtype {frame.dtype}"
            )
        out.append(sanitize_depth(frame, nonfinite=nonfinite, negative=negative, source=src))
    return out


def write_depth(
    path: PathLike,
    depth: ArrayLike,
    *,
    expected_shape: tuple[int, int] | None = None,
    nonfinite: str = "zero",
    negative: str = "zero",
    png_overflow: str = "raise",
) -> Path:
    """Write a depth map atomically as ``.exr``, ``.png`` (KITTI uint16) or ``.npy``.

    Parameters
    ----------
    path : path
        Target file; its extension picks the format. Parent folders are created.
    depth : ndarray of shape (H, W), float, metres, 0 = invalid
    expected_shape : (H, W), optional
        Raise (before writing anything) unless ``depth`` has this shape.
    nonfinite, negative : str
        Value policy as for :func:`read_depth`, applied before writing.
    png_overflow : {"raise", "clip"}, default "raise"
        For ``.png``: depths above :data:`PNG_MAX_DEPTH` raise, or are clipped with a warning.

    Returns
    -------
    Path
        The written file.
    """
    check_choice(png_overflow, PNG_OVERFLOW_POLICIES, name="png_overflow")
    p = _path(path)
    ext = _suffix(p, DEPTH_FORMATS, "depth")
    arr = check_array(depth, name="depth", dtype_kind="fiu", source=p)
    _check_shape(arr, expected_shape, p)
    clean = sanitize_depth(arr, nonfinite=nonfinite, negative=negative, source=p)
    writers: dict[str, Callable[[Path], None]] = {
        ".exr": lambda tmp: _write_exr(tmp, clean),
        ".png": lambda tmp: _write_png_depth(tmp, clean, overflow=png_overflow, source=p),
        ".npy": lambda tmp: _write_npy(tmp, clean),
    }
    verify = (lambda tmp: _verify_exr(tmp, clean.shape)) if ext == ".exr" else None
    with _atomic_target(p, verify=verify) as tmp:
        writers[ext](tmp)
    return p
