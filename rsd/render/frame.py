"""``render_frame``: RGB (path traced), exact z-depth and semantics of one frame of a drive."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rsd._validate import check_range
from rsd.camera import Camera
from rsd.render.mitsuba_scene import MitsubaScene, frame_seed, linear_to_srgb8
from rsd.scene.scene import Scene

__all__ = ["RenderedFrame", "Renderer", "render_depth", "render_frame"]


@dataclass(frozen=True)
class RenderedFrame:
    """One rendered frame.

    Attributes
    ----------
    index : int
        Frame index in the drive.
    rgb : ndarray of shape (H, W, 3), uint8, or None
        sRGB image (None when RGB was not asked for).
    depth : ndarray of shape (H, W), float32
        Exact z-depth at pixel centres, metres; 0 = sky / miss.
    semantics : ndarray of shape (H, W), uint8
        Class id of the first surface hit by the pixel-centre ray (0 = sky).
    world_from_cam : ndarray of shape (4, 4), float64
        Camera pose.
    timings : dict of str to float
        Seconds spent in ``"depth"`` and ``"rgb"``.
    """

    index: int
    rgb: NDArray[np.uint8] | None
    depth: NDArray[np.float32]
    semantics: NDArray[np.uint8]
    world_from_cam: NDArray[np.float64]
    timings: dict[str, float] = field(default_factory=dict)


class Renderer:
    """Renders frames of one scene; the Mitsuba scene is built once and reused across frames.

    Parameters
    ----------
    scene : Scene
        The concrete scene.
    camera : Camera
        Intrinsics and image size (default: KITTI cam 2 at 1242×375).
    max_depth : int
        Path length of the ``path`` integrator.
    integrator : {"direct", "path"}
        RGB integrator (:mod:`rsd.render.integrators`).
    mitsuba_scene : MitsubaScene, optional
        Share an existing Mitsuba scene of ``scene`` (e.g. to render it with several cameras);
        ``max_depth`` and ``integrator`` are then those it was built with.
    """

    def __init__(
        self,
        scene: Scene,
        *,
        camera: Camera | None = None,
        max_depth: int = 4,
        integrator: str = "direct",
        mitsuba_scene: MitsubaScene | None = None,
    ) -> None:
        self.scene = scene
        self.camera = camera or Camera.kitti()
        self.mitsuba = mitsuba_scene or MitsubaScene(
            scene, max_depth=max_depth, integrator=integrator
        )
        self._class_lut = self.mitsuba.group_facts[0]

    @property
    def variant(self) -> str:
        return self.mitsuba.variant

    def depth_and_semantics(self, index: int) -> tuple[NDArray[np.float32], NDArray[np.uint8]]:
        """Exact z-depth (float32, metres, 0 = miss) and class ids (uint8) at pixel centres."""
        self.mitsuba.set_frame(index)
        depth, group = self.mitsuba.pixel_depth(self.camera, self.scene.world_from_cam(index))
        return depth, self._class_lut[group]  # group -1 → the last entry, 0 (sky)

    def render(
        self, index: int, *, spp: int = 16, rgb: bool = True, seed: int | None = None
    ) -> RenderedFrame:
        """Render frame ``index``: RGB at ``spp`` samples per pixel (if ``rgb``), depth, semantics.

        ``seed`` sets the Monte-Carlo seed; by default it is derived from the scene seed and index.
        """
        check_range(spp, name="spp", low=1, high=65536)
        t0 = time.perf_counter()
        depth, semantics = self.depth_and_semantics(index)
        t1 = time.perf_counter()
        image = None
        if rgb:
            pose = self.scene.world_from_cam(index)
            mc_seed = frame_seed(self.scene.seed, index) if seed is None else seed
            linear = self.mitsuba.render_rgb(self.camera, pose, spp=spp, seed=mc_seed)
            image = linear_to_srgb8(linear, self.scene.exposure)
        t2 = time.perf_counter()
        return RenderedFrame(
            index=index,
            rgb=image,
            depth=depth,
            semantics=semantics,
            world_from_cam=self.scene.world_from_cam(index),
            timings={"depth": t1 - t0, "rgb": t2 - t1},
        )


def render_frame(
    scene: Scene,
    index: int = 0,
    *,
    camera: Camera | None = None,
    spp: int = 16,
    rgb: bool = True,
    max_depth: int = 4,
    integrator: str = "direct",
    seed: int | None = None,
) -> RenderedFrame:
    """Render one frame of ``scene`` (builds a :class:`Renderer`; reuse one for many frames)."""
    return Renderer(scene, camera=camera, max_depth=max_depth, integrator=integrator).render(
        index, spp=spp, rgb=rgb, seed=seed
    )


def render_depth(
    scene: Scene, index: int = 0, *, camera: Camera | None = None
) -> tuple[NDArray[np.float32], NDArray[np.uint8]]:
    """Exact z-depth and semantics of one frame, without RGB."""
    return Renderer(scene, camera=camera).depth_and_semantics(index)
