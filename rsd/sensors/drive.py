"""The sensors stage over a rendered drive: scan every frame, write KITTI PNGs, masks and JSON.

Output (``docs/dataset-layout.md``)::

    DRIVE/lidar/<mode>/NNNNNN.png           sparse depth, KITTI uint16 (round(depth·256), 0 = none)
    DRIVE/lidar/<mode>/parallax/NNNNNN.png  8-bit mask, 255 = parallax error
    DRIVE/lidar/<mode>/lidar.json           mode, seed, sensor parameters, scan pattern, per-frame facts
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from rsd._validate import check_choice
from rsd.camera import Camera
from rsd.render.raycast import RayCaster
from rsd.sensors.annotated import Incomplete, SweepMemo, Sweeps, scan_annotated
from rsd.sensors.lidar import LidarParams, LidarScan, frame_rng, scan_frame
from rsd.sensors.projection import Rounding
from rsd.sensors.stereo import StereoCheck

__all__ = ["DriveLike", "drive_sweeps", "scan_drive", "scan_drive_frame"]


class DriveLike(Protocol):
    """What the sensors stage reads from a drive (:class:`rsd.datasets.rendered.RenderedDrive`)."""

    camera: Camera
    cam_from_lidar: NDArray[np.float64]

    @property
    def frame_names(self) -> list[str]: ...

    def world_from_cam(self, frame: int | str) -> NDArray[np.float64]: ...

    def read_depth(self, frame: int | str) -> NDArray[np.float32]: ...

    def ray_caster(self, frame: int | str) -> RayCaster: ...


def drive_sweeps(
    drive: DriveLike, frames: int | None = None
) -> tuple[Callable[[int], RayCaster], Callable[[int], bool]]:
    """The scene at any frame of ``drive``, rendered or not, and whether a frame's pose is on its road.

    Parameters
    ----------
    drive : DriveLike
    frames : int, optional
        Frames of the drive (default: ``len(drive.frame_names)``).

    Returns
    -------
    caster_at : callable
        ``caster_at(j)``: ``drive.ray_caster(j)`` for a frame of the drive; for any other ``j``, a
        Mitsuba drive's scene moved to frame ``j``'s time (its vehicles where they are then, the
        same Mitsuba scene), or the nearest frame's caster for a caster without time (a static
        analytic scene).
    built : callable
        ``built(j)``: whether frame ``j``'s camera lies on the scene's built road,
        ``Scene.extent[0] ≤ x ≤ Scene.extent[1]`` (x along the drive); always True for a
        caster without a scene.
    """
    from rsd.render.casters import MitsubaRayCaster

    n = len(drive.frame_names) if frames is None else int(frames)

    def caster_at(j: int) -> RayCaster:
        if 0 <= j < n:
            return drive.ray_caster(j)
        base = drive.ray_caster(min(max(j, 0), n - 1))
        if isinstance(base, MitsubaRayCaster):
            return MitsubaRayCaster(base.scene, j, mitsuba_scene=base.mitsuba)
        return base

    def built(j: int) -> bool:
        base = drive.ray_caster(min(max(j, 0), n - 1))
        if not isinstance(base, MitsubaRayCaster):
            return True
        x0, x1 = base.scene.extent
        return bool(x0 <= base.scene.world_from_cam(j)[0, 3] <= x1)

    return caster_at, built


def scan_drive_frame(
    drive: DriveLike,
    index: int,
    *,
    mode: Literal["raw", "annotated"] = "raw",
    seed: int = 0,
    params: LidarParams | None = None,
    window: int = 5,
    rounding: Rounding = "kitti",
    stereo: StereoCheck | None = None,
    incomplete: Incomplete = "keep",
    sweeps: Sweeps = "trajectory",
    memo: SweepMemo | None = None,
) -> LidarScan:
    """Scan frame ``index`` of ``drive`` in ``mode`` (``raw``: :func:`scan_frame` with
    :func:`frame_rng` ``(seed, index)``; ``annotated``: :func:`scan_annotated` with ``stereo``,
    ``incomplete`` and ``sweeps``, the sweeps along the drive's trajectory from
    :func:`drive_sweeps`), using the drive's exact depth for the parallax test (and as the source of
    the annotated mode's stereo estimate). ``memo`` (one per drive) keeps traced sweeps for the
    drive's next frames (:class:`rsd.sensors.SweepMemo`)."""
    check_choice(mode, ("raw", "annotated"), name="mode")
    exact = drive.read_depth(index)
    if mode == "raw":
        return scan_frame(
            drive.ray_caster(index),
            drive.camera,
            drive.world_from_cam(index),
            drive.cam_from_lidar,
            rng=frame_rng(seed, index),
            params=params,
            exact_depth=exact,
            rounding=rounding,
        )
    poses = [drive.world_from_cam(i) for i in range(len(drive.frame_names))]
    caster_at, built = drive_sweeps(drive, len(poses))
    return scan_annotated(
        caster_at,
        drive.camera,
        poses,
        drive.cam_from_lidar,
        index,
        seed=seed,
        window=window,
        params=params,
        exact_depth=exact,
        rounding=rounding,
        stereo=stereo,
        incomplete=incomplete,
        sweeps=sweeps,
        built=built,
        memo=memo,
    )


