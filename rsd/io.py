"""Depth, image, label and JSON files: read with validation, write atomically.

Depth formats (chosen by the file extension, see :data:`DEPTH_FORMATS`):

* ``.exr`` — OpenEXR, one float32 channel ``"Z"`` (metres; 0 = invalid), ZIP-compressed on write.
  Half-float files are read and widened to float32; integer channels are rejected.
* ``.png`` — KITTI's depth format: 16-bit single-channel PNG, value = round(depth·256) with
  round-half-to-even (``numpy.rint``), 0 = invalid; read back as value / 256. The largest depth
  it can hold is 65535/256 ≈ 255.996 m; larger depths raise on write unless ``png_overflow="clip"``
  (clipped to 65535/256 with a warning). Depths below 1/512 m round to 0 and become invalid.
  8-bit, multi-channel or palette PNGs are rejected.
* ``.npy`` — a 2-D float array (float16/32/64; saved as float32). Integer, bool, object and
  structured arrays are rejected; pickles are never loaded.

Encodings on read (:class:`DepthEncoding`, :data:`DEPTH_ENCODINGS`): a PNG's stored value is
divided by ``png_scale`` (256 for KITTI, 100 for Virtual KITTI 2's centimetres, whose 65535 =
sky is read as 0, invalid); an EXR's depth is channel ``channel`` (``"Z"``). Files rsd writes
record theirs in a JSON sidecar beside them (``NAME.json``, key ``"depth_encoding"``), which
:func:`sidecar_encoding` reads. Stacks of frames, a 3-D ``(N, H, W)`` ``.npy`` or an ``.npz`` such
as monodepth2's ``gt_depths.npz``, are read by :func:`read_depth_stack`.

Value policy, on read and on write: NaN/inf (``nonfinite``) and negative depths (``negative``) are
counted; ``"zero"`` (default) sets them to 0 (invalid) with a :class:`DepthValueWarning` naming
the file and the count, ``"raise"`` raises :class:`~rsd._validate.RsdInputError`. ``negative``
also accepts ``"keep"``, for affine-invariant *relative* maps where negative values are legal.
NaN/inf never leave this module.

Every error is an :class:`~rsd._validate.RsdInputError` whose message starts with the file name
and says what was expected and what came. Writes go to a temporary file in the target folder,
which is flushed to disk (``fsync``), checked (non-empty; EXR files are read back, since the
OpenEXR binding reports no error when the disk fills up) and renamed onto the target
(``os.replace``, atomic on POSIX), so a reader never sees half a file and a failed write leaves
the target as it was; missing parent folders are created. A write that fails for a reason of the
file system (disk full, read-only, no permission, the target is a folder) raises
:class:`~rsd._validate.RsdOutputError` naming the path and the cause. JSON is written strict:
NaN and ±inf become ``null``.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import tempfile
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import (
    RsdInputError,
    RsdOutputError,
    _nearly_full,
    check_array,
    check_choice,
    output_error,
    where,
)

__all__ = [
    "DEPTH_ENCODINGS",
    "DEPTH_FORMATS",
    "PNG_DEPTH_SCALE",
    "PNG_MAX_DEPTH",
    "DepthEncoding",
    "DepthValueWarning",
    "FrameMatch",
    "json_text",
    "list_frames",
    "match_frames",
    "read_depth",
    "read_depth_stack",
    "read_json",
    "read_labels",
    "read_rgb",
    "sanitize_depth",
    "sidecar_encoding",
    "write_bytes_atomic",
    "write_depth",
    "write_json_atomic",
    "write_labels",
    "write_rgb",
]

#: KITTI depth PNG: stored value = round(depth · 256).
PNG_DEPTH_SCALE = 256.0
#: Largest depth a KITTI depth PNG holds, metres (65535 / 256).
PNG_MAX_DEPTH = 65535.0 / PNG_DEPTH_SCALE

PathLike = str | os.PathLike[str]

NONFINITE_POLICIES = ("zero", "raise")
NEGATIVE_POLICIES = ("zero", "raise", "keep")
PNG_OVERFLOW_POLICIES = ("raise", "clip")


class DepthValueWarning(UserWarning):
    """Depth values were changed by policy (NaN/inf or negative set to 0, PNG overflow clipped)."""


# ---------------------------------------------------------------------------------------------
# value policy


def sanitize_depth(
    depth: ArrayLike,
    *,
    nonfinite: str = "zero",
    negative: str = "zero",
    source: PathLike | None = None,
) -> NDArray[np.float32]:
    """Apply the NaN/inf and negative-value policy; return a float32 (H, W) copy-free when clean.

    Parameters
    ----------
    depth : ndarray of shape (H, W), float, metres
    nonfinite : {"zero", "raise"}, default "zero"
        NaN and ±inf: set to 0 with a :class:`DepthValueWarning`, or raise.
    negative : {"zero", "raise", "keep"}, default "zero"
        Negative values: set to 0 with a warning, raise, or keep (relative maps only).
    source : path, optional
        File the values belong to, for messages.

    Returns
    -------
    ndarray of shape (H, W), float32, finite
    """
    check_choice(nonfinite, NONFINITE_POLICIES, name="nonfinite")
    check_choice(negative, NEGATIVE_POLICIES, name="negative")
    src = None if source is None else Path(source)
    arr = check_array(depth, name="depth", ndim=2, dtype_kind="fiu", source=src)
    with np.errstate(over="ignore"):  # float64 beyond float32's range becomes inf, handled below
        out = arr.astype(np.float32, copy=False)
    prefix = where(src)
    bad = ~np.isfinite(out)
    n_bad = int(np.count_nonzero(bad))
    if n_bad:
        if nonfinite == "raise":
            raise RsdInputError(
                f"{prefix}depth: expected finite values, got {n_bad} NaN/inf pixels"
            )
        out = out.copy() if out is arr else out
        out[bad] = 0.0
        warnings.warn(
            f"{prefix}{n_bad} NaN/inf depth pixels set to 0 (invalid)",
            DepthValueWarning,
            stacklevel=3,
        )
    if negative != "keep":
        neg = out < 0
        n_neg = int(np.count_nonzero(neg))
        if n_neg:
            if negative == "raise":
                raise RsdInputError(
                    f"{prefix}depth: expected values >= 0, got {n_neg} negative pixels"
                )
            out = out.copy() if out is arr else out
            out[neg] = 0.0
            warnings.warn(
                f"{prefix}{n_neg} negative depth pixels set to 0 (invalid)",
                DepthValueWarning,
                stacklevel=3,
            )
    return out


# ---------------------------------------------------------------------------------------------
# atomic writes


def _free_bytes(folder: Path) -> int | None:
    try:
        st = os.statvfs(folder)
    except (OSError, AttributeError):
        return None
    return st.f_bavail * st.f_frsize


def _fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (POSIX; a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _check_written(
    tmp: Path, path: Path, verify: Callable[[Path], None] | None, *, nonempty: bool
) -> None:
    """fsync ``tmp`` and check it is not empty (and passes ``verify``); raise RsdOutputError."""
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
        size = os.fstat(fh.fileno()).st_size
    try:
        if nonempty and size == 0:
            raise RsdInputError("the writer produced an empty file")
        if verify is not None:
            verify(tmp)
    except RsdInputError as exc:
        free = _free_bytes(tmp.parent)
        full = free is not None and free < max(4096, size)
        cause = "disk full (no space left on the device)" if full else f"incomplete file ({exc})"
        raise RsdOutputError(f"{path}: cannot write: {cause}") from exc


@contextlib.contextmanager
def _atomic_target(
    path: Path, *, verify: Callable[[Path], None] | None = None, nonempty: bool = True
) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it onto ``path`` if the block succeeds.

    The block writes the temporary file; it is then flushed to disk (``fsync``), checked to be
    non-empty and to pass ``verify`` (a read-back, for writers that fail silently, e.g. OpenEXR
    on a full disk), and renamed onto ``path``. On any failure the temporary file is removed and
    ``path`` is left as it was. An ``OSError`` (disk full, read-only file system, no permission,
    ``path`` is a folder) becomes :class:`~rsd._validate.RsdOutputError` naming the path and cause.
    """
    try:
        if path.is_dir():
            raise RsdOutputError(f"{path}: cannot write: is a folder, expected a file")
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except RsdOutputError:
        raise
    except FileExistsError as exc:  # mkdir: a parent path exists as a file
        raise output_error(
            path, NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR))
        ) from exc
    except OSError as exc:
        raise output_error(path, exc) from exc
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        _check_written(tmp, path, verify, nonempty=nonempty)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; outputs are ordinary data files
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError) and not isinstance(exc, RsdOutputError):
            raise output_error(path, exc) from exc
        raise
    _fsync_dir(path.parent)


