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

The package, one module per concept (everything is re-exported here, so ``from rsd.io import
read_depth`` is the import to use):

* :mod:`rsd.io.depth` — :func:`read_depth`, :func:`read_depth_stack`, :func:`write_depth`;
* :mod:`rsd.io.formats` — the EXR, PNG and ``.npy`` readers and writers (:data:`DEPTH_FORMATS`);
* :mod:`rsd.io.encoding` — :class:`DepthEncoding`, :data:`DEPTH_ENCODINGS`, the JSON sidecar;
* :mod:`rsd.io.values` — the value policy (:func:`sanitize_depth`, :class:`DepthValueWarning`);
* :mod:`rsd.io.images` — 8-bit RGB and class-id label PNGs;
* :mod:`rsd.io.jsonio` — strict JSON text, atomic JSON writes, JSON reads;
* :mod:`rsd.io.frames` — frame folders (:func:`list_frames`, :func:`match_frames`);
* :mod:`rsd.io.atomic` — the atomic write itself (:func:`write_bytes_atomic`);
* :mod:`rsd.io.paths` — path arguments checked into paths.
"""

from __future__ import annotations

from rsd.io.atomic import write_bytes_atomic
from rsd.io.depth import read_depth, read_depth_stack, write_depth
from rsd.io.encoding import (
    DEPTH_ENCODINGS,
    PNG_DEPTH_SCALE,
    PNG_MAX_DEPTH,
    DepthEncoding,
    sidecar_encoding,
)
from rsd.io.formats import DEPTH_FORMATS
from rsd.io.frames import FrameMatch, list_frames, match_frames
from rsd.io.images import read_labels, read_rgb, write_labels, write_rgb
from rsd.io.jsonio import json_text, read_json, write_json_atomic
from rsd.io.values import DepthValueWarning, sanitize_depth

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