def scan_drive(
    drive: DriveLike,
    root: str | Path,
    *,
    mode: Literal["raw", "annotated"] = "raw",
    seed: int = 0,
    params: LidarParams | None = None,
    window: int = 5,
    rounding: Rounding = "kitti",
    stereo: StereoCheck | None = None,
    incomplete: Incomplete = "keep",
    frames: Sequence[int] | None = None,
    command: str | None = None,
    wrap: Callable[[Sequence[int]], Any] | None = None,
) -> dict[str, Any]:
    """Scan frames of ``drive`` and write them under ``root/lidar/<mode>/``; returns the JSON record.

    ``wrap`` may wrap the frame indices (a progress bar).
    """
    from rsd.io import write_depth, write_json_atomic, write_labels

    params = params or LidarParams()
    out = Path(root) / "lidar" / mode
    indices = list(range(len(drive.frame_names))) if frames is None else list(frames)
    per_frame: dict[str, Any] = {}
    pattern: dict[str, Any] = {}
    memo = SweepMemo(maxsize=2 * window + 2)  # consecutive frames share all sweeps but one
    for i in wrap(indices) if wrap else indices:
        scan = scan_drive_frame(
            drive,
            i,
            mode=mode,
            seed=seed,
            params=params,
            window=window,
            rounding=rounding,
            stereo=stereo,
            incomplete=incomplete,
            memo=memo,
        )
        name = drive.frame_names[i]
        write_depth(out / f"{name}.png", scan.depth, png_overflow="clip")
        write_labels(out / "parallax" / f"{name}.png", scan.parallax.astype(np.uint8) * 255)
        meta = scan.metadata()
        pattern = meta.pop("pattern")
        meta.pop("params")
        per_frame[name] = meta
    densities = [m["density_garg"] for m in per_frame.values()]
    record = {
        "mode": mode,
        "seed": seed,
        "rounding": rounding,
        "window": window if mode == "annotated" else 0,
        "incomplete": incomplete if mode == "annotated" else None,
        "stereo": (stereo or StereoCheck()).to_dict() if mode == "annotated" else None,
        "command": command,
        "params": params.to_dict(),
        "pattern": pattern,
        "density_garg_mean": float(np.mean(densities)) if densities else 0.0,
        "density_full_mean": float(np.mean([m["density_full"] for m in per_frame.values()]))
        if per_frame
        else 0.0,
        "parallax_fraction_mean": float(
            np.mean([m["parallax_pixels"] / max(1, m["pixels"]) for m in per_frame.values()])
        )
        if per_frame
        else 0.0,
        "frames": per_frame,
    }
    # Merge with frames written by earlier runs of the same settings.
    path = out / "lidar.json"
    if path.is_file():
        from rsd.io import read_json

        old = read_json(path)
        if all(
            old.get(k) == record[k]
            for k in ("mode", "seed", "rounding", "window", "incomplete", "stereo", "params")
        ):
            record["frames"] = {**old.get("frames", {}), **per_frame}
    write_json_atomic(path, record)
    return record
