"""Virtual KITTI 2 adapter: its folder layout, depth PNGs in centimetres, intrinsics.

Layout read (the archives ``vkitti_2.0.3_{rgb,depth,textgt}`` extracted into one root)::

    ROOT/<Scene>/<variation>/frames/depth/Camera_<c>/depth_<frame:05d>.png  uint16, centimetres,
                                                                           65535 = sky (no depth)
    ROOT/<Scene>/<variation>/frames/rgb/Camera_<c>/rgb_<frame:05d>.jpg
    ROOT/<Scene>/<variation>/intrinsic.txt     frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]

``<Scene>`` is ``Scene01`` … ``Scene20``, ``<variation>`` ``clone``, ``fog``, ``15-deg-left`` …
The root may also be one scene or one scene variation (``ROOT/Scene01/clone``). A frame is named
``<Scene>_<variation>_<frame:05d>`` (camera ``c`` other than 0 adds ``_c<c>``), which is what
predictions for it are named by ``rsd eval --gt ROOT`` and ``rsd calibrate --metric ROOT``.

Depth is read with :data:`rsd.io.DEPTH_ENCODINGS` ``["vkitti2"]`` (value / 100 = metres; sky = 0,
invalid): KITTI's /256 would make 10 m read as 3.9 m.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rsd._validate import RsdInputError
from rsd.io import DEPTH_ENCODINGS, DepthEncoding, read_depth

__all__ = ["ENCODING", "VKitti2Dataset", "VKitti2Frame", "is_vkitti2", "layout_encoding"]

#: How Virtual KITTI 2 stores depth.
ENCODING: DepthEncoding = DEPTH_ENCODINGS["vkitti2"]

_DEPTH_FILE = re.compile(r"^depth_(\d{5})\.png$")


@dataclass(frozen=True)
class VKitti2Frame:
    """One depth frame: scene, variation, camera, frame index, and its files."""

    scene: str
    variation: str
    camera: int
    index: int
    depth_path: Path

    @property
    def name(self) -> str:
        """``Scene01_clone_00042`` (``_c1`` appended for camera 1)."""
        base = f"{self.scene}_{self.variation}_{self.index:05d}"
        return base if self.camera == 0 else f"{base}_c{self.camera}"

    @property
    def rgb_path(self) -> Path:
        return (
            self.depth_path.parents[2]
            / "rgb"
            / f"Camera_{self.camera}"
            / f"rgb_{self.index:05d}.jpg"
        )


def _variation_dirs(root: Path) -> list[tuple[str, str, Path]]:
    """(scene, variation, folder) of every scene variation under ``root``."""
    if (root / "frames" / "depth").is_dir():  # one variation: ROOT = Scene01/clone
        return [(root.parent.name, root.name, root)]
    if any((child / "frames" / "depth").is_dir() for child in root.iterdir() if child.is_dir()):
        return [
            (root.name, v.name, v)
            for v in sorted(root.iterdir())
            if (v / "frames" / "depth").is_dir()
        ]
    out = []
    for scene in sorted(p for p in root.iterdir() if p.is_dir()):
        out += [
            (scene.name, v.name, v)
            for v in sorted(scene.iterdir())
            if (v / "frames" / "depth").is_dir()
        ]
    return out


def is_vkitti2(path: Path) -> bool:
    """True when ``path`` is a Virtual KITTI 2 root, scene or scene variation folder."""
    path = Path(path)
    return path.is_dir() and bool(_variation_dirs(path))


def layout_encoding(path: Path) -> DepthEncoding | None:
    """:data:`ENCODING` for a depth file in Virtual KITTI 2's layout
    (``…/frames/depth/Camera_<c>/depth_<n>.png``), else None."""
    p = Path(path)
    if _DEPTH_FILE.match(p.name) and p.parent.name.startswith("Camera_") and p.parents[1].name == "depth" \
            and p.parents[2].name == "frames":  # fmt: skip
        return ENCODING
    return None


class VKitti2Dataset:
    """The depth frames of a Virtual KITTI 2 folder.

    Parameters
    ----------
    root : path
        A root holding ``Scene*/``, one scene, or one scene variation (see the module docstring).
    camera : int, default 0
        ``Camera_0`` (left) or ``Camera_1`` (right).
    variations : sequence of str, optional
        Keep only these variations (e.g. ``("clone",)``); default all found.
    """

    def __init__(
        self, root: str | Path, *, camera: int = 0, variations: tuple[str, ...] | None = None
    ) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise RsdInputError(f"{self.root}: no such Virtual KITTI 2 folder")
        found = _variation_dirs(self.root)
        if not found:
            raise RsdInputError(
                f"{self.root}: expected Virtual KITTI 2's layout <Scene>/<variation>/frames/depth/Camera_{camera}/"
                "depth_NNNNN.png (a root, a scene or a scene variation)"
            )
        self.camera = camera
        self.frames: list[VKitti2Frame] = []
        for scene, variation, folder in found:
            if variations is not None and variation not in variations:
                continue
            depth_dir = folder / "frames" / "depth" / f"Camera_{camera}"
            for f in sorted(depth_dir.glob("depth_*.png")) if depth_dir.is_dir() else []:
                m = _DEPTH_FILE.match(f.name)
                if m:
                    self.frames.append(VKitti2Frame(scene, variation, camera, int(m.group(1)), f))
        if not self.frames:
            raise RsdInputError(f"{self.root}: no depth_NNNNN.png of Camera_{camera} found")

    def __len__(self) -> int:
        return len(self.frames)

    def __iter__(self) -> Iterator[VKitti2Frame]:
        return iter(self.frames)

    def depth_files(self) -> dict[str, Path]:
        """Frame name -> depth PNG, sorted by name (the shape of :func:`rsd.io.list_frames`)."""
        return dict(sorted((f.name, f.depth_path) for f in self.frames))

    def read_depth(self, frame: VKitti2Frame) -> NDArray[np.float32]:
        """Depth in metres, (H, W) float32, sky and missing = 0."""
        return read_depth(frame.depth_path, encoding=ENCODING)

    def intrinsics(self, frame: VKitti2Frame) -> tuple[float, float, float, float] | None:
        """``(fx, fy, cx, cy)`` of the frame from ``intrinsic.txt``, or None when the file is absent."""
        path = frame.depth_path.parents[3] / "intrinsic.txt"
        if not path.is_file():
            return None
        for line in path.read_text().splitlines()[1:]:
            parts = line.split()
            if len(parts) == 6 and int(parts[0]) == frame.index and int(parts[1]) == frame.camera:
                fx, fy, cx, cy = (float(v) for v in parts[2:])
                return fx, fy, cx, cy
        raise RsdInputError(f"{path}: no intrinsics for frame {frame.index}, camera {frame.camera}")
