"""Export rendered drives in KITTI's layout and file formats, so KITTI tools (and rsd's own KITTI
adapter, :mod:`rsd.datasets.kitti`) read them as if they were KITTI.

Layout written under ``OUT`` (``D`` = a date folder, ``K`` = a drive, ``F`` = a frame index)::

    OUT/D/calib_cam_to_cam.txt        S/K/D/R/T and S_rect/R_rect/P_rect of cameras 00-03
    OUT/D/calib_velo_to_cam.txt       R, T: LiDAR -> rectified camera 0 (= the rendered camera)
    OUT/D/K/image_02/data/F.png       8-bit RGB, the rendered bytes unchanged
    OUT/D/K/image_02/timestamps.txt   one line per frame index, D + the frame's time
    OUT/D/K/velodyne_points/data/F.bin   float32 x, y, z, reflectance (only with ``velodyne``)
    OUT/data_depth_annotated/train/K/proj_depth/groundtruth/image_02/F.png   uint16, depth·256
    OUT/rsd_export_files.txt          split file: ``D/K F l`` per frame (Eigen-split format)
    OUT/rsd_export.json               provenance: source drives, names, GT source, conventions

with ``F`` written ``%010d``, ``D`` = ``YYYY_MM_DD`` (``date``, one day later for each further
calibration) and ``K`` = ``D_drive_NNNN_sync`` (drives numbered from 1 in the order given).
Drives with identical calibrations share a date folder, as KITTI's drives of one day do.

Calibration and the pixel convention
------------------------------------
rsd places pixel ``u`` on ``[u, u+1)`` (:mod:`rsd.camera`), and its default camera *is* KITTI's
published cam 2 (``Camera.kitti()`` takes ``P_rect_02``'s ``fx, fy, cx, cy`` unchanged), so rsd
reads KITTI's ``P_rect`` in rsd's own image coordinates. The export keeps that mapping and writes
the camera's ``fx, fy, cx, cy`` into ``P_rect_02`` **unchanged** (no ±0.5): the round trip
camera → ``P_rect_02`` → :meth:`KittiCalibration.camera` is exact, and a KITTI tool's
``round(x) − 1`` pixel rule applied to the exported Velodyne points reproduces rsd's
``rounding="kitti"`` projection (:mod:`rsd.sensors.projection`) — the half-pixel up-left shift of
KITTI's rule is part of what rsd emulates, not something the export adds or removes. (Reading
KITTI's ``P`` as 1-based MATLAB coordinates would instead mean ``cx_rsd = cx_KITTI − 0.5``; rsd
does not, anywhere.) Numbers are written in the shortest scientific notation that reads back
bit-exactly (``numpy.format_float_scientific(unique=True)``), e.g. ``7.215377e+02``.

Geometry: rectified camera 0 is the rendered camera itself (``R_rect_00 = I``,
``P_rect_02 = P_rect_00 = [K | 0]``), so ``calib_velo_to_cam.txt`` holds ``cam_from_lidar``
unchanged and ``P_rect_02 · R_rect_00 · [R | T]`` is exactly rsd's LiDAR-to-image projection.
Cameras 01 and 03 are a virtual right camera 0.54 m to the right (KITTI's stereo baseline,
``P_rect_03[0, 3] = −0.54·fx``) so tools that read all four cameras work; no image is written
for them. There is no ``calib_imu_to_velo.txt`` and no ``oxts/`` (rsd has no IMU).

Ground truth
------------
``gt="auto"`` (default) exports the emulated annotated LiDAR of ``DRIVE/lidar/annotated`` when the
drive has it for every frame, else the exact depth; ``"annotated"`` requires it; ``"exact"``
copies ``DRIVE/depth_png`` (the exact depth already in KITTI's uint16 format) byte for byte.
Annotated maps already in KITTI's PNG format (what ``rsd sensors lidar`` writes) are copied byte
for byte; ``.exr``/``.npy`` maps are written with :func:`rsd.io.write_depth` as KITTI PNGs
(``round(d·256)``).

Velodyne scans: rendered drives store no LiDAR point clouds, so ``velodyne_points`` is skipped
(and the export says so) unless ``velodyne=True``, which emulates one raw HDL-64E sweep per frame
(:func:`rsd.sensors.scan_frame`, Mitsuba ray casting, ``lidar_seed``) and writes its points in the
LiDAR frame; the sweep covers the camera's field of view ±5° (not 360°) and the reflectance
column is 0 (the emulation has no intensity).

Long because: :func:`export_kitti` writes one layout (above), and the KITTI text formats it writes
(calibration files, timestamps, the split file) are only for it; the KITTI reader that checks the
result is :mod:`rsd.datasets.kitti`.
"""