def write_bytes_atomic(path: PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename).

    Raises
    ------
    RsdOutputError
        Disk full, read-only file system, no permission, or ``path`` is a folder.
    """
    p = _path(path)
    with _atomic_target(p, nonempty=bool(data)) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
    return p


def _suffix(path: Path, known: Mapping[str, Any], what: str) -> str:
    ext = path.suffix.lower()
    if ext not in known:
        raise RsdInputError(
            f"{path}: unknown {what} format {ext or '(no extension)'!r}; known: {', '.join(known)}"
        )
    return ext


def _path(path: Any, *, name: str = "path") -> Path:
    """``path`` as a Path; anything but a str or an os.PathLike of str raises RsdInputError."""
    if isinstance(path, str) and path:
        return Path(path)
    if isinstance(path, os.PathLike):
        value = os.fspath(path)
        if isinstance(value, str) and value:
            return Path(value)
    raise RsdInputError(
        f"{name}: expected a file path (str or Path), got {type(path).__name__} {path!r:.40}"
    )


def _existing(path: PathLike) -> Path:
    p = _path(path)
    if not p.is_file():
        raise RsdInputError(f"{p}: no such file" if not p.exists() else f"{p}: not a regular file")
    return p


# ---------------------------------------------------------------------------------------------
# depth formats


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


@dataclass(frozen=True)
class DepthEncoding:
    """How the stored values of a depth file become metres.

    Attributes
    ----------
    png_scale : float, default 256
        A 16-bit PNG's value divided by this is the depth in metres (KITTI: 256; Virtual KITTI 2
        stores centimetres: 100).
    png_invalid : tuple of int, default ()
        Stored PNG values that mean "no depth" besides 0 (Virtual KITTI 2's sky: 65535).
    channel : str, default "Z"
        The EXR channel holding depth.
    """

    png_scale: float = 256.0
    png_invalid: tuple[int, ...] = ()
    channel: str = "Z"

    def __post_init__(self) -> None:
        if not (
            isinstance(self.png_scale, (int, float))
            and self.png_scale > 0
            and np.isfinite(self.png_scale)
        ):
            raise RsdInputError(
                f"depth encoding: png_scale must be a positive number, got {self.png_scale!r}"
            )
        if not self.channel:
            raise RsdInputError("depth encoding: channel must be a non-empty EXR channel name")

    def to_dict(self) -> dict[str, Any]:
        """The ``"depth_encoding"`` entry of a sidecar."""
        return {
            "png_scale": float(self.png_scale),
            "png_invalid": list(self.png_invalid),
            "channel": self.channel,
        }

    @classmethod
    def from_dict(cls, data: Any, *, source: PathLike | None = None) -> DepthEncoding:
        """Inverse of :meth:`to_dict`; unknown keys or wrong types raise naming ``source``."""
        prefix = where(None if source is None else Path(source))
        if not isinstance(data, dict) or set(data) - {"png_scale", "png_invalid", "channel"}:
            raise RsdInputError(
                f"{prefix}depth_encoding: expected an object with png_scale, png_invalid, channel; got {data!r}"
            )
        try:
            return cls(
                png_scale=float(data.get("png_scale", 256.0)),
                png_invalid=tuple(int(v) for v in data.get("png_invalid", ())),
                channel=str(data.get("channel", "Z")),
            )
        except (TypeError, ValueError) as exc:
            raise RsdInputError(f"{prefix}depth_encoding: {exc}") from exc


#: Named encodings (``--depth-format``): KITTI's depth·256 PNGs and Virtual KITTI 2's centimetres.
DEPTH_ENCODINGS: dict[str, DepthEncoding] = {
    "kitti": DepthEncoding(),
    "vkitti2": DepthEncoding(png_scale=100.0, png_invalid=(65535,)),
}


def sidecar_encoding(path: PathLike) -> DepthEncoding | None:
    """The encoding recorded in ``path``'s JSON sidecar (``NAME.json``, key ``"depth_encoding"``),
    or None when there is no sidecar or it records none."""
    side = Path(path).with_suffix(".json")
    if not side.is_file() or side == Path(path):
        return None
    data = read_json(side)
    if not isinstance(data, dict) or "depth_encoding" not in data:
        return None
    return DepthEncoding.from_dict(data["depth_encoding"], source=side)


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


# ---------------------------------------------------------------------------------------------
# RGB and labels (8-bit PNG)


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


# ---------------------------------------------------------------------------------------------
# JSON


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serialisable")


def _finite(obj: Any) -> Any:
    """``obj`` with NaN/inf floats (Python, numpy, inside containers and arrays) as ``None``."""
    if isinstance(obj, float | np.floating):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, Mapping):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def json_text(
    obj: Any, *, indent: int | None = 2, sort_keys: bool = False, source: PathLike | None = None
) -> str:
    """``obj`` as strict JSON text (RFC 8259): NaN and ±inf become ``null``.

    numpy scalars and arrays and paths are converted; anything else not JSON-serialisable
    raises :class:`~rsd._validate.RsdInputError` (naming ``source`` when given).
    """
    try:
        return json.dumps(
            _finite(obj), indent=indent, default=_json_default, sort_keys=sort_keys, allow_nan=False
        )
    except (TypeError, ValueError) as exc:
        raise RsdInputError(
            f"{where(None if source is None else Path(source))}cannot write as JSON: {exc}"
        ) from exc


def write_json_atomic(path: PathLike, obj: Any, *, indent: int | None = 2) -> Path:
    """Write ``obj`` as strict JSON atomically (see :func:`json_text`: NaN/inf become ``null``).

    Raises
    ------
    RsdInputError
        ``obj`` is not JSON-serialisable.
    RsdOutputError
        Disk full, read-only file system, no permission, or ``path`` is a folder.
    """
    p = _path(path)
    text = json_text(obj, indent=indent, source=p)
    with _atomic_target(p) as tmp:
        tmp.write_text(text + "\n", encoding="utf-8")
    return p


def read_json(path: PathLike) -> Any:
    """Read a JSON file; a missing file or a syntax error raises an error naming the file."""
    p = _existing(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise RsdInputError(
            f"{p}: invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from exc
    except UnicodeDecodeError as exc:
        raise RsdInputError(f"{p}: not a UTF-8 text file") from exc


# ---------------------------------------------------------------------------------------------
# frame folders


def list_frames(
    folder: PathLike, *, suffixes: Sequence[str] = tuple(DEPTH_FORMATS)
) -> dict[str, Path]:
    """Files of ``folder`` with one of ``suffixes``, keyed by stem, sorted by stem.

    Hidden files (a leading dot, e.g. unfinished atomic writes) and sub-folders are ignored. Two
    files with the same stem (``0001.png`` and ``0001.exr``) raise, naming both.
    """
    d = _path(folder, name="folder")
    if not d.is_dir():
        raise RsdInputError(f"{d}: no such folder")
    wanted = {s.lower() for s in suffixes}
    frames: dict[str, Path] = {}
    for entry in sorted(d.iterdir()):
        if entry.name.startswith(".") or not entry.is_file() or entry.suffix.lower() not in wanted:
            continue
        if entry.stem in frames:
            raise RsdInputError(
                f"{d}: two files for frame {entry.stem!r}: {frames[entry.stem].name} and {entry.name}"
            )
        frames[entry.stem] = entry
    return dict(sorted(frames.items()))


@dataclass(frozen=True)
class FrameMatch:
    """Frames matched by stem between two folders."""

    pairs: list[tuple[str, Path, Path]]
    """(stem, left file, right file) for every stem in both, sorted by stem."""
    only_left: list[str]
    """Stems found only on the left."""
    only_right: list[str]
    """Stems found only on the right."""

    @property
    def complete(self) -> bool:
        """True when every frame has its partner."""
        return not self.only_left and not self.only_right


def match_frames(left: Mapping[str, Path], right: Mapping[str, Path]) -> FrameMatch:
    """Match two :func:`list_frames` results by stem."""
    pairs = [(stem, left[stem], right[stem]) for stem in sorted(left) if stem in right]
    return FrameMatch(
        pairs=pairs,
        only_left=sorted(set(left) - set(right)),
        only_right=sorted(set(right) - set(left)),
    )
