"""Rendered drive layout: files, KITTI PNG = round(EXR·256), reuse, atomicity, reader, ray caster."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from rsd._validate import RsdInputError
from rsd.camera import Camera, cam_from_lidar_kitti
from rsd.classes import class_table
from rsd.datasets import FORMAT, RenderedDrive, render_drive
from rsd.io import PNG_MAX_DEPTH
from rsd.scene import load_recipe

CAMERA = Camera.kitti(96, 32)


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("drive")
    result = render_drive(
        out, load_recipe("urban"), seed=1, frames=3, camera=CAMERA, spp=2, max_depth=2
    )
    assert result.rendered == [0, 1, 2] and not result.reused
    return out


def test_layout_and_metadata(drive: Path) -> None:
    for folder, suffix in (
        ("rgb", "png"),
        ("depth", "exr"),
        ("depth_png", "png"),
        ("semantics", "png"),
    ):
        assert sorted(p.name for p in (drive / folder).iterdir()) == [
            f"00000{i}.{suffix}" for i in range(3)
        ]
    meta = json.loads((drive / "dataset.json").read_text())
    assert meta["format"] == FORMAT and meta["seed"] == 1 and meta["frames"] == 3
    assert meta["recipe"]["name"] == "urban" and meta["recipe"]["resolved"]["road"]["lanes"] == [
        2,
        4,
    ]
    assert meta["classes"] == class_table() and meta["size"] == [96, 32]
    assert {"rsd", "mitsuba", "drjit"} <= set(meta["versions"]) and meta["mitsuba_variant"]
    calib = json.loads((drive / "calib.json").read_text())
    assert calib["camera"]["K"] == CAMERA.K.tolist()
    np.testing.assert_allclose(calib["cam_from_lidar"], cam_from_lidar_kitti())
    assert [f["name"] for f in calib["frames"]] == ["000000", "000001", "000002"]
    assert calib["frames"][1]["time"] == pytest.approx(0.1)


def test_png_depth_is_round_exr_times_256(drive: Path) -> None:
    reader = RenderedDrive(drive)
    for i in range(3):
        exr = reader.read_depth(i)
        raw = np.asarray(Image.open(drive / "depth_png" / f"{i:06d}.png")).astype(np.int64)
        expected = np.where(exr <= PNG_MAX_DEPTH, np.rint(exr.astype(np.float64) * 256), 0)
        np.testing.assert_array_equal(raw, expected)
        assert (exr > 0).any() and (exr == 0).any()


def test_reader(drive: Path) -> None:
    reader = RenderedDrive(drive)
    assert reader.frame_names == ["000000", "000001", "000002"] and len(reader) == 3
    assert reader.camera == CAMERA
    assert reader.read_rgb(0).shape == (32, 96, 3)
    sem = reader.read_semantics("000002")
    assert sem.dtype == np.uint8 and sem.shape == (32, 96)
    np.testing.assert_array_equal(reader.read_depth(2) == 0, sem == 0)
    pose = reader.world_from_cam(2)
    assert pose[0, 3] > reader.world_from_cam(0)[0, 3]
    with pytest.raises(RsdInputError, match="no frame"):
        reader.read_rgb(7)


def test_ray_caster_reproduces_the_stored_depth(drive: Path) -> None:
    reader = RenderedDrive(drive)
    depth = reader.read_depth(1)
    caster = reader.ray_caster(1)
    dirs = CAMERA.pixel_directions().reshape(-1, 3)
    norm = np.linalg.norm(dirs, axis=1)
    pose = reader.world_from_cam(1)
    world = (dirs / norm[:, None]) @ pose[:3, :3].T
    hits = caster.cast(np.broadcast_to(pose[:3, 3], world.shape).copy(), world)
    z = np.where(hits.hit, hits.distance / norm, 0.0).astype(np.float32).reshape(CAMERA.shape)
    np.testing.assert_array_equal(z, depth)
    np.testing.assert_array_equal(hits.class_id.reshape(CAMERA.shape), reader.read_semantics(1))


def test_rerun_reuses_frames_and_rerenders_incomplete_ones(tmp_path: Path) -> None:
    recipe = load_recipe("residential")
    first = render_drive(tmp_path, recipe, seed=0, frames=2, camera=CAMERA, spp=1, max_depth=2)
    assert first.rendered == [0, 1]
    depth_before = (tmp_path / "depth" / "000001.exr").read_bytes()
    (tmp_path / "semantics" / "000001.png").unlink()  # as if killed before the frame completed
    (tmp_path / "rgb" / ".000002.png.tmp").write_bytes(b"half")  # an unfinished temporary file
    second = render_drive(tmp_path, recipe, seed=0, frames=3, camera=CAMERA, spp=1, max_depth=2)
    assert second.reused == [0] and sorted(second.rendered) == [1, 2]
    assert (tmp_path / "depth" / "000001.exr").read_bytes() == depth_before  # same bytes again
    assert RenderedDrive(tmp_path).frame_names == ["000000", "000001", "000002"]


def test_other_settings_are_refused_unless_overwrite(tmp_path: Path) -> None:
    recipe = load_recipe("residential")
    render_drive(tmp_path, recipe, seed=0, frames=1, camera=CAMERA, spp=1, max_depth=2)
    with pytest.raises(RsdInputError, match=r"other settings.*seed"):
        render_drive(tmp_path, recipe, seed=5, frames=1, camera=CAMERA, spp=1, max_depth=2)
    result = render_drive(
        tmp_path, recipe, seed=5, frames=1, camera=CAMERA, spp=1, max_depth=2, overwrite=True
    )
    assert result.rendered == [0]
    assert json.loads((tmp_path / "dataset.json").read_text())["seed"] == 5


def test_same_recipe_and_seed_give_byte_identical_depth_and_semantics(tmp_path: Path) -> None:
    recipe = load_recipe("highway")
    for sub in ("a", "b"):
        render_drive(tmp_path / sub, recipe, seed=3, frames=2, camera=CAMERA, spp=1, max_depth=2)
    for folder in ("depth", "depth_png", "semantics"):
        for i in range(2):
            name = f"{i:06d}.{'exr' if folder == 'depth' else 'png'}"
            assert (tmp_path / "a" / folder / name).read_bytes() == (
                tmp_path / "b" / folder / name
            ).read_bytes()


@pytest.mark.slow
def test_parallel_workers_give_the_same_depth(tmp_path: Path) -> None:
    recipe = load_recipe("urban")
    render_drive(tmp_path / "one", recipe, seed=2, frames=4, camera=CAMERA, spp=1, max_depth=2)
    result = render_drive(
        tmp_path / "two", recipe, seed=2, frames=4, camera=CAMERA, spp=1, max_depth=2, workers=2
    )
    assert sorted(result.rendered) == [0, 1, 2, 3]
    for i in range(4):
        a, b = RenderedDrive(tmp_path / "one"), RenderedDrive(tmp_path / "two")
        np.testing.assert_array_equal(a.read_depth(i), b.read_depth(i))