from __future__ import annotations

import datetime as _dt
import os
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rsd import __version__
from rsd._validate import RsdInputError, check_choice
from rsd.camera import Camera
from rsd.datasets.kitti import KittiFrame
from rsd.datasets.rendered import RenderedDrive, frame_name
from rsd.io import list_frames, read_depth, read_json, write_depth, write_json_atomic

__all__ = [
    "EXPORT_GT",
    "SPLIT_FILE",
    "ExportedDrive",
    "KittiExport",
    "cam_to_cam_text",
    "export_kitti",
    "find_drives",
    "format_calib_value",
    "projection_matrix",
    "velo_to_cam_text",
]

#: Ground-truth choices of :func:`export_kitti`.
EXPORT_GT = ("auto", "annotated", "exact")
#: Name of the split file written at the export root.
SPLIT_FILE = "rsd_export_files.txt"
MANIFEST = "rsd_export.json"
#: Virtual stereo baseline of cameras 01/03, metres (KITTI's ≈ 0.54 m).
STEREO_BASELINE = 0.54


def format_calib_value(value: float) -> str:
    """One calibration number as KITTI writes it (``7.215377e+02``), shortest exact form."""
    # + 0.0 turns -0.0 into 0.0; min_digits pads to KITTI's 6 decimals without losing any digit.
    return np.format_float_scientific(float(value) + 0.0, unique=True, exp_digits=2, min_digits=6)


def _line(key: str, values: Sequence[float] | NDArray[np.floating]) -> str:
    return f"{key}: " + " ".join(
        format_calib_value(v) for v in np.asarray(values, dtype=np.float64).ravel()
    )


def projection_matrix(camera: Camera, *, baseline: float = 0.0) -> NDArray[np.float64]:
    """``P_rect = K · [I | (−baseline, 0, 0)]`` of ``camera`` (3×4), with rsd's cx, cy unchanged.

    ``baseline`` is the camera's offset to the right of rectified camera 0, metres.
    """
    p = np.zeros((3, 4))
    p[:, :3] = camera.K
    p[0, 3] = -camera.fx * baseline
    return p


def _calib_time(date: str) -> str:
    day = _dt.datetime.strptime(date, "%Y_%m_%d")
    return day.strftime("%d-%b-%Y 00:00:00")


def cam_to_cam_text(camera: Camera, *, date: str) -> str:
    """``calib_cam_to_cam.txt`` for ``camera`` as KITTI cam 2 (see the module docstring)."""
    lines = [f"calib_time: {_calib_time(date)}"]
    for cam in range(4):
        baseline = STEREO_BASELINE if cam in (1, 3) else 0.0
        size = [camera.width, camera.height]
        lines += [
            _line(f"S_0{cam}", size),
            _line(f"K_0{cam}", camera.K),
            _line(f"D_0{cam}", np.zeros(5)),
            _line(f"R_0{cam}", np.eye(3)),
            _line(f"T_0{cam}", [-baseline, 0.0, 0.0]),
            _line(f"S_rect_0{cam}", size),
            _line(f"R_rect_0{cam}", np.eye(3)),
            _line(f"P_rect_0{cam}", projection_matrix(camera, baseline=baseline)),
        ]
    return "\n".join(lines) + "\n"


def velo_to_cam_text(cam_from_lidar: NDArray[np.floating], *, date: str) -> str:
    """``calib_velo_to_cam.txt``: ``R`` (row-major 3×3) and ``T`` of ``cam_from_lidar``."""
    m = np.asarray(cam_from_lidar, dtype=np.float64)
    if m.shape != (4, 4) or not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
        raise RsdInputError(
            f"cam_from_lidar: expected a 4x4 rigid transform with last row 0 0 0 1, got {m.tolist()}"
        )
    return "\n".join([
        f"calib_time: {_calib_time(date)}",
        _line("R", m[:3, :3]),
        _line("T", m[:3, 3]),
        _line("delta_f", [0.0, 0.0]),
        _line("delta_c", [0.0, 0.0]),
    ]) + "\n"  # fmt: skip


