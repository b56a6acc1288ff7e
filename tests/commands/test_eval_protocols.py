"""``rsd eval`` with the protocols people publish: monodepth2's (stacked pred_disps.npy, gt_depths.npz,
bilinear resize to the ground truth, median scaling) and affine-invariant disparity (Depth Anything,
least squares in disparity), checked against monodepth2's formulas written out here."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rsd.cli import main
from rsd.io import read_depth_stack, write_json_atomic
from rsd.metrics import align, resize_bilinear
from tests.factories import road_depth, write_depth_folder

MIN_DEPTH, MAX_DEPTH = 1e-3, 80.0
GARG = (0.40810811, 0.99189189, 0.03594771, 0.96405229)


def compute_errors(gt: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    """monodepth2's evaluate_depth.compute_errors, verbatim in numpy."""
    thresh = np.maximum((gt / pred), (pred / gt))
    a1 = (thresh < 1.25).mean()
    a2 = (thresh < 1.25**2).mean()
    a3 = (thresh < 1.25**3).mean()
    rmse = np.sqrt(((gt - pred) ** 2).mean())
    rmse_log = np.sqrt(((np.log(gt) - np.log(pred)) ** 2).mean())
    abs_rel = np.mean(np.abs(gt - pred) / gt)
    sq_rel = np.mean(((gt - pred) ** 2) / gt)
    return {
        "abs_rel": abs_rel,
        "sq_rel": sq_rel,
        "rmse": rmse,
        "rmse_log": rmse_log,
        "d1": a1,
        "d2": a2,
        "d3": a3,
    }


