"""rsd.io: round trips, the KITTI PNG rule, value policy, every bad file, atomic writes, frames."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import OpenEXR
import pytest
from PIL import Image

from rsd._validate import RsdInputError
from rsd.io import (
    PNG_MAX_DEPTH,
    DepthValueWarning,
    list_frames,
    match_frames,
    read_depth,
    read_json,
    read_labels,
    read_rgb,
    sanitize_depth,
    write_depth,
    write_json_atomic,
    write_labels,
    write_rgb,
)
from tests.factories import road_depth, sparse_lidar

FORMATS = [".exr", ".png", ".npy"]


def _depth(shape=(37, 53), seed=0) -> np.ndarray:
    d = np.random.default_rng(seed).uniform(0.5, 90.0, size=shape).astype(np.float32)
    d[0, :5] = 0.0  # invalid pixels stay 0
    return d


def _exr(path: Path, channels: dict[str, np.ndarray]) -> Path:
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, channels) as f:
        f.write(str(path))
    return path


def _no_temp_files(folder: Path) -> bool:
    return not [p for p in folder.iterdir() if p.name.startswith(".")]


# ---------------------------------------------------------------------------------------------
# round trips and the PNG rule


@pytest.mark.parametrize("ext", [".exr", ".npy"])
def test_float_formats_round_trip_exactly(tmp_path, ext):
    d = _depth()
    out = write_depth(tmp_path / f"d{ext}", d)
    back = read_depth(out)
    assert back.dtype == np.float32 and back.shape == d.shape
    np.testing.assert_array_equal(back, d)
    assert _no_temp_files(tmp_path)


def test_exr_has_one_float_channel_z(tmp_path):
    write_depth(tmp_path / "d.exr", _depth())
    with OpenEXR.File(str(tmp_path / "d.exr"), separate_channels=True) as f:
        channels = f.channels()
        assert list(channels) == ["Z"]
        assert channels["Z"].pixels.dtype == np.float32


def test_png_is_round_of_exr_times_256(tmp_path):
    d = road_depth((40, 60), seed=2)
    write_depth(tmp_path / "d.exr", d)
    exr = read_depth(tmp_path / "d.exr")
    write_depth(tmp_path / "d.png", exr)
    raw = np.asarray(Image.open(tmp_path / "d.png"))
    assert raw.dtype == np.uint16
    np.testing.assert_array_equal(raw, np.rint(exr.astype(np.float64) * 256).astype(np.uint16))
    back = read_depth(tmp_path / "d.png")
    np.testing.assert_array_equal(back, raw.astype(np.float32) / 256)
    assert np.abs(back - exr).max() <= 0.5 / 256 + 1e-6
    assert (back[exr == 0] == 0).all()


def test_png_known_values(tmp_path):
    # 1 m -> 256; 80 m -> 20480; 0.5/256 rounds half to even -> 0 (invalid); 1.5/256 -> 2
    d = np.array([[1.0, 80.0], [0.5 / 256, 1.5 / 256], [0.0, PNG_MAX_DEPTH]], dtype=np.float32)
    write_depth(tmp_path / "k.png", d)
    raw = np.asarray(Image.open(tmp_path / "k.png"))
    np.testing.assert_array_equal(raw, [[256, 20480], [0, 2], [0, 65535]])


def test_png_overflow_raises_or_clips(tmp_path):
    d = np.array([[10.0, 300.0]], dtype=np.float32)
    with pytest.raises(
        RsdInputError, match=r"over\.png: 1 depths exceed the KITTI PNG maximum 255\.9961"
    ):
        write_depth(tmp_path / "over.png", d)
    assert not (tmp_path / "over.png").exists() and _no_temp_files(tmp_path)
    with pytest.warns(DepthValueWarning, match="clipped"):
        write_depth(tmp_path / "over.png", d, png_overflow="clip")
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "over.png")), [[2560, 65535]])


def test_float64_npy_is_read_as_float32(tmp_path):
    np.save(tmp_path / "d64.npy", np.array([[1.5, 2.25]], dtype=np.float64))
    back = read_depth(tmp_path / "d64.npy")
    assert back.dtype == np.float32
    np.testing.assert_array_equal(back, [[1.5, 2.25]])


def test_half_exr_is_read_as_float32(tmp_path):
    _exr(tmp_path / "h.exr", {"Z": np.array([[1.5, 2.0]], dtype=np.float16)})
    back = read_depth(tmp_path / "h.exr")
    assert back.dtype == np.float32
    np.testing.assert_array_equal(back, [[1.5, 2.0]])


def test_exr_other_channel_by_name(tmp_path):
    _exr(tmp_path / "d.exr", {"depth": np.ones((2, 2), dtype=np.float32)})
    np.testing.assert_array_equal(read_depth(tmp_path / "d.exr", channel="depth"), np.ones((2, 2)))


def test_write_creates_folders_and_replaces_existing(tmp_path):
    target = tmp_path / "a" / "b" / "d.npy"
    write_depth(target, np.ones((2, 2)))
    write_depth(target, np.full((2, 2), 3.0))
    np.testing.assert_array_equal(read_depth(target), np.full((2, 2), 3.0))
    assert _no_temp_files(target.parent)


def test_failed_write_leaves_the_old_file(tmp_path):
    target = tmp_path / "d.png"
    write_depth(target, np.ones((2, 2)))
    before = target.read_bytes()
    with pytest.raises(RsdInputError):
        write_depth(target, np.full((2, 2), 1000.0))
    assert target.read_bytes() == before and _no_temp_files(tmp_path)


def test_write_does_not_modify_the_callers_array(tmp_path):
    d = np.array([[np.nan, -1.0, 2.0]], dtype=np.float32)
    with pytest.warns(DepthValueWarning):
        write_depth(tmp_path / "d.npy", d)
    assert np.isnan(d[0, 0]) and d[0, 1] == -1.0


# ---------------------------------------------------------------------------------------------
# value policy


@pytest.mark.parametrize("ext", [".exr", ".npy"])
def test_nonfinite_values_are_counted_zeroed_or_raised(tmp_path, ext):
    d = np.ones((3, 4), dtype=np.float32)
    d[0, 0], d[1, 1], d[2, 2] = np.nan, np.inf, -np.inf
    path = tmp_path / f"nan{ext}"
    if ext == ".exr":
        _exr(path, {"Z": d})
    else:
        np.save(path, d)
    with pytest.warns(DepthValueWarning, match=rf"nan{ext}: 3 NaN/inf depth pixels set to 0"):
        back = read_depth(path)
    assert (
        np.isfinite(back).all() and back[0, 0] == back[1, 1] == back[2, 2] == 0 and back.sum() == 9
    )
    with pytest.raises(
        RsdInputError, match=rf"nan{ext}: depth: expected finite values, got 3 NaN/inf"
    ):
        read_depth(path, nonfinite="raise")


@pytest.mark.parametrize("ext", [".exr", ".npy"])
def test_negative_values_policy(tmp_path, ext):
    d = np.array([[-2.0, 1.0], [-0.5, 3.0]], dtype=np.float32)
    path = tmp_path / f"neg{ext}"
    if ext == ".exr":
        _exr(path, {"Z": d})
    else:
        np.save(path, d)
    with pytest.warns(DepthValueWarning, match="2 negative depth pixels set to 0"):
        np.testing.assert_array_equal(read_depth(path), [[0, 1], [0, 3]])
    with pytest.raises(RsdInputError, match="2 negative pixels"):
        read_depth(path, negative="raise")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_array_equal(read_depth(path, negative="keep"), d)


def test_nonfinite_write_policy(tmp_path):
    d = np.array([[np.nan, 1.0]])
    with pytest.raises(RsdInputError, match="1 NaN/inf"):
        write_depth(tmp_path / "d.exr", d, nonfinite="raise")
    assert not (tmp_path / "d.exr").exists()
    with pytest.warns(DepthValueWarning):
        write_depth(tmp_path / "d.exr", d)
    np.testing.assert_array_equal(read_depth(tmp_path / "d.exr"), [[0.0, 1.0]])


def test_float64_beyond_float32_range_becomes_nonfinite(tmp_path):
    with pytest.raises(RsdInputError, match="1 NaN/inf"):
        sanitize_depth(np.array([[1e300, 1.0]]), nonfinite="raise")


def test_unknown_policy_lists_known_ones(tmp_path):
    with pytest.raises(RsdInputError, match="known: zero, raise"):
        read_depth(tmp_path / "x.npy", nonfinite="ignore")
    with pytest.raises(RsdInputError, match="known: raise, clip"):
        write_depth(tmp_path / "x.png", np.ones((2, 2)), png_overflow="wrap")


# ---------------------------------------------------------------------------------------------
# bad files


@pytest.mark.parametrize("ext", FORMATS)
def test_truncated_file(tmp_path, ext):
    path = write_depth(
        tmp_path / f"t{ext}", sparse_lidar(road_depth((120, 300), seed=1), density=0.5)
    )
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(RsdInputError, match=rf"t{ext}: .*(corrupt|truncated)"):
        read_depth(path)


@pytest.mark.parametrize(
    "ext", [".exr", ".png"]
)  # .npy has no checksum: flipped bytes read as values
def test_corrupted_bytes_in_the_middle(tmp_path, ext):
    path = write_depth(
        tmp_path / f"c{ext}", sparse_lidar(road_depth((120, 300), seed=1), density=0.5)
    )
    data = bytearray(path.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = b"\xa5" * 64
    path.write_bytes(bytes(data))
    with pytest.raises(RsdInputError, match=rf"c{ext}: .*(corrupt|truncated)"):
        read_depth(path)


@pytest.mark.parametrize("ext", FORMATS)
def test_garbage_file(tmp_path, ext):
    path = tmp_path / f"g{ext}"
    path.write_bytes(b"this is not a depth map\n" * 20)
    with pytest.raises(RsdInputError, match=rf"g{ext}: "):
        read_depth(path)


@pytest.mark.parametrize("ext", FORMATS)
def test_empty_file(tmp_path, ext):
    path = tmp_path / f"e{ext}"
    path.write_bytes(b"")
    with pytest.raises(RsdInputError, match=rf"e{ext}: "):
        read_depth(path)


def test_8bit_png_as_depth(tmp_path):
    Image.fromarray(np.full((4, 5), 7, dtype=np.uint8)).save(tmp_path / "g8.png")
    with pytest.raises(
        RsdInputError, match=r"g8\.png: expected a 16-bit single-channel PNG .* got 8-bit grayscale"
    ):
        read_depth(tmp_path / "g8.png")


def test_rgb_png_as_depth(tmp_path):
    Image.fromarray(np.zeros((4, 5, 3), dtype=np.uint8)).save(tmp_path / "rgb.png")
    with pytest.raises(
        RsdInputError, match=r"rgb\.png: expected a 16-bit .* got RGB \(3 channels\)"
    ):
        read_depth(tmp_path / "rgb.png")


def test_jpeg_named_png_as_depth(tmp_path):
    Image.fromarray(np.zeros((4, 5), dtype=np.uint8)).save(tmp_path / "j.png", format="JPEG")
    with pytest.raises(RsdInputError, match=r"j\.png: expected a PNG file, got JPEG"):
        read_depth(tmp_path / "j.png")


@pytest.mark.parametrize(
    ("array", "match"),
    [
        (np.ones((3, 4), dtype=np.int32), "expected a float depth array, got dtype int32"),
        (np.ones((3, 4), dtype=bool), "expected a float depth array, got dtype bool"),
        (
            np.ones((3, 4, 2), dtype=np.float32),
            r"expected a 2-D depth map \(H, W\), got shape \(3, 4, 2\)",
        ),
        (np.ones(5, dtype=np.float32), r"expected a 2-D depth map \(H, W\), got shape \(5,\)"),
    ],
)
def test_bad_npy(tmp_path, array, match):
    np.save(tmp_path / "b.npy", array)
    with pytest.raises(RsdInputError, match=rf"b\.npy: {match}"):
        read_depth(tmp_path / "b.npy")


def test_pickled_npy_is_refused(tmp_path):
    np.save(tmp_path / "o.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(RsdInputError, match=r"o\.npy: not a readable \.npy file"):
        read_depth(tmp_path / "o.npy")


def test_exr_integer_channel(tmp_path):
    _exr(tmp_path / "u.exr", {"Z": np.ones((2, 3), dtype=np.uint32)})
    with pytest.raises(
        RsdInputError, match=r"u\.exr: expected a float EXR channel 'Z', got uint32"
    ):
        read_depth(tmp_path / "u.exr")


def test_exr_without_z_channel_lists_the_channels(tmp_path):
    rgb = np.ones((2, 3), dtype=np.float32)
    _exr(tmp_path / "rgb.exr", {"R": rgb, "G": rgb, "B": rgb})
    with pytest.raises(
        RsdInputError, match=r"rgb\.exr: expected an EXR channel 'Z', found \['B', 'G', 'R'\]"
    ):
        read_depth(tmp_path / "rgb.exr")


@pytest.mark.parametrize("ext", FORMATS)
def test_expected_shape_on_read_and_write(tmp_path, ext):
    path = write_depth(tmp_path / f"s{ext}", np.ones((3, 4)))
    assert read_depth(path, expected_shape=(3, 4)).shape == (3, 4)
    with pytest.raises(RsdInputError, match=rf"s{ext}: expected shape \(4, 3\), got \(3, 4\)"):
        read_depth(path, expected_shape=(4, 3))
    with pytest.raises(RsdInputError, match=r"expected shape \(4, 3\), got \(3, 4\)"):
        write_depth(tmp_path / f"w{ext}", np.ones((3, 4)), expected_shape=(4, 3))
    assert not (tmp_path / f"w{ext}").exists()


def test_write_rejects_non_2d_and_non_numbers(tmp_path):
    with pytest.raises(RsdInputError, match=r"expected a 2-D depth map"):
        write_depth(tmp_path / "d.exr", np.ones((2, 2, 1)))
    with pytest.raises(RsdInputError, match="dtype kind"):
        write_depth(tmp_path / "d.exr", np.array([["a"]]))


def test_missing_file_and_unknown_format(tmp_path):
    with pytest.raises(RsdInputError, match=r"nope\.exr: no such file"):
        read_depth(tmp_path / "nope.exr")
    (tmp_path / "d.tiff").write_bytes(b"")
    with pytest.raises(
        RsdInputError, match=r"d\.tiff: unknown depth format '\.tiff'; known: \.exr, \.png, \.npy"
    ):
        read_depth(tmp_path / "d.tiff")
    with pytest.raises(RsdInputError, match="unknown depth format"):
        write_depth(tmp_path / "d.jpg", np.ones((2, 2)))
    (tmp_path / "dir.npy").mkdir()
    with pytest.raises(RsdInputError, match="not a regular file"):
        read_depth(tmp_path / "dir.npy")


# ---------------------------------------------------------------------------------------------
# RGB, labels, JSON


def test_rgb_round_trip_and_errors(tmp_path):
    rgb = np.random.default_rng(0).integers(0, 256, size=(5, 6, 3), dtype=np.uint8)
    write_rgb(tmp_path / "im.png", rgb)
    back = read_rgb(tmp_path / "im.png", expected_shape=(5, 6))
    np.testing.assert_array_equal(back, rgb)
    with pytest.raises(RsdInputError, match=r"expected size"):
        read_rgb(tmp_path / "im.png", expected_shape=(6, 5))
    with pytest.raises(RsdInputError, match="dtype uint8"):
        write_rgb(tmp_path / "x.png", rgb.astype(np.uint16))
    with pytest.raises(RsdInputError, match=r"expected shape \(\*, \*, 3\)"):
        write_rgb(tmp_path / "x.png", rgb[..., 0])
    Image.fromarray(rgb[..., 0]).save(tmp_path / "gray.png")
    with pytest.raises(
        RsdInputError, match=r"gray\.png: expected an 8-bit RGB image, got 8-bit grayscale"
    ):
        read_rgb(tmp_path / "gray.png")
    (tmp_path / "trunc.png").write_bytes((tmp_path / "im.png").read_bytes()[:40])
    with pytest.raises(RsdInputError, match=r"trunc\.png"):
        read_rgb(tmp_path / "trunc.png")


def test_labels_round_trip_and_errors(tmp_path):
    labels = np.array([[0, 1, 2], [9, 10, 255]])
    write_labels(tmp_path / "l.png", labels)
    back = read_labels(tmp_path / "l.png", expected_shape=(2, 3))
    assert back.dtype == np.uint8
    np.testing.assert_array_equal(back, labels)
    with pytest.raises(RsdInputError, match=r"class ids in 0…255, got range 0…256"):
        write_labels(tmp_path / "x.png", np.array([[0, 256]]))
    with pytest.raises(RsdInputError, match="dtype kind"):
        write_labels(tmp_path / "x.png", np.array([[0.5]]))
    write_rgb(tmp_path / "rgb.png", np.zeros((2, 3, 3), dtype=np.uint8))
    with pytest.raises(
        RsdInputError,
        match=r"rgb\.png: expected an 8-bit single-channel class-id PNG, got RGB \(3 channels\)",
    ):
        read_labels(tmp_path / "rgb.png")
    write_depth(tmp_path / "d16.png", np.ones((2, 3)))
    with pytest.raises(RsdInputError, match="class-id PNG"):
        read_labels(tmp_path / "d16.png")


def test_json_round_trip_with_numpy_values(tmp_path):
    obj = {
        "scale": np.float32(1.5),
        "n": np.int64(3),
        "mask": np.array([True, False]),
        "path": Path("a/b"),
        "x": [1.0, float("nan")],
    }
    write_json_atomic(tmp_path / "m.json", obj)
    back = read_json(tmp_path / "m.json")
    assert (
        back["scale"] == 1.5
        and back["n"] == 3
        and back["mask"] == [True, False]
        and back["path"] == "a/b"
    )
    assert back["x"] == [1.0, None]  # strict JSON: NaN is written as null
    assert _no_temp_files(tmp_path)


def test_json_errors_name_the_file(tmp_path):
    (tmp_path / "bad.json").write_text('{"a": 1,\n "b": }')
    with pytest.raises(RsdInputError, match=r"bad\.json: invalid JSON at line 2, column 7"):
        read_json(tmp_path / "bad.json")
    with pytest.raises(RsdInputError, match=r"none\.json: no such file"):
        read_json(tmp_path / "none.json")
    with pytest.raises(RsdInputError, match=r"o\.json: cannot write as JSON"):
        write_json_atomic(tmp_path / "o.json", {"x": object()})
    assert not (tmp_path / "o.json").exists()
    (tmp_path / "bin.json").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(RsdInputError, match=r"bin\.json: not a UTF-8"):
        read_json(tmp_path / "bin.json")


def test_json_is_standard_text(tmp_path):
    write_json_atomic(tmp_path / "s.json", {"a": [1, 2]})
    assert json.loads((tmp_path / "s.json").read_text()) == {"a": [1, 2]}
    assert oct(os.stat(tmp_path / "s.json").st_mode & 0o777) == "0o644"


# ---------------------------------------------------------------------------------------------
# frames


def test_list_and_match_frames(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for name in ("0002", "0001", "0003"):
        write_depth(a / f"{name}.png", np.ones((2, 2)))
    for name in ("0001", "0002", "0004"):
        write_depth(b / f"{name}.exr", np.ones((2, 2)))
    (a / "notes.txt").write_text("ignored")
    (a / ".0005.png.tmp").write_bytes(b"")  # a temp file from an unfinished write
    (a / ".hidden.png").write_bytes(b"")
    (a / "sub.npy").mkdir()
    frames_a = list_frames(a)
    assert list(frames_a) == ["0001", "0002", "0003"]
    assert frames_a["0001"] == a / "0001.png"
    m = match_frames(frames_a, list_frames(b))
    assert [(s, p.name, q.name) for s, p, q in m.pairs] == [
        ("0001", "0001.png", "0001.exr"),
        ("0002", "0002.png", "0002.exr"),
    ]
    assert m.only_left == ["0003"] and m.only_right == ["0004"] and not m.complete
    assert match_frames(frames_a, frames_a).complete
    assert list(list_frames(a, suffixes=(".exr",))) == []


def test_list_frames_errors(tmp_path):
    write_depth(tmp_path / "0001.png", np.ones((2, 2)))
    write_depth(tmp_path / "0001.npy", np.ones((2, 2)))
    with pytest.raises(RsdInputError, match=r"two files for frame '0001': 0001\.npy and 0001\.png"):
        list_frames(tmp_path)
    with pytest.raises(RsdInputError, match="no such folder"):
        list_frames(tmp_path / "missing")
