"""Samples, the dataset and label folders: validation and resizing."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rsd._validate import RsdInputError
from rsd.io import write_depth
from rsd.student import FolderSamples, StudentDataset, StudentSample, check_sample, drive_samples
from rsd.student.data import resize_label
from rsd.student.targets import resolve_label_folder
from tests.student.conftest import write_drive


def _sample(h: int = 8, w: int = 12) -> StudentSample:
    rgb = np.zeros((h, w, 3), np.uint8)
    label = np.full((h, w), 5.0, np.float32)
    return StudentSample(rgb=rgb, label=label, name="f0")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(label=np.ones((8, 11), np.float32)), r"f0: label: expected shape \(8, 12\)"),
        (dict(label=np.zeros((8, 12), np.float32)), "f0: label: empty valid mask"),
        (dict(label=np.full((8, 12), np.nan, np.float32)), "NaN/inf"),
        (dict(label=-np.ones((8, 12), np.float32)), "expected depth >= 0"),
        (dict(rgb=np.zeros((8, 12, 3), np.float32)), "rgb"),
        (dict(rgb=np.zeros((8, 12), np.uint8)), "rgb"),
        (dict(rgb=np.zeros((8, 12, 4), np.uint8)), r"expected \(H, W, 3\) uint8"),
    ],
)
def test_bad_samples_are_named(change: dict, message: str) -> None:
    values = {"rgb": _sample().rgb, "label": _sample().label, "name": "f0", **change}
    with pytest.raises(RsdInputError, match=message):
        check_sample(StudentSample(**values))


def test_dataset_resizes_and_keeps_invalid_pixels_invalid() -> None:
    label = np.zeros((40, 120), np.float32)
    label[20:, :] = 10.0
    label[20:, 60:] = 30.0
    sample = StudentSample(rgb=np.full((40, 120, 3), 255, np.uint8), label=label)
    ds = StudentDataset([sample], size=(20, 60))
    rgb, lab = ds[0]
    assert rgb.shape == (3, 20, 60) and rgb.dtype == torch.float32
    torch.testing.assert_close(rgb, torch.ones_like(rgb))
    # Nearest-neighbour: only values that exist in the label, never a blend with 0.
    assert set(np.unique(lab.numpy()).tolist()) == {0.0, 10.0, 30.0}
    assert (lab[:10] == 0).all() and (lab[10:, :30] == 10).all() and (lab[10:, 30:] == 30).all()


def test_preload_and_lazy_give_the_same_items(train_frames: list) -> None:
    samples = [
        StudentSample(rgb, depth, f"f{i}") for i, (rgb, depth) in enumerate(train_frames[:4])
    ]
    eager, lazy = (
        StudentDataset(samples, size=(16, 48)),
        StudentDataset(samples, size=(16, 48), preload=False),
    )
    for i in range(4):
        for a, b in zip(eager[i], lazy[i]):
            torch.testing.assert_close(a, b, atol=1 / 255 / 2 + 1e-6, rtol=0)


class _Counting:
    """A sample source that counts reads, and can fail at one index (an interrupted spill)."""

    def __init__(self, samples: list, fail_at: int | None = None) -> None:
        self.samples, self.fail_at, self.reads = samples, fail_at, 0
        self.names = [s.name for s in samples]

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, i: int) -> StudentSample:
        if i == self.fail_at:
            raise KeyboardInterrupt
        self.reads += 1
        return self.samples[i]


def test_spilled_samples_equal_the_in_memory_ones_and_are_reused(
    tmp_path, train_frames: list
) -> None:
    samples = [
        StudentSample(rgb, depth, f"f{i}") for i, (rgb, depth) in enumerate(train_frames[:6])
    ]
    eager = StudentDataset(samples, size=(16, 48))
    source = _Counting(samples)
    spilled = StudentDataset(source, size=(16, 48), spill=tmp_path / "spill", names=source.names)
    assert source.reads == 6
    assert (tmp_path / "spill" / "rgb.u8").stat().st_size == 6 * 3 * 16 * 48
    for i in range(6):
        for a, b in zip(eager[i], spilled[i]):
            assert torch.equal(a, b)
    # A complete spill of the same frames and size is reused without reading a frame.
    again = _Counting(samples)
    StudentDataset(again, size=(16, 48), spill=tmp_path / "spill", names=again.names)
    assert again.reads == 0
    # Other frames (or another size) rebuild it.
    other = _Counting(samples[::-1])
    rebuilt = StudentDataset(other, size=(16, 48), spill=tmp_path / "spill", names=other.names)
    assert other.reads == 6 and torch.equal(rebuilt[0][0], eager[5][0])


def test_interrupted_spill_continues_where_it_stopped(
    tmp_path, monkeypatch, train_frames: list
) -> None:
    import rsd.student.data as data

    samples = [
        StudentSample(rgb, depth, f"f{i}") for i, (rgb, depth) in enumerate(train_frames[:7])
    ]
    monkeypatch.setattr(data, "_SPILL_EVERY", 2)  # record progress every 2 frames
    first = _Counting(samples, fail_at=5)
    with pytest.raises(KeyboardInterrupt):
        StudentDataset(first, size=(16, 48), spill=tmp_path / "spill", names=first.names)
    assert first.reads == 5
    rest = _Counting(samples)
    resumed = StudentDataset(rest, size=(16, 48), spill=tmp_path / "spill", names=rest.names)
    assert rest.reads == 3  # indices 4, 5, 6: progress was last recorded after index 3
    eager = StudentDataset(samples, size=(16, 48))
    for i in range(7):
        assert torch.equal(resumed[i][0], eager[i][0]) and torch.equal(resumed[i][1], eager[i][1])


def test_label_lost_by_resizing_is_an_error() -> None:
    label = np.zeros((64, 64), np.float32)
    label[1, 1] = 5.0  # one point that nearest-neighbour downsampling to 4×4 misses
    with pytest.raises(RsdInputError, match="no valid pixel left after resizing"):
        StudentDataset(
            [StudentSample(np.zeros((64, 64, 3), np.uint8), label, "sparse")], size=(4, 4)
        )


def test_empty_source_is_an_error() -> None:
    with pytest.raises(RsdInputError, match="at least one sample"):
        StudentDataset([], size=(8, 8))


def test_resize_label_identity() -> None:
    lab = torch.rand(1, 5, 7)
    assert resize_label(lab, (5, 7)) is lab


def test_folder_samples_read_a_drive(tmp_path, train_frames: list) -> None:
    drive = write_drive(tmp_path / "drive", train_frames[:3])
    src = FolderSamples(drive / "rgb", drive / "depth")
    assert len(src) == 3 and src.names == ["000000", "000001", "000002"]
    sample = src[1]
    np.testing.assert_array_equal(sample.rgb, train_frames[1][0])
    np.testing.assert_allclose(sample.label, train_frames[1][1], rtol=0, atol=0)
    both = drive_samples([drive, drive], "exact")
    assert len(both) == 6
    np.testing.assert_array_equal(both[4].rgb, train_frames[1][0])
    lidar = drive_samples(drive, "lidar")[0]
    assert 0 < (lidar.label > 0).mean() < 0.5


def test_frames_without_labels_are_listed(tmp_path, train_frames: list) -> None:
    drive = write_drive(tmp_path / "drive", train_frames[:3])
    (drive / "depth" / "000001.exr").unlink()
    with pytest.raises(RsdInputError, match=r"1 of 3 frames have no label .*: 000001"):
        FolderSamples(drive / "rgb", drive / "depth")


def test_label_file_of_the_wrong_size_is_named(tmp_path, train_frames: list) -> None:
    drive = write_drive(tmp_path / "drive", train_frames[:2])
    write_depth(drive / "depth" / "000001.exr", np.ones((16, 48), np.float32))
    src = FolderSamples(drive / "rgb", drive / "depth")
    with pytest.raises(RsdInputError, match=r"000001\.exr: label: expected shape \(32, 96\)"):
        src[1]
    with pytest.raises(RsdInputError, match=r"000001\.exr"):
        StudentDataset(src, size=(32, 96))


def test_empty_label_file_is_named(tmp_path, train_frames: list) -> None:
    drive = write_drive(tmp_path / "drive", train_frames[:2])
    write_depth(drive / "depth" / "000000.exr", np.zeros((32, 96), np.float32))
    with pytest.raises(RsdInputError, match=r"000000\.exr: label: empty valid mask"):
        StudentDataset(FolderSamples(drive / "rgb", drive / "depth"), size=(32, 96))


def test_label_sources_resolve(tmp_path, train_frames: list) -> None:
    drive = write_drive(tmp_path / "drive", train_frames[:1])
    assert resolve_label_folder(drive, "exact") == drive / "depth"
    assert resolve_label_folder(drive, "lidar:annotated") == drive / "lidar" / "annotated"
    assert resolve_label_folder(drive, drive / "depth") == drive / "depth"
    with pytest.raises(RsdInputError, match="rsd calibrate"):
        resolve_label_folder(drive, "masked_ransac")
    (drive / "labels" / "masked_ransac").mkdir(parents=True)
    assert resolve_label_folder(drive, "masked_ransac") == drive / "labels" / "masked_ransac"
    with pytest.raises(RsdInputError, match="masked_ransac"):
        resolve_label_folder(drive, "no_such_method")
    with pytest.raises(RsdInputError, match="rgb/ folder"):
        drive_samples(tmp_path / "nowhere", "exact")