def _torch_resize(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    torch = pytest.importorskip("torch")
    t = torch.from_numpy(image.astype(np.float64))[None, None]
    return torch.nn.functional.interpolate(t, size=shape, mode="bilinear", align_corners=False)[
        0, 0
    ].numpy()


def _monodepth2_eval(
    gt_depths: list[np.ndarray], pred_disps: np.ndarray, *, resize
) -> list[dict[str, float]]:
    """monodepth2's evaluate loop (Garg crop, 1e-3…80 m, median scaling) with ``resize`` as cv2.resize."""
    rows = []
    for gt_depth, pred_disp in zip(gt_depths, pred_disps):
        gt_height, gt_width = gt_depth.shape[:2]
        pred_disp = resize(pred_disp, (gt_height, gt_width))
        pred_depth = 1 / pred_disp
        mask = np.logical_and(gt_depth > MIN_DEPTH, gt_depth < MAX_DEPTH)
        crop = np.array(
            [GARG[0] * gt_height, GARG[1] * gt_height, GARG[2] * gt_width, GARG[3] * gt_width]
        ).astype(np.int32)
        crop_mask = np.zeros(mask.shape)
        crop_mask[crop[0] : crop[1], crop[2] : crop[3]] = 1
        mask = np.logical_and(mask, crop_mask)
        pred_depth, gt = pred_depth[mask], gt_depth[mask]
        ratio = np.median(gt) / np.median(pred_depth)
        pred_depth = np.clip(pred_depth * ratio, MIN_DEPTH, MAX_DEPTH)
        rows.append(compute_errors(gt, pred_depth))
    return rows


@pytest.mark.parametrize(
    ("src", "dst"), [((24, 80), (75, 248)), ((75, 248), (24, 80)), ((10, 31), (37, 19))]
)
def test_resize_bilinear_matches_cv2_convention(src, dst) -> None:
    image = np.random.default_rng(0).uniform(0.01, 1.0, size=src).astype(np.float32)
    np.testing.assert_allclose(
        resize_bilinear(image, dst), _torch_resize(image, dst), rtol=1e-5, atol=1e-6
    )


def _kitti_like_gt(seed: int, shape: tuple[int, int]) -> np.ndarray:
    depth = road_depth(shape, seed=seed).astype(np.float32)
    sparse = np.random.default_rng(seed).random(shape) < 0.3  # LiDAR-like: 30 % of the pixels
    return np.where(sparse, depth, 0).astype(np.float32)


def test_monodepth2_protocol_on_stacked_files(tmp_path, capsys) -> None:
    # gt_depths.npz as monodepth2's export_gt_depth.py writes it: frames of different sizes, an object array
    shapes = [(75, 248), (74, 245), (76, 250)]
    gt_depths = [_kitti_like_gt(i, s) for i, s in enumerate(shapes)]
    np.savez_compressed(tmp_path / "gt_depths.npz", data=np.array(gt_depths, dtype=object))
    # pred_disps.npy: (N, 24, 80) sigmoid-like disparities of a model, unknown scale
    rng = np.random.default_rng(1)
    dense = [road_depth((24, 80), seed=10 + i) for i in range(3)]
    pred_disps = np.stack(
        [
            np.where(d > 0, 0.3 / np.maximum(d, 1e-3), 0.01) * rng.uniform(0.9, 1.1, d.shape)
            for d in dense
        ]
    ).astype(np.float32)
    np.save(tmp_path / "pred_disps.npy", pred_disps)
    argv = [
        "eval",
        "--pred",
        str(tmp_path / "pred_disps.npy"),
        "--gt",
        str(tmp_path / "gt_depths.npz"),
        "--pred-space",
        "disparity",
        "--resize-to-gt",
        "--align",
        "median",
        "--out",
        str(tmp_path / "r.json"),
    ]
    assert main(argv) == 2  # the pickled object array is refused unless trusted
    assert "--allow-pickle" in capsys.readouterr().err
    assert main([*argv, "--allow-pickle"]) == 0
    record = json.loads((tmp_path / "r.json").read_text())
    expected = _monodepth2_eval(gt_depths, pred_disps, resize=_torch_resize)
    assert len(record["frames"]) == 3
    for row, ref in zip(record["frames"], expected):
        for key, value in ref.items():
            assert row[key] == pytest.approx(value, rel=1e-4, abs=1e-6), key
    for key in ("abs_rel", "rmse", "d1"):
        assert record["aggregate"][key] == pytest.approx(
            np.mean([r[key] for r in expected]), rel=1e-4
        )


def test_depth_anything_style_disparity_needs_lsq_in_disparity(tmp_path, capsys) -> None:
    gts = [road_depth((40, 120), seed=i) for i in range(2)]
    write_depth_folder(tmp_path / "gt", {f"{i:06d}": g for i, g in enumerate(gts)})
    # affine-invariant disparity (larger = nearer), as Depth Anything writes: rel = a/d + b, sky = 0
    rel = np.stack([np.where(g > 0, 37.0 / np.maximum(g, 1e-6) - 0.4, 0.0) for g in gts]).astype(
        np.float32
    )
    np.save(tmp_path / "da.npy", rel)
    base = [
        "eval",
        "--pred",
        str(tmp_path / "da.npy"),
        "--gt",
        str(tmp_path / "gt"),
        "--out",
        str(tmp_path / "r.json"),
    ]
    assert main([*base, "--align", "lsq-disparity"]) == 0
    record = json.loads((tmp_path / "r.json").read_text())
    for row, gt, pred in zip(record["frames"], gts, rel):
        # the reference: least squares on 1/gt over the valid Garg-crop pixels, then compute_errors
        h, w = gt.shape
        crop = np.zeros(gt.shape, bool)
        crop[int(GARG[0] * h) : int(GARG[1] * h), int(GARG[2] * w) : int(GARG[3] * w)] = True
        valid = crop & (gt > MIN_DEPTH) & (gt < MAX_DEPTH)
        s, t = np.linalg.lstsq(
            np.stack([pred[valid], np.ones(valid.sum())], 1).astype(np.float64),
            1.0 / gt[valid].astype(np.float64),
            rcond=None,
        )[0]
        depth = np.clip(1.0 / np.maximum(s * pred[valid] + t, 1 / MAX_DEPTH), MIN_DEPTH, MAX_DEPTH)
        ref = compute_errors(gt[valid].astype(np.float64), depth)
        for key, value in ref.items():
            assert row[key] == pytest.approx(value, rel=1e-4, abs=1e-6), key
        assert row["align_scale"] == pytest.approx(s, rel=1e-4)
    assert record["aggregate"]["abs_rel"] < 1e-3  # exactly affine in disparity: recovered
    # the same file scored as metric depth is refused only when declared relative; declare it
    write_json_atomic(tmp_path / "predict.json", {"kind": "relative", "space": "disparity"})
    assert main(base) == 2
    assert "--align" in capsys.readouterr().err
    assert (
        main([*base, "--align", "lsq-disparity"]) == 0
    )  # the declared space is the default --pred-space


def test_median_and_lsq_alignment_in_depth() -> None:
    gt = road_depth((40, 120), seed=3)
    rel = np.where(gt > 0, 0.25 * gt + 2.0, 0).astype(np.float32)
    aligned, fit = align(rel, gt, method="lsq")
    ok = (gt > 0) & (gt < 80)
    np.testing.assert_allclose(aligned[ok], gt[ok], rtol=1e-4)
    assert (fit["scale"], fit["shift"]) == pytest.approx((4.0, -8.0), rel=1e-4)
    scaled, fit = align(0.5 * gt, gt, method="median")
    np.testing.assert_allclose(scaled, gt, rtol=1e-6)
    assert fit == {"scale": pytest.approx(2.0), "shift": 0.0}


def test_relative_folder_refused_without_align(tmp_path, capsys) -> None:
    gt = road_depth((40, 120), seed=0)
    write_depth_folder(tmp_path / "gt", {"000000": gt})
    write_depth_folder(tmp_path / "rel", {"000000": np.where(gt > 0, 1 / np.maximum(gt, 1e-3), 0)})
    write_json_atomic(
        tmp_path / "rel" / "teacher.json",
        {"teacher": "relative-emulator", "kind": "relative", "space": "disparity"},
    )
    assert main(["eval", "--pred", str(tmp_path / "rel"), "--gt", str(tmp_path / "gt")]) == 2
    err = capsys.readouterr().err
    assert "relative" in err and "--align median, lsq or lsq-disparity" in err
    assert (
        main(
            [
                "eval",
                "--pred",
                str(tmp_path / "rel"),
                "--gt",
                str(tmp_path / "gt"),
                "--align",
                "lsq-disparity",
            ]
        )
        == 0
    )


def test_stack_reader_shapes(tmp_path) -> None:
    np.save(tmp_path / "s.npy", np.ones((2, 4, 5), np.float32))
    assert [m.shape for m in read_depth_stack(tmp_path / "s.npy")] == [(4, 5), (4, 5)]
    np.savez(tmp_path / "s.npz", data=np.ones((3, 4, 5), np.float32))
    assert len(read_depth_stack(tmp_path / "s.npz")) == 3
