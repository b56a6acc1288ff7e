"""RGB: statistical determinism, alignment of the path-traced image with the depth rays."""

from __future__ import annotations

import numpy as np
import pytest

from rsd.camera import CAMERA_HEIGHT, Camera
from rsd.classes import SemanticClass as C
from rsd.render import Renderer, linear_to_srgb8
from rsd.scene import build_scene, load_recipe
from tests.factories import make_box_scene


@pytest.fixture(scope="module")
def renderer() -> Renderer:
    return Renderer(
        build_scene(load_recipe("residential"), 2, frames=3),
        camera=Camera.kitti(124, 38),
        max_depth=3,
    )


def test_same_seed_is_reproducible_within_monte_carlo_noise(renderer: Renderer) -> None:
    a = renderer.mitsuba.render_rgb(
        renderer.camera, renderer.scene.world_from_cam(1), spp=8, seed=5
    )
    b = renderer.mitsuba.render_rgb(
        renderer.camera, renderer.scene.world_from_cam(1), spp=8, seed=5
    )
    c = renderer.mitsuba.render_rgb(
        renderer.camera, renderer.scene.world_from_cam(1), spp=8, seed=6
    )
    assert a.shape == (38, 124, 3) and a.dtype == np.float32 and np.isfinite(a).all()
    np.testing.assert_allclose(a, b, atol=1e-5)
    # Two independent seeds: the mean difference is zero within 5 standard errors (clip fireflies).
    diff = (np.minimum(a, 4.0) - np.minimum(c, 4.0)).ravel()
    assert abs(diff.mean()) < 5 * diff.std() / np.sqrt(diff.size) + 1e-6
    assert np.abs(diff).max() > 0  # the seeds do differ


def test_frame_render_outputs(renderer: Renderer) -> None:
    frame = renderer.render(2, spp=4)
    assert frame.rgb is not None and frame.rgb.dtype == np.uint8 and frame.rgb.shape == (38, 124, 3)
    again = renderer.render(2, spp=4)
    np.testing.assert_array_equal(frame.depth, again.depth)
    np.testing.assert_array_equal(frame.semantics, again.semantics)
    assert set(frame.timings) == {"depth", "rgb"}
    sky = frame.semantics == C.SKY
    assert sky.any() and (~sky).any()
    rgb = frame.rgb.astype(float)
    assert rgb[sky][:, 2].mean() > rgb[sky][:, 0].mean()  # the sky is blue


def test_rgb_edges_fall_on_the_depth_pixels() -> None:
    # A wall covering exactly the image region x < 200, y > 60 (pixel centres: columns <= 199, rows >= 60) of a 416×128 KITTI camera (fx ≠ fy).
    camera = Camera.kitti(416, 128)
    x_edge = (200 - camera.cx) * 10.0 / camera.fx
    z_top = CAMERA_HEIGHT - (60 - camera.cy) * 10.0 / camera.fy
    # 0.1 mm thick: its side and top faces cover ~4e-5 of the next pixel's width.
    scene = make_box_scene([((10.0, -x_edge, -50.0), (10.0001, 500.0, z_top), 3)])
    r = Renderer(scene, camera=camera, max_depth=2)
    _, sem = r.depth_and_semantics(0)
    wall = np.zeros(camera.shape, dtype=bool)
    wall[60:, :200] = True
    np.testing.assert_array_equal(sem == C.BUILDING, wall)
    rgb = r.mitsuba.render_rgb(camera, scene.world_from_cam(0), spp=16, seed=0)
    # Below the horizon the sunsky is black, so the pixels next to the wall's edges are (nearly) 0:
    # a sample only reaches the wall through float32 rounding within ~1e-4 px of the edge.
    wall_level = rgb[70:120, 150:190].mean()
    assert wall_level > 0
    assert (
        rgb[70:120, 199].mean() > 0.5 * wall_level and rgb[70:120, 200].mean() < 0.02 * wall_level
    )
    assert rgb[60, 50:150].mean() > 0.5 * wall_level and rgb[59, 50:150].mean() < 0.02 * wall_level


def test_srgb_curve() -> None:
    out = linear_to_srgb8(np.array([0.0, 0.0031308, 0.5, 1.0, 7.0]))
    np.testing.assert_array_equal(out, [0, 10, 188, 255, 255])


def test_frozen_render_equals_plain_render_with_moving_vehicles(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    scene = build_scene(load_recipe("highway"), 1, frames=6)
    import gc

    from rsd.render import mitsuba_scene

    # Freezing needs every BSDF instance alive to be reachable from the scene: no BSDFs kept for
    # other scenes (the process-wide BSDF cache is bypassed when RSD_FREEZE=1 from the start).
    mitsuba_scene._BSDFS.clear()
    gc.collect()
    monkeypatch.setenv("RSD_FREEZE", "1")
    r = Renderer(scene, camera=Camera.kitti(96, 32))
    if r.mitsuba.scalar:
        pytest.skip("scalar variants never freeze")
    frozen = []
    for i in (0, 3, 5):
        r.mitsuba.set_frame(i)
        frozen.append(r.mitsuba.render_rgb(r.camera, scene.world_from_cam(i), spp=2, seed=i))
    monkeypatch.setenv("RSD_FREEZE", "0")
    for k, i in enumerate((0, 3, 5)):
        r.mitsuba.set_frame(i)
        plain = r.mitsuba.render_rgb(r.camera, scene.world_from_cam(i), spp=2, seed=i)
        np.testing.assert_array_equal(frozen[k], plain)
    assert not np.array_equal(frozen[0], frozen[2])


def test_one_scene_renders_several_cameras_and_spp() -> None:
    scene = build_scene(load_recipe("residential"), 0, frames=2)
    a = Renderer(scene, camera=Camera.kitti(96, 32))
    b = Renderer(scene, camera=Camera.kitti(64, 20), mitsuba_scene=a.mitsuba)
    for r in (a, b, a, b):
        for spp in (1, 2):
            assert r.mitsuba.render_rgb(
                r.camera, scene.world_from_cam(1), spp=spp, seed=0
            ).shape == (*r.camera.shape, 3)


def test_bsdfs_shared_between_scenes_render_the_same_image(renderer: Renderer) -> None:
    """A process keeps each material's BSDF for the next scene; the image is the same bit for bit
    as with freshly loaded BSDFs."""
    from rsd.render import mitsuba_scene

    scene, camera, pose = renderer.scene, renderer.camera, renderer.scene.world_from_cam(1)
    mitsuba_scene._BSDFS.clear()
    fresh = Renderer(scene, camera=camera, max_depth=3)
    shared = Renderer(scene, camera=camera, max_depth=3)
    first = fresh.mitsuba.mi_scene.shapes()[0].bsdf()
    assert any(first is b for b in (s.bsdf() for s in shared.mitsuba.mi_scene.shapes()))
    assert len(mitsuba_scene._BSDFS) == len({g.material for g in fresh.mitsuba.groups})
    np.testing.assert_array_equal(
        fresh.mitsuba.render_rgb(camera, pose, spp=4, seed=3),
        shared.mitsuba.render_rgb(camera, pose, spp=4, seed=3),
    )
