"""Exact z-depth: analytic planes, an independent trimesh cross-check, and pixel-centre geometry."""

from __future__ import annotations

import numpy as np
import pytest

from rsd.camera import CAMERA_HEIGHT, Camera
from rsd.classes import SemanticClass as C
from rsd.render import MitsubaRayCaster, Renderer, TrimeshRayCaster, camera_rays
from rsd.scene import build_scene, load_recipe
from tests.factories import make_box_scene, make_flat_road_scene, make_wall_scene


def test_fronto_parallel_wall_is_10m_everywhere() -> None:
    depth, sem = Renderer(make_wall_scene(10.0)).depth_and_semantics(0)
    assert depth.shape == (375, 1242) and depth.dtype == np.float32
    np.testing.assert_allclose(depth, 10.0, rtol=1e-4)
    assert np.all(sem == C.BUILDING)


def test_flat_road_matches_closed_form() -> None:
    camera = Camera.kitti()
    depth, sem = Renderer(make_flat_road_scene()).depth_and_semantics(0)
    v = np.arange(camera.height)[:, None] + 0.5
    with np.errstate(divide="ignore"):
        expected = np.broadcast_to(camera.fy * CAMERA_HEIGHT / (v - camera.cy), depth.shape)
    road = (v - camera.cy > 0) & (expected < 300.0)
    road = np.broadcast_to(road, depth.shape)
    assert road.sum() > 0.5 * depth.size
    np.testing.assert_allclose(depth[road], expected[road], rtol=1e-4)
    assert np.all(sem[road] == C.ROAD)
    above = np.broadcast_to(v - camera.cy < 0, depth.shape)
    assert np.all(depth[above] == 0) and np.all(sem[above] == C.SKY)


def test_sky_and_misses_are_zero() -> None:
    scene = make_box_scene([((20.0, -1.0, 0.0), (21.0, 1.0, 3.0), 6)])
    depth, sem = Renderer(scene, camera=Camera.kitti(124, 38)).depth_and_semantics(0)
    assert (depth == 0).any() and (depth > 0).any()
    np.testing.assert_array_equal(depth == 0, sem == C.SKY)
    np.testing.assert_allclose(depth[depth > 0], 20.0, rtol=1e-4)


def test_camera_rays_pass_through_pixel_centres() -> None:
    camera = Camera.kitti(64, 20)
    pose = np.eye(4)
    pose[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]
    _, dirs, zf = camera_rays(camera, pose)
    cam_dirs = dirs @ pose[:3, :3]  # back to the camera frame
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, rtol=1e-12)
    x, y, z = camera.project(cam_dirs * 5.0)
    u, v = np.meshgrid(np.arange(64) + 0.5, np.arange(20) + 0.5)
    np.testing.assert_allclose(x, u.ravel(), atol=1e-9)
    np.testing.assert_allclose(y, v.ravel(), atol=1e-9)
    np.testing.assert_allclose(z, 5.0 * zf, rtol=1e-12)


@pytest.fixture(scope="module")
def urban_scene():  # type: ignore[no-untyped-def]
    return build_scene(load_recipe("urban"), 7, frames=5)


def test_depth_equals_an_independent_trimesh_cast(urban_scene) -> None:  # type: ignore[no-untyped-def]
    camera = Camera.kitti()
    frame = 3
    renderer = Renderer(urban_scene, camera=camera)
    depth, sem = renderer.depth_and_semantics(frame)
    rng = np.random.default_rng(0)
    pick = rng.choice(depth.size, size=400, replace=False)
    origins, dirs, zf = camera_rays(camera, urban_scene.world_from_cam(frame))
    mitsuba = MitsubaRayCaster(urban_scene, frame, mitsuba_scene=renderer.mitsuba)
    trimesh_caster = TrimeshRayCaster(urban_scene, frame)
    _, tri_mi = mitsuba.cast_triangles(origins[pick], dirs[pick])
    d_tm, tri_tm = trimesh_caster.cast_triangles(origins[pick], dirs[pick])
    same = (tri_mi == tri_tm) & (tri_mi >= 0)
    assert same.sum() >= 0.9 * (tri_mi >= 0).sum() and same.sum() > 200
    z_tm = d_tm[same] * zf[pick][same]
    np.testing.assert_allclose(depth.ravel()[pick][same], z_tm, rtol=1e-4)
    np.testing.assert_array_equal(sem.ravel()[pick][same], trimesh_caster.face_class[tri_tm[same]])
    np.testing.assert_array_equal((depth.ravel()[pick] == 0), tri_mi < 0)


def test_ray_casters_agree_on_the_ray_hits_contract(urban_scene) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(1)
    origins = np.tile([[5.0, 0.0, 1.73]], (300, 1))
    dirs = rng.normal(size=(300, 3))
    dirs[:, 2] = -np.abs(dirs[:, 2]) * 0.3
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    a = MitsubaRayCaster(urban_scene, 0).cast(origins, dirs)
    b = TrimeshRayCaster(urban_scene, 0).cast(origins, dirs)
    with np.errstate(invalid="ignore"):
        both = a.hit & b.hit & (np.abs(a.distance - b.distance) < 1e-3 * np.maximum(a.distance, 1))
    assert both.mean() > 0.9
    np.testing.assert_array_equal(a.class_id[both], b.class_id[both])
    np.testing.assert_allclose(a.normal[both], b.normal[both], atol=1e-6)
    assert np.all(np.einsum("ij,ij->i", a.normal[a.hit], dirs[a.hit]) <= 0)
    assert np.all((a.albedo[a.hit] >= 0) & (a.albedo[a.hit] <= 1))
    assert np.all(a.class_id[~a.hit] == 0) and np.all(a.normal[~a.hit] == 0)


def test_moving_vehicles_change_depth_between_frames() -> None:
    scene = build_scene(load_recipe("highway"), 0, frames=10)
    renderer = Renderer(scene, camera=Camera.kitti(310, 94))
    before, _ = renderer.depth_and_semantics(4)
    renderer.depth_and_semantics(8)
    again, _ = renderer.depth_and_semantics(4)
    np.testing.assert_array_equal(before, again)  # going back restores the geometry exactly
    # A ray straight down onto a moving vehicle at frame 4 finds the road once it has driven on.
    group = next(g for g in scene.groups if g.moving and g.class_id == C.VEHICLE)
    centre = group.vertices_at(scene.time(4)).mean(axis=0)
    origin, down = np.array([[centre[0], centre[1], 30.0]]), np.array([[0.0, 0.0, -1.0]])
    hit4 = MitsubaRayCaster(scene, 4, mitsuba_scene=renderer.mitsuba).cast(origin, down)
    hit8 = MitsubaRayCaster(scene, 8, mitsuba_scene=renderer.mitsuba).cast(origin, down)
    assert hit4.class_id[0] in (C.VEHICLE, C.GLASS)
    assert hit8.class_id[0] in (C.ROAD, C.LANE_MARKING) and hit8.distance[0] > hit4.distance[0]