def find_drives(paths: Sequence[str | os.PathLike[str]]) -> list[Path]:
    """Rendered drive folders from ``paths``: a drive (has ``dataset.json``), or a folder whose
    sub-folders are drives (all of them, sorted)."""
    drives: list[Path] = []
    for given in paths:
        p = Path(given)
        if (p / "dataset.json").is_file():
            drives.append(p)
        elif p.is_dir() and (
            found := sorted(c for c in p.iterdir() if (c / "dataset.json").is_file())
        ):
            drives.extend(found)
        else:
            raise RsdInputError(
                f"{p}: not a rendered drive (no dataset.json) nor a folder of drives"
            )
    if len(set(map(Path.resolve, drives))) != len(drives):
        raise RsdInputError("datasets: the same drive is given twice")
    return drives


@dataclass
class ExportedDrive:
    """One drive of an export: where it came from and what it became."""

    source: Path
    date: str
    drive: str
    frames: list[int]
    gt: str  # "annotated" or "exact"
    velodyne: bool

    def kitti_frames(self) -> list[KittiFrame]:
        return [KittiFrame(self.date, self.drive, i, "l") for i in self.frames]


@dataclass
class KittiExport:
    """What :func:`export_kitti` wrote."""

    root: Path
    split_file: Path
    drives: list[ExportedDrive] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def n_frames(self) -> int:
        return sum(len(d.frames) for d in self.drives)


def _copy_atomic(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(f".{dst.name}.tmp{os.getpid()}")
    shutil.copyfile(src, tmp)
    os.replace(tmp, dst)


def _write_text_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text, encoding="ascii")
    os.replace(tmp, path)


