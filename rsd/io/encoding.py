"""How a depth file's stored values become metres (:class:`DepthEncoding`) and its JSON sidecar.

A PNG's stored value is divided by ``png_scale`` (256 for KITTI, 100 for Virtual KITTI 2's
centimetres, whose 65535 = sky is read as 0, invalid); an EXR's depth is channel ``channel``
(``"Z"``). Files rsd writes record theirs in a JSON sidecar beside them (``NAME.json``, key
``"depth_encoding"``), which :func:`sidecar_encoding` reads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsd._validate import RsdInputError, where
from rsd.io.jsonio import read_json
from rsd.io.paths import PathLike

#: KITTI depth PNG: stored value = round(depth · 256).
PNG_DEPTH_SCALE = 256.0
#: Largest depth a KITTI depth PNG holds, metres (65535 / 256).
PNG_MAX_DEPTH = 65535.0 / PNG_DEPTH_SCALE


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
