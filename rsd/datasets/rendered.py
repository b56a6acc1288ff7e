"""Rendered drives on disk (``docs/dataset-layout.md``): the writer and :class:`RenderedDrive`.

Layout of one drive folder::

    dataset.json          format "rsd-drive/1", recipe (name + resolved), seed, settings, versions
    calib.json            camera, cam_from_lidar, per frame {index, name, time, world_from_cam}
    rgb/NNNNNN.png        8-bit sRGB
    depth/NNNNNN.exr      exact z-depth, float32 channel "Z", metres, 0 = sky / miss
    depth_png/NNNNNN.png  KITTI uint16: round(depth·256); 0 = invalid (also depths > 255.99 m)
    semantics/NNNNNN.png  8-bit class ids

Every file is written atomically (temporary file + rename, :mod:`rsd.io`), and a frame counts as
rendered only once all four of its files exist, so a killed render never leaves a frame that a
later run trusts: the next run renders the missing frames again. A folder holding a drive with
other settings (recipe, seed, size, K, spp, path length) is refused unless ``overwrite``.

Long because: the writer (:func:`render_drive`) and the reader (:class:`RenderedDrive`) of one on-
disk format live together so that the layout above has one definition.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rsd import __version__
from rsd._validate import RsdInputError, check_choice, check_range
from rsd.camera import Camera, cam_from_lidar_kitti
from rsd.classes import class_table
from rsd.io import (
    PNG_MAX_DEPTH,
    read_depth,
    read_json,
    read_labels,
    read_rgb,
    write_depth,
    write_json_atomic,
    write_labels,
    write_rgb,
)
from rsd.render.integrators import INTEGRATORS
from rsd.scene.builder import build_scene
from rsd.scene.recipe import Recipe, recipe_from_dict
from rsd.scene.scene import Scene

__all__ = ["FORMAT", "FRAME_FOLDERS", "DriveResult", "RenderedDrive", "frame_name", "render_drive"]

#: ``dataset.json`` format tag.
FORMAT = "rsd-drive/1"
#: Folder and suffix of each per-frame file; a frame is complete when all exist.
FRAME_FOLDERS = {"rgb": ".png", "depth": ".exr", "depth_png": ".png", "semantics": ".png"}


def frame_name(index: int) -> str:
    """The zero-padded, 6-digit name of frame ``index``."""
    return f"{index:06d}"


def _frame_paths(root: Path, index: int) -> dict[str, Path]:
    name = frame_name(index)
    return {folder: root / folder / f"{name}{suffix}" for folder, suffix in FRAME_FOLDERS.items()}


def _complete(root: Path, index: int) -> bool:
    return all(p.is_file() for p in _frame_paths(root, index).values())


def _versions() -> dict[str, str]:
    import drjit
    import mitsuba

    return {
        "rsd": __version__,
        "mitsuba": str(getattr(mitsuba, "__version__", "?")),
        "drjit": str(getattr(drjit, "__version__", "?")),
    }


def _settings(
    recipe: Recipe, seed: int, camera: Camera, spp: int, max_depth: int, integrator: str
) -> dict[str, Any]:
    """Everything that changes a frame's bytes (the frame count does not)."""
    return {
        "recipe": recipe.to_dict(),
        "seed": int(seed),
        "camera": camera.to_dict(),
        "spp": int(spp),
        "max_depth": int(max_depth),
        "integrator": integrator,
    }


def write_frame(
    root: Path,
    index: int,
    rgb: NDArray[np.uint8],
    depth: NDArray[np.float32],
    semantics: NDArray[np.uint8],
) -> None:
    """Write one frame's four files atomically (depth PNG: 0 where depth > 255.99 m)."""
    paths = _frame_paths(root, index)
    write_rgb(paths["rgb"], rgb)
    write_labels(paths["semantics"], semantics)
    write_depth(paths["depth_png"], np.where(depth <= PNG_MAX_DEPTH, depth, 0.0).astype(np.float32))
    write_depth(paths["depth"], depth)  # last: its presence completes the frame


@dataclass
class DriveResult:
    """What :func:`render_drive` did."""

    path: Path
    rendered: list[int] = field(default_factory=list)
    reused: list[int] = field(default_factory=list)
    seconds: dict[int, float] = field(default_factory=dict)
    variant: str = ""


# -- worker state (one Renderer per process) ----------------------------------------------------
_WORKER: dict[str, Any] = {}


def _worker_init(
    recipe_dict: dict[str, Any],
    seed: int,
    frames: int,
    camera: dict[str, Any],
    max_depth: int,
    integrator: str,
    threads: int,
    root: str,
) -> None:
    if threads > 0:
        import drjit as dr

        dr.set_thread_count(threads)
    _set_worker(build_scene(recipe_from_dict(recipe_dict), seed, frames=frames), camera, max_depth,
                integrator, root)  # fmt: skip


