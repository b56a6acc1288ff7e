"""Shared fixtures of the student tests: tiny synthetic frames and small networks (32×96)."""

from __future__ import annotations

import pytest

from rsd.student import StudentConfig, StudentSample, TrainConfig
from tests.factories import student_frames

#: A network small enough that the default tests train it in about a second per run.
TINY_MODEL = StudentConfig(base_width=8, max_width=32, levels=3, input_height=32, input_width=96)


def tiny_config(**overrides: object) -> TrainConfig:
    """Settings for the tiny network: 32×96 input, all frames, batch 8."""
    base = TrainConfig(model=TINY_MODEL, epochs=3, batch_size=8, lr=3e-3, max_frames=None)
    return base.with_overrides(**overrides)


def as_samples(frames: list, *, prefix: str = "frame") -> list[StudentSample]:
    return [
        StudentSample(rgb=rgb, label=depth, name=f"{prefix}{i:03d}")
        for i, (rgb, depth) in enumerate(frames)
    ]


@pytest.fixture(scope="session")
def train_frames() -> list:
    return student_frames(48, shape=(32, 96), seed=1)


@pytest.fixture(scope="session")
def heldout_frames() -> list:
    return student_frames(16, shape=(32, 96), seed=2)


def write_drive(root, frames: list, *, lidar_density: float | None = 0.3, seed: int = 0):  # type: ignore[no-untyped-def]
    """Write ``frames`` (rgb, depth) in the rendered-drive layout: rgb/, depth/ (EXR), lidar/raw/.

    LiDAR is a seeded random subset of the exact depth (KITTI uint16 PNG), enough for the student
    code, which reads only these folders.
    """
    from rsd.io import write_depth, write_rgb
    from tests.factories import sparse_lidar

    for i, (rgb, depth) in enumerate(frames):
        name = f"{i:06d}"
        write_rgb(root / "rgb" / f"{name}.png", rgb)
        write_depth(root / "depth" / f"{name}.exr", depth)
        if lidar_density is not None:
            write_depth(
                root / "lidar" / "raw" / f"{name}.png",
                sparse_lidar(depth, density=lidar_density, seed=seed + i),
            )
    return root