def _timestamp(date: str, seconds: float) -> str:
    start = _dt.datetime.strptime(date, "%Y_%m_%d")
    ns = round(seconds * 1e9)
    moment = start + _dt.timedelta(microseconds=ns // 1000)
    return moment.strftime("%Y-%m-%d %H:%M:%S") + f".{ns % 1_000_000_000:09d}"


def _annotated_files(drive: RenderedDrive, indices: list[int]) -> dict[int, Path] | None:
    folder = drive.path / "lidar" / "annotated"
    if not folder.is_dir():
        return None
    files = list_frames(folder)
    found = {i: files[frame_name(i)] for i in indices if frame_name(i) in files}
    return found if len(found) == len(indices) else None


def _scan_points(drive: RenderedDrive, index: int, seed: int) -> NDArray[np.float32]:
    from rsd.sensors import frame_rng, scan_frame

    scan = scan_frame(
        drive.ray_caster(index), drive.camera, drive.world_from_cam(index), drive.cam_from_lidar,
        rng=frame_rng(seed, index), exact_depth=drive.read_depth(index),
    )  # fmt: skip
    out = np.zeros((scan.n_points, 4), dtype=np.float32)
    out[:, :3] = scan.points_lidar
    return out


def export_kitti(
    datasets: Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    *,
    gt: str = "auto",
    date: str = "2000_01_01",
    velodyne: bool = False,
    lidar_seed: int = 0,
    overwrite: bool = False,
    on_frame: Callable[[str, int], None] | None = None,
) -> KittiExport:
    """Write rendered drives in KITTI's layout under ``out`` (see the module docstring).

    Parameters
    ----------
    datasets : sequence of path
        Rendered drives, or folders of drives (:func:`find_drives`).
    out : path
        Export root (created). An earlier export there is refused unless ``overwrite``, which
        first removes the drive folders that export listed.
    gt : {"auto", "annotated", "exact"}
        Source of the annotated-like depth PNGs.
    date : str
        ``YYYY_MM_DD`` of the first date folder.
    velodyne : bool
        Emulate one raw LiDAR sweep per frame and write ``velodyne_points`` (Mitsuba; slower).
    lidar_seed : int
        Seed of those sweeps (frame ``i`` uses ``rsd.sensors.frame_rng(lidar_seed, i)``).
    on_frame : callable(drive name, frame index), optional
        Called after each exported frame (progress).

    Returns
    -------
    KittiExport
        The drives written, the split file and notes on what was skipped.
    """
    check_choice(gt, EXPORT_GT, name="gt")
    try:
        first_day = _dt.datetime.strptime(date, "%Y_%m_%d")
    except ValueError as exc:
        raise RsdInputError(f"date: expected YYYY_MM_DD such as 2011_09_26, got {date!r}") from exc
    sources = find_drives(datasets)
    root = Path(out)
    manifest_path = root / MANIFEST
    if manifest_path.exists():
        if not overwrite:
            raise RsdInputError(
                f"{root}: holds an earlier KITTI export ({MANIFEST}); pass overwrite (--overwrite) or another folder"
            )
        old = read_json(manifest_path)
        for entry in old.get("drives", []):
            shutil.rmtree(root / entry["date"] / entry["drive"], ignore_errors=True)
            shutil.rmtree(
                root / "data_depth_annotated" / "train" / entry["drive"], ignore_errors=True
            )
    root.mkdir(parents=True, exist_ok=True)

    result = KittiExport(root=root, split_file=root / SPLIT_FILE)
    calib_dates: dict[str, str] = {}
    split_lines: list[str] = []
    for number, source in enumerate(sources, start=1):
        drive = RenderedDrive(source)
        indices = [int(n) for n in drive.frame_names]
        if not indices:
            result.notes.append(f"{source}: no complete frame; skipped")
            continue
        # Drives with the same calibration share a date folder (its calibration files).
        calib_key = repr((drive.camera, np.asarray(drive.cam_from_lidar).tolist()))
        if calib_key not in calib_dates:
            day = first_day + _dt.timedelta(days=len(calib_dates))
            calib_dates[calib_key] = day.strftime("%Y_%m_%d")
            d = calib_dates[calib_key]
            _write_text_atomic(
                root / d / "calib_cam_to_cam.txt", cam_to_cam_text(drive.camera, date=d)
            )
            _write_text_atomic(
                root / d / "calib_velo_to_cam.txt", velo_to_cam_text(drive.cam_from_lidar, date=d)
            )
        d = calib_dates[calib_key]
        name = f"{d}_drive_{number:04d}_sync"

        annotated = _annotated_files(drive, indices) if gt != "exact" else None
        if gt == "annotated" and annotated is None:
            raise RsdInputError(
                f"{source}: --gt annotated needs DRIVE/lidar/annotated with a map for each of its "
                f"{len(indices)} frames; use --gt exact or --gt auto"
            )
        if gt == "auto" and annotated is None:
            result.notes.append(
                f"{source}: no emulated annotated LiDAR (lidar/annotated) for every frame; exported the exact depth as ground truth"
            )
        gt_used = "annotated" if annotated is not None else "exact"

        for i in indices:
            frame = KittiFrame(d, name, i, "l")
            _copy_atomic(source / "rgb" / f"{frame_name(i)}.png", frame.image_path(root))
            target = frame.annotated_paths(root)[0]
            if annotated is not None:
                depth = read_depth(
                    annotated[i], expected_shape=drive.camera.shape
                )  # validates the file
                if (
                    annotated[i].suffix.lower() == ".png"
                ):  # already KITTI's format (rsd sensors lidar)
                    _copy_atomic(annotated[i], target)
                else:
                    write_depth(target, depth)
            else:
                _copy_atomic(source / "depth_png" / f"{frame_name(i)}.png", target)
            if velodyne:
                path = frame.velodyne_path(root)
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
                _scan_points(drive, i, lidar_seed).tofile(tmp)
                os.replace(tmp, path)
            split_lines.append(f"{d}/{name} {i} l")
            if on_frame:
                on_frame(name, i)
        all_indices = range(max(indices) + 1)
        stamps = "\n".join(_timestamp(d, drive.time(j)) for j in all_indices) + "\n"
        _write_text_atomic(root / d / name / "image_02" / "timestamps.txt", stamps)
        if velodyne:
            _write_text_atomic(root / d / name / "velodyne_points" / "timestamps.txt", stamps)
        result.drives.append(ExportedDrive(source, d, name, indices, gt_used, velodyne))
    if not velodyne:
        result.notes.append(
            "velodyne_points not written: rendered drives store no LiDAR point clouds "
            "(pass velodyne=True / --velodyne to emulate raw sweeps)"
        )
    _write_text_atomic(result.split_file, "\n".join(split_lines) + ("\n" if split_lines else ""))
    write_json_atomic(
        manifest_path, _manifest(result, gt=gt, date=date, velodyne=velodyne, lidar_seed=lidar_seed)
    )
    return result


def _manifest(result: KittiExport, **options: Any) -> dict[str, Any]:
    return {
        "format": "rsd-kitti-export/1",
        "rsd": __version__,
        "options": options,
        "split_file": SPLIT_FILE,
        "pixel_convention": (
            "P_rect holds rsd's fx, fy, cx, cy unchanged (pixel u covers [u, u+1)); KITTI tools' "
            "round(x)-1 rule on the Velodyne points equals rsd's rounding='kitti'"
        ),
        "cameras": "rectified cam 0 = cam 2 = the rendered camera; cams 1 and 3 virtual, 0.54 m right; only image_02 written",
        "drives": [
            {
                "source": str(d.source),
                "date": d.date,
                "drive": d.drive,
                "frames": d.frames,
                "gt": d.gt,
                "velodyne": d.velodyne,
            }
            for d in result.drives
        ],
        "notes": result.notes,
    }