def _set_worker(
    scene: Scene, camera: dict[str, Any], max_depth: int, integrator: str, root: str
) -> None:
    from rsd.render.frame import Renderer

    _WORKER["renderer"] = Renderer(
        scene, camera=Camera.from_dict(camera), max_depth=max_depth, integrator=integrator
    )
    _WORKER["root"] = Path(root)


def _worker_render(job: tuple[int, int]) -> tuple[int, float, str]:
    index, spp = job
    renderer = _WORKER["renderer"]
    t0 = time.perf_counter()
    frame = renderer.render(index, spp=spp)
    assert frame.rgb is not None
    write_frame(_WORKER["root"], index, frame.rgb, frame.depth, frame.semantics)
    return index, time.perf_counter() - t0, renderer.variant


def render_drive(
    out: str | os.PathLike[str],
    recipe: Recipe,
    *,
    seed: int = 0,
    frames: int = 20,
    camera: Camera | None = None,
    spp: int = 16,
    max_depth: int = 4,
    integrator: str = "direct",
    workers: int = 1,
    overwrite: bool = False,
    on_frame: Callable[[int, float], None] | None = None,
) -> DriveResult:
    """Render a drive into ``out`` (see the module docstring for the layout and guarantees).

    Parameters
    ----------
    out : path
        The drive folder (created).
    recipe : Recipe
        Scene recipe; ``seed`` draws the scene.
    frames : int
        Number of frames (indices 0 … frames-1).
    camera : Camera, optional
        Default KITTI cam 2 at 1242×375.
    spp : int
        Path-tracer samples per pixel.
    max_depth : int
        Path length of the ``path`` integrator.
    integrator : {"direct", "path"}
        RGB integrator (:mod:`rsd.render.integrators`; scalar variants always use ``path``).
    workers : int
        Processes (spawn); each builds the scene once and renders a share of the frames.
    overwrite : bool
        Replace a drive with other settings in ``out`` instead of refusing.
    on_frame : callable(index, seconds), optional
        Called after every rendered or reused frame (reused: seconds = 0).
    """
    check_range(frames, name="frames", low=1, high=100_000)
    check_range(workers, name="workers", low=1, high=256)
    check_range(spp, name="spp", low=1, high=65536)
    camera = camera or Camera.kitti()
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    check_choice(integrator, INTEGRATORS, name="integrator")
    settings = _settings(recipe, seed, camera, spp, max_depth, integrator)
    meta_path = root / "dataset.json"
    if meta_path.exists():
        old = read_json(meta_path)
        if old.get("settings") != settings:
            if not overwrite:
                differ = sorted(
                    k for k in settings if old.get("settings", {}).get(k) != settings[k]
                )
                raise RsdInputError(
                    f"{root}: holds a drive rendered with other settings ({', '.join(differ) or 'format'} differ); "
                    "pass overwrite (--overwrite) or choose another output folder"
                )
            for folder in FRAME_FOLDERS:
                shutil.rmtree(root / folder, ignore_errors=True)
    scene = build_scene(recipe, seed, frames=frames)
    from rsd.render.variant import select_variant

    variant = select_variant().variant
    meta = {
        "format": FORMAT,
        "recipe": {"name": recipe.name, "source": recipe.source, "resolved": recipe.to_dict()},
        "seed": int(seed),
        "frames": int(frames),
        "size": [camera.width, camera.height],
        "fps": scene.fps,
        "speed": scene.speed,
        "spp": int(spp),
        "max_depth": int(max_depth),
        "integrator": integrator if not variant.startswith("scalar") else "path",
        "mitsuba_variant": variant,
        "versions": _versions(),
        "classes": class_table(),
        "scene": dict(
            scene.info,
            sun_direction=list(scene.sun_direction),
            turbidity=scene.turbidity,
            exposure=scene.exposure,
            triangles=scene.triangle_count,
        ),
        "settings": settings,
    }
    write_json_atomic(meta_path, meta)
    write_json_atomic(root / "calib.json", _calib(scene, camera, frames))
    result = DriveResult(path=root, variant=variant)
    todo = []
    for i in range(frames):
        if _complete(root, i):
            result.reused.append(i)
            if on_frame:
                on_frame(i, 0.0)
        else:
            todo.append(i)
    if not todo:
        return result
    init_args = (
        recipe.to_dict(),
        int(seed),
        int(frames),
        camera.to_dict(),
        int(max_depth),
        integrator,
        0,
        str(root),
    )
    if workers == 1:  # this process: the scene built above, not a second build
        _set_worker(scene, camera.to_dict(), int(max_depth), integrator, str(root))
        results: Iterator[tuple[int, float, str]] = (_worker_render((i, spp)) for i in todo)
        _collect(results, result, on_frame)
        _WORKER.clear()
        return result
    threads = max(1, (os.cpu_count() or 1) // workers)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(
        min(workers, len(todo)),
        initializer=_worker_init,
        initargs=(*init_args[:6], threads, str(root)),
    ) as pool:
        _collect(pool.imap_unordered(_worker_render, [(i, spp) for i in todo]), result, on_frame)
    return result


