"""Virtual KITTI 2 adapter on a fixture written in its layout (depth PNGs in centimetres)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from rsd.cli import main
from rsd.datasets.vkitti2 import VKitti2Dataset, is_vkitti2, layout_encoding
from rsd.io import read_depth, read_json, write_depth
from tests.factories import relative_inverse_depth, road_depth

SHAPE = (40, 120)


def write_vkitti2(
    root: Path, *, scenes=("Scene01", "Scene02"), frames: int = 2
) -> dict[str, np.ndarray]:
    """Depth PNGs (cm, sky 65535), RGB JPEGs and intrinsic.txt as Virtual KITTI 2 ships them."""
    truth = {}
    for s, scene in enumerate(scenes):
        var = root / scene / "clone"
        lines = ["frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]"]
        for i in range(frames):
            depth = road_depth(SHAPE, seed=10 * s + i).astype(np.float64)
            cm = np.where(depth > 0, np.rint(depth * 100), 65535).astype(np.uint16)
            (var / "frames" / "depth" / "Camera_0").mkdir(parents=True, exist_ok=True)
            (var / "frames" / "rgb" / "Camera_0").mkdir(parents=True, exist_ok=True)
            Image.fromarray(cm).save(var / "frames" / "depth" / "Camera_0" / f"depth_{i:05d}.png")
            Image.fromarray(np.zeros((*SHAPE, 3), np.uint8)).save(
                var / "frames" / "rgb" / "Camera_0" / f"rgb_{i:05d}.jpg"
            )
            lines += [f"{i} 0 725.0087 725.0087 620.5 187", f"{i} 1 725.0087 725.0087 620.5 187"]
            truth[f"{scene}_clone_{i:05d}"] = np.where(cm == 65535, 0, cm / 100).astype(np.float32)
        (var / "intrinsic.txt").write_text("\n".join(lines) + "\n")
    return truth


def test_adapter_reads_centimetres_and_names_frames(tmp_path) -> None:
    truth = write_vkitti2(tmp_path / "vk")
    ds = VKitti2Dataset(tmp_path / "vk")
    assert list(ds.depth_files()) == sorted(truth)
    frame = ds.frames[0]
    np.testing.assert_allclose(ds.read_depth(frame), truth[frame.name], rtol=1e-6)
    assert ds.read_depth(frame).max() < 200  # metres, not 655 (sky is invalid, not far)
    assert ds.intrinsics(frame) == (725.0087, 725.0087, 620.5, 187.0)
    assert frame.rgb_path.is_file()
    assert layout_encoding(frame.depth_path).png_scale == 100
    # a scene or a scene variation is a root too
    assert len(VKitti2Dataset(tmp_path / "vk" / "Scene02")) == 2
    assert len(VKitti2Dataset(tmp_path / "vk" / "Scene02" / "clone")) == 2
    assert is_vkitti2(tmp_path / "vk") and not is_vkitti2(tmp_path)
    with pytest.raises(Exception, match="Virtual KITTI 2's layout"):
        VKitti2Dataset(tmp_path / "vk" / "Scene01" / "clone" / "frames" / "rgb")


def test_eval_and_calibrate_read_a_vkitti2_folder(tmp_path, capsys) -> None:
    truth = write_vkitti2(tmp_path / "vk")
    for name, depth in truth.items():
        write_depth(tmp_path / "pred" / f"{name}.exr", depth)
        write_depth(
            tmp_path / "rel" / f"{name}.npy", relative_inverse_depth(depth), negative="keep"
        )
    out = tmp_path / "r.json"
    assert (
        main(
            [
                "eval",
                "--pred",
                str(tmp_path / "pred"),
                "--gt",
                str(tmp_path / "vk"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    record = read_json(out)
    assert len(record["frames"]) == 4 and record["aggregate"]["abs_rel"] < 1e-4  # cm read as cm
    assert (
        main(
            [
                "calibrate",
                "--metric",
                str(tmp_path / "vk"),
                "--relative",
                str(tmp_path / "rel"),
                "--space",
                "disparity",
                "--metric-cap",
                "1000",  # VKITTI2 depth reaches 655 m, not an 80 m cap
                "--out",
                str(tmp_path / "labels"),
            ]
        )
        == 0
    )
    name = sorted(truth)[0]
    valid = truth[name] > 0
    np.testing.assert_allclose(
        read_depth(tmp_path / "labels" / f"{name}.exr")[valid], truth[name][valid], rtol=1e-3
    )
