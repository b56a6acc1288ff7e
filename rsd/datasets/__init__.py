"""Datasets on disk: rendered drives (writer and reader) and the KITTI adapter (:mod:`rsd.datasets.kitti`).

The rendered-drive names load :mod:`rsd.datasets.rendered` (and with it Mitsuba's wrappers and
trimesh, ~2 s) on first use, so that importing the KITTI adapter alone stays light.
"""

from __future__ import annotations

from rsd._lazy import lazy_names

__all__ = ["FORMAT", "FRAME_FOLDERS", "DriveResult", "RenderedDrive", "frame_name", "render_drive"]

__getattr__, __dir__ = lazy_names(__name__, dict.fromkeys(__all__, "rendered"))