def _collect(
    results: Iterator[tuple[int, float, str]],
    result: DriveResult,
    on_frame: Callable[[int, float], None] | None,
) -> None:
    for index, seconds, variant in results:
        result.rendered.append(index)
        result.seconds[index] = seconds
        result.variant = variant
        if on_frame:
            on_frame(index, seconds)


def _calib(scene: Scene, camera: Camera, frames: int) -> dict[str, Any]:
    return {
        "camera": camera.to_dict(),
        "cam_from_lidar": cam_from_lidar_kitti().tolist(),
        "frames": [
            {
                "index": i,
                "name": frame_name(i),
                "time": scene.time(i),
                "world_from_cam": scene.world_from_cam(i).tolist(),
            }
            for i in range(frames)
        ],
    }


class RenderedDrive:
    """Read a rendered drive folder.

    Parameters
    ----------
    path : path
        A folder written by :func:`render_drive` (``rsd render``).

    Frames are addressed by index (``int``) or name (``"000003"``); only complete frames are listed
    in :attr:`frame_names`.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.metadata: dict[str, Any] = read_json(self.path / "dataset.json")
        if self.metadata.get("format") != FORMAT:
            raise RsdInputError(
                f"{self.path / 'dataset.json'}: expected format {FORMAT!r}, got {self.metadata.get('format')!r}"
            )
        self.calib: dict[str, Any] = read_json(self.path / "calib.json")
        self.camera = Camera.from_dict(self.calib["camera"])
        self.cam_from_lidar: NDArray[np.float64] = np.asarray(
            self.calib["cam_from_lidar"], dtype=np.float64
        )
        self._frames = {int(f["index"]): f for f in self.calib["frames"]}

    @property
    def frame_names(self) -> list[str]:
        """Names of the complete frames, in order."""
        return [frame_name(i) for i in sorted(self._frames) if _complete(self.path, i)]

    def __len__(self) -> int:
        return len(self.frame_names)

    def _index(self, frame: int | str) -> int:
        index = int(frame)
        if index not in self._frames:
            raise RsdInputError(f"{self.path}: no frame {frame!r}; frames 0…{max(self._frames)}")
        return index

    def world_from_cam(self, frame: int | str) -> NDArray[np.float64]:
        """4×4 camera pose of a frame, float64."""
        return np.asarray(self._frames[self._index(frame)]["world_from_cam"], dtype=np.float64)

    def time(self, frame: int | str) -> float:
        return float(self._frames[self._index(frame)]["time"])

    def _path(self, folder: str, frame: int | str) -> Path:
        return _frame_paths(self.path, self._index(frame))[folder]

    def read_rgb(self, frame: int | str) -> NDArray[np.uint8]:
        """(H, W, 3) uint8 sRGB."""
        return read_rgb(self._path("rgb", frame), expected_shape=self.camera.shape)

    def read_depth(self, frame: int | str, *, png: bool = False) -> NDArray[np.float32]:
        """(H, W) float32 z-depth, metres, 0 = sky; ``png=True`` reads the KITTI 16-bit copy."""
        return read_depth(
            self._path("depth_png" if png else "depth", frame), expected_shape=self.camera.shape
        )

    def read_semantics(self, frame: int | str) -> NDArray[np.uint8]:
        """(H, W) uint8 class ids (:mod:`rsd.classes`)."""
        return read_labels(self._path("semantics", frame), expected_shape=self.camera.shape)

    @cached_property
    def recipe(self) -> Recipe:
        """The resolved recipe stored in ``dataset.json`` (independent of today's recipe files)."""
        return recipe_from_dict(
            self.metadata["recipe"]["resolved"], source=f"{self.path / 'dataset.json'}: recipe"
        )

    @cached_property
    def scene(self) -> Scene:
        """The scene rebuilt from the stored recipe and seed (identical to the rendered one)."""
        return build_scene(
            self.recipe, int(self.metadata["seed"]), frames=int(self.metadata["frames"])
        )

    def ray_caster(self, frame: int | str) -> Any:
        """A :class:`~rsd.render.raycast.RayCaster` into the scene at ``frame`` (Mitsuba)."""
        from rsd.render.casters import MitsubaRayCaster

        if "_mitsuba" not in self.__dict__:
            from rsd.render.mitsuba_scene import MitsubaScene

            self.__dict__["_mitsuba"] = MitsubaScene(self.scene)
        return MitsubaRayCaster(
            self.scene, self._index(frame), mitsuba_scene=self.__dict__["_mitsuba"]
        )
