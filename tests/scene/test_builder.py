"""build_scene: determinism, purity in the frame count, composed shapes and their classes."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.classes import SemanticClass as C
from rsd.scene import build_scene, load_recipe


def _digest(scene) -> str:  # type: ignore[no-untyped-def]
    h = hashlib.sha256()
    for g in scene.groups:
        h.update(g.key.encode())
        h.update(np.ascontiguousarray(g.vertices).tobytes())
        h.update(np.ascontiguousarray(g.faces).tobytes())
        h.update(np.ascontiguousarray(g.uv).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("name", ["urban", "residential", "highway"])
def test_same_recipe_and_seed_give_identical_geometry(name: str) -> None:
    recipe = load_recipe(name)
    a, b = build_scene(recipe, 3, frames=5), build_scene(recipe, 3, frames=5)
    assert _digest(a) == _digest(b)
    assert _digest(build_scene(recipe, 4, frames=5)) != _digest(a)


def test_objects_do_not_depend_on_frame_count() -> None:
    recipe = load_recipe("urban")
    short, long = build_scene(recipe, 1, frames=2), build_scene(recipe, 1, frames=60)
    near = {
        o.name: o
        for o in short.objects
        if o.mesh.bounds[1][0] < 60.0
        and not o.name.startswith(
            ("terrain", "asphalt", "curb", "sidewalk", "edge", "centre", "median")
        )
    }
    far = {o.name: o for o in long.objects}
    assert near
    for name, obj in near.items():
        assert name in far
        np.testing.assert_array_equal(obj.mesh.vertices, far[name].mesh.vertices)
    assert long.extent[1] > short.extent[1]


def test_urban_scene_has_the_expected_classes_and_structure() -> None:
    scene = build_scene(load_recipe("urban"), 0, frames=10)
    classes = {o.class_id for o in scene.objects}
    for c in (
        C.ROAD,
        C.SIDEWALK,
        C.BUILDING,
        C.VEGETATION,
        C.POLE,
        C.VEHICLE,
        C.TERRAIN,
        C.GLASS,
        C.LANE_MARKING,
    ):
        assert int(c) in classes, c.name
    vehicle_parts = {
        o.name.split("_")[-1].rstrip("0123456789")
        for o in scene.objects
        if o.name.startswith("parked")
    }
    assert {"body", "glass", "wheel"} <= vehicle_parts
    windows = [o for o in scene.objects if o.name.startswith("lot") and o.class_id == C.GLASS]
    assert windows and all(o.material.kind == "glass" for o in windows)
    patterns = {o.material.pattern for o in scene.objects}
    assert {"asphalt", "concrete", "foliage", "grass", "bark"} <= patterns
    assert patterns & {"brick", "plaster"}


def test_residential_and_highway_specifics() -> None:
    res = build_scene(load_recipe("residential"), 0, frames=10)
    assert any(o.class_id == C.FENCE for o in res.objects) or any(
        "hedge" in o.name for o in res.objects
    )
    hw = build_scene(load_recipe("highway"), 0, frames=10)
    assert hw.info["guard_rail"] and hw.info["lanes"] >= 4
    assert any(o.name.startswith("rail") and o.class_id == C.FENCE for o in hw.objects)
    terrain = [o for o in hw.objects if o.name.startswith("terrain")]
    assert max(float(np.ptp(np.asarray(o.mesh.vertices)[:, 1])) for o in terrain) >= 250.0


def test_moving_vehicles_move_with_the_frame() -> None:
    scene = build_scene(load_recipe("highway"), 0, frames=10)
    moving = [g for g in scene.groups if g.moving]
    assert moving
    g = moving[0]
    shift = g.vertices_at(scene.time(3)) - g.vertices_at(scene.time(0))
    np.testing.assert_allclose(shift, np.broadcast_to(g.velocity * scene.time(3), shift.shape))
    static = next(s for s in scene.groups if not s.moving)
    assert static.vertices_at(1.0) is static.vertices


def test_camera_moves_at_recipe_speed_and_frames_overlap() -> None:
    scene = build_scene(load_recipe("residential"), 0, frames=10)
    step = scene.world_from_cam(1)[:3, 3] - scene.world_from_cam(0)[:3, 3]
    assert scene.fps == 10.0
    lo, hi = load_recipe("residential").drive.speed
    assert lo / 10 <= step[0] <= hi / 10 and step[1] == step[2] == 0.0


def test_bad_seed_and_frames() -> None:
    with pytest.raises(RsdInputError, match="seed"):
        build_scene(load_recipe("urban"), -1)
    with pytest.raises(RsdInputError, match="frames"):
        build_scene(load_recipe("urban"), 0, frames=0)
