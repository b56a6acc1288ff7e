"""Datasets on disk: rendered drives (writer and reader) and the KITTI adapter (:mod:`rsd.datasets.kitti`).

The rendered-drive names load :mod:`rsd.datasets.rendered` (and with it Mitsuba's wrappers and
trimesh, ~2 s) on first use, so that importing the KITTI adapter alone stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["FORMAT", "FRAME_FOLDERS", "DriveResult", "RenderedDrive", "frame_name", "render_drive"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        return getattr(importlib.import_module("rsd.datasets.rendered"), name)
    raise AttributeError(f"module 'rsd.datasets' has no attribute {name!r}")
