from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.teachers import TeacherFrame, create
from rsd.teachers.hf import _resized_size, preprocess
from tests.factories import tiny_depth_anything as _tiny_depth_anything

transformers = pytest.importorskip("transformers")
torch = pytest.importorskip("torch")


def test_dpt_resize_rule() -> None:
    # KITTI at 518: the height's scale (1.38) is closer to 1 than the width's (0.42).
    assert _resized_size(375, 1242, 518, 14) == (518, round(1242 * 518 / 375 / 14) * 14)
    x = preprocess(np.zeros((30, 40, 3), np.uint8), size=28, multiple=14)
    assert x.shape == (3, 28, 42) and x.dtype == np.float32


@pytest.mark.parametrize("depth_type", ["relative", "metric"])
def test_tiny_model_predicts_batched_at_frame_size(tmp_path: Path, depth_type: str) -> None:
    folder = _tiny_depth_anything(tmp_path / "tiny", depth_type=depth_type)
    t = create("transformers", model=str(folder), device="cpu", batch_size=2)
    assert t.kind == depth_type and t.params()["input_size"] == 56
    rng = np.random.default_rng(0)
    frames = [
        TeacherFrame(f"{i:06d}", i, rgb=rng.integers(0, 255, (30, 50, 3), dtype=np.uint8))
        for i in range(3)
    ]
    frames.append(TeacherFrame("000003", 3, rgb=rng.integers(0, 255, (20, 28, 3), dtype=np.uint8)))
    outs = t.predict_batch(frames)
    assert [o.prediction.shape for o in outs] == [(30, 50)] * 3 + [(20, 28)]
    assert all(np.all(np.isfinite(o.prediction)) for o in outs)
    assert outs[0].space == ("disparity" if depth_type == "relative" else "depth")
    # Batching does not change a frame's prediction.
    single = t.predict(frames[1])
    assert np.allclose(single.prediction, outs[1].prediction, atol=1e-5)


def test_missing_model_says_how_to_provide_it(tmp_path: Path) -> None:
    with pytest.raises(RsdInputError, match=r"never downloads.*huggingface-cli download"):
        create("transformers", model="depth-anything/Not-A-Real-Model-hf", cache_dir=str(tmp_path))
    with pytest.raises(RsdInputError, match="never downloads"):
        create("transformers", model=str(tmp_path / "missing"))


def test_frames_without_rgb_are_refused(tmp_path: Path) -> None:
    t = create("transformers", model=str(_tiny_depth_anything(tmp_path / "tiny")), device="cpu")
    with pytest.raises(RsdInputError, match="no RGB"):
        t.predict(TeacherFrame("000000", depth=np.ones((8, 8), np.float32)))
