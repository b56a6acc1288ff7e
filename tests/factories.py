"""Synthetic data factories of the test suite; those the benchmark scripts share live in rsd.testing
(re-exported here under their old names). Append new factories; keep existing ones."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rsd.testing import (  # noqa: F401  (shared with bench/; re-exported under the old names)
    KITTI_FIXTURE_SIZE,
    AnalyticCaster,
    CalibrationFrame,
    corrupt_depth_labels,
    make_affine_points,
    make_calibration_frame,
    render_depth_semantics,
    road_caster,
    road_depth,
    step_caster,
    street_caster,
    street_frames,
    student_frames,
    write_kitti_root,
)

# --- depth maps and files for rsd.metrics / rsd.io / CLI tests -------------------------------


def sparse_lidar(
    depth: NDArray[np.floating], *, density: float = 0.05, seed: int = 0
) -> NDArray[np.float32]:
    """Keep a seeded random ``density`` fraction of the pixels of ``depth``; zero the rest."""
    keep = np.random.default_rng(seed).random(depth.shape) < density
    return np.where(keep, depth, 0.0).astype(np.float32)


def relative_inverse_depth(
    depth: NDArray[np.floating], *, scale: float = 0.5, shift: float = 0.005
) -> NDArray[np.float32]:
    """Relative-teacher output affine in inverse depth: ``1/z = scale·rel + shift`` exactly.

    Pixels with ``z = 0`` (sky) get ``rel = 0``.
    """
    inv = np.divide(1.0, depth, out=np.zeros(depth.shape, dtype=np.float64), where=depth > 0)
    return np.where(depth > 0, (inv - shift) / scale, 0.0).astype(np.float32)


def write_depth_folder(folder, frames, *, ext=".npy", **write_options):  # type: ignore[no-untyped-def]
    """Write each ``name -> depth`` of the dict ``frames`` to ``folder/name{ext}`` (rsd.io.write_depth)."""
    from pathlib import Path

    from rsd.io import write_depth

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    for name, depth in frames.items():
        write_depth(out / f"{name}{ext}", depth, **write_options)
    return out


# -- rendering (issue 3): tiny procedural scenes with known answers ------------------------------


def make_box_scene(boxes, *, speed: float = 0.0, frames: int = 1):  # type: ignore[no-untyped-def]
    """A :class:`rsd.scene.Scene` of axis-aligned boxes ``[(lo, hi, class_id), ...]`` (world metres).

    The camera is the scene's default drive: 1.65 m above the road at the origin, looking along +x,
    moving at ``speed`` m/s.
    """
    from rsd.scene.materials import Material
    from rsd.scene.scene import Scene, SceneObject
    from rsd.scene.shapes import box

    grey = Material("grey", color=(0.5, 0.5, 0.5), pattern="concrete", texture_seed=1)
    objects = [
        SceneObject(f"box{k}", box(lo, hi), int(cls), grey) for k, (lo, hi, cls) in enumerate(boxes)
    ]
    return Scene(recipe_name="test", seed=0, objects=objects, frames=frames, fps=10.0, speed=speed)


def make_wall_scene(distance: float = 10.0):  # type: ignore[no-untyped-def]
    """A fronto-parallel wall (class 3) ``distance`` metres in front of the camera, filling the view."""
    return make_box_scene([((distance, -500.0, -500.0), (distance + 1.0, 500.0, 500.0), 3)])


def make_flat_road_scene(length: float = 2000.0):  # type: ignore[no-untyped-def]
    """An infinite-looking flat road (class 1, top face z = 0) in front of and around the camera."""
    return make_box_scene([((-10.0, -1000.0, -1.0), (length, 1000.0, 0.0), 1)])


# --- results store (rsd.report): a small synthetic store written with rsd/results/schema.sql --

_TASK_INSERT = (
    "INSERT INTO tasks (key, stage, label, status, error, wall_s, worker, run_id, finished_at) "
    "VALUES (?,?,?,?,?,?,?,?,?)"
)
REPORT_METHODS = ("baseline", "mse", "masked_mse", "ransac", "masked_ransac")
# Mean AbsRel at 0 % outliers and its growth per unit outlier rate, per method (baseline flat).
_REPORT_ABS_REL = {
    "baseline": (0.17, 0.0),
    "mse": (0.15, 1.2),
    "masked_mse": (0.134, 0.9),
    "ransac": (0.152, 0.25),
    "masked_ransac": (0.13, 0.2),
}


def make_results_store(  # type: ignore[no-untyped-def]
    results_dir,
    *,
    methods=REPORT_METHODS,
    spaces=("depth", "disparity"),
    n_frames: int = 6,
    gts=("exact", "lidar_raw"),
    outlier_models=("uniform",),
    outlier_rates=(0.1, 0.3, 0.6),
    classes=("road", "vehicle", "glass"),
    bands=((0, 10), (10, 30), (30, 80)),
    curve_bins: int = 0,
    students=("baseline", "masked_ransac"),
    artifact_frames: int = 3,
    failed_frames=(),
    failed_student: bool = False,
    configured_methods=None,
    kitti_frames: int = 0,
    baseline_space: str = "-",
    size=(24, 64),
    seed: int = 0,
):
    """Write ``results_dir/results.sqlite`` (+ artifact files) the way ``rsd bench run`` would.

    Per-frame metric values follow a known pattern: AbsRel of method m at outlier rate r is
    ``a0[m]·(1 + g[m]·r)`` times a seeded per-frame factor in [0.8, 1.2] (``_REPORT_ABS_REL``);
    δ1 = 1 − 1.5·AbsRel, δ2 = 1 − 0.4·AbsRel, δ3 = 1 − 0.1·AbsRel, RMSE = 25·AbsRel,
    RMSE log = 1.2·AbsRel, SqRel = 3·AbsRel². Against LiDAR, mse and ransac swap values (so exact
    depth and LiDAR disagree on their ranking). Class 'glass' is NULL (undefined) on frame 0.
    Frames in ``failed_frames`` (indices) get a failed pseudo_labels task, failed calibrations
    and no non-baseline metric rows. ``configured_methods`` (default: ``methods``) is what the
    run's config names. With ``curve_bins`` n, the exact-depth pseudo-label rows include the
    distance curve: abs_rel in regions ``bin:0-2`` ... ``bin:<2n-2>-<2n>`` equal to
    AbsRel·(0.6 + 0.03·k) in bin k, NULL in bin 0 on every frame and in the last two bins on
    frame 0. Returns the results directory as a Path.
    """
    import json
    import sqlite3
    from pathlib import Path

    from PIL import Image

    root = Path(results_dir)
    root.mkdir(parents=True, exist_ok=True)
    from rsd.results.names import SCHEMA_VERSION, STORE_NAME, frame_id, student_id
    from rsd.results.writer import SCHEMA_PATH

    conn = sqlite3.connect(root / STORE_NAME)
    conn.executescript(SCHEMA_PATH.read_text(encoding="utf-8"))
    rng = np.random.default_rng(seed)
    h, w = size
    run_id = "20261213T000000Z-test00"
    config = {
        "name": "test-suite",
        "recipes": [{"name": "urban", "seed": 7, "frames": n_frames}],
        "calibration": {"methods": list(configured_methods or methods), "spaces": list(spaces)},
        "outliers": {"models": list(outlier_models), "rates": list(outlier_rates)},
    }
    env = {
        "commit": "abc1234",
        "rsd": "0.1.0",
        "numpy": np.__version__,
        "mitsuba variant": "scalar_rgb",
        "torch device": "cpu",
        "host": "testhost",
        "workers": 2,
    }
    conn.execute("INSERT INTO meta (key, value) VALUES ('schema_version', ?)", (SCHEMA_VERSION,))
    conn.execute(
        "INSERT INTO runs (run_id, suite, suite_hash, command, config_json, env_json, started_at, "
        "finished_at, status) VALUES (?,?,?,?,?,?,?,?,?)",
        (
            run_id,
            "test-suite",
            "deadbeef",
            "rsd bench run test-suite",
            json.dumps(config),
            json.dumps(env),
            "2026-12-13T00:00:00Z",
            "2026-12-13T00:01:00Z",
            "done",
        ),
    )
    for stage, n, wall in (
        ("render", n_frames, 12.5),
        ("pseudo_labels", n_frames * len(methods), 3.25),
        ("evaluation", n_frames, 1.5),
    ):
        conn.execute(
            "INSERT INTO stage_timings (run_id, stage, n_tasks, wall_s) VALUES (?,?,?,?)",
            (run_id, stage, n, wall),
        )
    settings = [("none", 0.0)] + [(m, float(r)) for m in outlier_models for r in outlier_rates]
    frames = [(frame_id("urban", 7, i), "synthetic", i) for i in range(n_frames)]
    frames += [(f"kitti/2011_09_26_drive_0002/{i:010d}", "kitti", i) for i in range(kitti_frames)]
    metrics_rows = []
    failed_ids = {frames[i][0] for i in failed_frames}

    def values(abs_rel):  # type: ignore[no-untyped-def]
        return {
            "abs_rel": abs_rel,
            "d1": 1 - 1.5 * abs_rel,
            "d2": 1 - 0.4 * abs_rel,
            "d3": 1 - 0.1 * abs_rel,
            "rmse": 25 * abs_rel,
            "rmse_log": 1.2 * abs_rel,
            "sq_rel": 3 * abs_rel**2,
            "n_valid": float(h * w // 2),
        }

    for fid, dataset, i in frames:
        conn.execute(
            "INSERT INTO frames (frame_id, dataset, recipe, seed, frame_index, split, width, "
            "height, path) VALUES (?,?,?,?,?,?,?,?,?)",
            (
                fid,
                dataset,
                "urban" if dataset == "synthetic" else None,
                7,
                i,
                "test" if i % 2 else "train",
                w,
                h,
                "drives/urban_s7",
            ),
        )
        conn.execute(
            _TASK_INSERT,
            (f"render-{fid}", "render", f"{fid} render", "done", None, 0.5, "w0", run_id, "t"),
        )
        factor = float(rng.uniform(0.8, 1.2))
        for model, rate in settings if dataset == "synthetic" else [("none", 0.0)]:
            for method in methods:
                a0, growth = _REPORT_ABS_REL.get(method, (0.16, 0.5))
                space_list = [baseline_space] if method == "baseline" else list(spaces)
                for space in space_list:
                    failed = fid in failed_ids and method != "baseline"
                    if method != "baseline":
                        err = growth * rate * (0.5 if space == "disparity" else 1.0)
                        conn.execute(
                            "INSERT INTO calibrations (frame_id, method, space, fit_region, outlier_model, "
                            "outlier_rate, status, scale, shift, true_scale, true_shift, "
                            "inlier_fraction, n_support, n_invalidated, calib_ms, error) "
                            "VALUES (?,?,?,'uncapped',?,?,?,?,?,?,?,?,?,?,?,?)",
                            (
                                fid,
                                method,
                                space,
                                model,
                                rate,
                                "failed" if failed else "ok",
                                None if failed else 2.0 * (1 + err * factor),
                                None if failed else 0.5 + err,
                                2.0,
                                0.5,
                                None if failed else 1 - rate,
                                100,
                                0,
                                1.5,
                                "RsdError: no valid pixels" if failed else None,
                            ),
                        )
                    if failed:
                        continue
                    ar = a0 * (1 + growth * rate * (0.5 if space == "disparity" else 1.0)) * factor
                    for gt in gts:
                        lidar_method = {"mse": "ransac", "ransac": "mse"}.get(method, method)
                        if gt != "exact" and lidar_method in _REPORT_ABS_REL:
                            b0, bg = _REPORT_ABS_REL[lidar_method]
                            ar_gt = (
                                1.1
                                * b0
                                * (1 + bg * rate * (0.5 if space == "disparity" else 1.0))
                                * factor
                            )
                        else:
                            ar_gt = ar
                        regions = [("all", 1.0)] + [
                            (f"class:{c}", 1.0 + 0.3 * k) for k, c in enumerate(classes)
                        ]
                        regions += [
                            (f"band:{lo}-{hi}", 0.8 + 0.2 * k) for k, (lo, hi) in enumerate(bands)
                        ]
                        if gt == "exact":
                            for k in range(curve_bins):
                                undefined = k == 0 or (i == 0 and k >= curve_bins - 2)
                                metrics_rows.append(
                                    (fid, "pseudo_label", method, space,
                                     "-" if method == "baseline" else "uncapped", model, rate, gt,
                                     f"bin:{2 * k}-{2 * k + 2}", "abs_rel",
                                     None if undefined else ar_gt * (0.6 + 0.03 * k))
                                )  # fmt: skip
                        for region, mult in regions:
                            for metric, v in values(ar_gt * mult).items():
                                undefined = region == "class:glass" and i == 0
                                metrics_rows.append(
                                    (
                                        fid,
                                        "pseudo_label",
                                        method,
                                        space,
                                        "-" if method == "baseline" else "uncapped",
                                        model,
                                        rate,
                                        gt,
                                        region,
                                        metric,
                                        None if undefined else v,
                                    )
                                )
        if fid in failed_ids:
            conn.execute(
                _TASK_INSERT,
                (
                    f"pl-{fid}",
                    "pseudo_labels",
                    f"{fid} masked_ransac depth none 0",
                    "failed",
                    "Traceback (most recent call last):\nRsdError: no valid pixels",
                    0.1,
                    "w1",
                    run_id,
                    "t",
                ),
            )
        if dataset == "synthetic" and i % 2:  # students are evaluated on test frames
            for source in students:
                if failed_student and source == students[-1]:
                    continue
                a0 = 0.151 if source == "baseline" else 0.115
                for gt in gts:
                    for metric, v in values(a0 * factor * (1.05 if gt != "exact" else 1.0)).items():
                        metrics_rows.append(
                            (
                                fid,
                                "student",
                                source,
                                "depth",
                                "-",
                                "none",
                                0.0,
                                gt,
                                "all",
                                metric,
                                v,
                            )
                        )
    conn.executemany(
        "INSERT INTO metrics (frame_id, subject, method, space, fit_region, outlier_model, outlier_rate, gt, "
        "region, metric, value) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
        metrics_rows,
    )
    for k, source in enumerate(students):
        bad = failed_student and k == len(students) - 1
        conn.execute(
            "INSERT INTO students (student_id, dataset, label_source, space, preset, status, train_s, n_train, "
            "n_params, run_dir, error) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
            (
                student_id(source, "depth", "tiny"),
                "synthetic",
                source,
                "depth",
                "tiny",
                "failed" if bad else "done",
                None if bad else 42.0,
                n_frames // 2,
                12345,
                f"students/{source}",
                "RuntimeError: loss is NaN" if bad else None,
            ),
        )
    art = root / "artifacts"
    for fid, _dataset, i in frames[: min(artifact_frames, n_frames)]:
        folder = art / f"f{i:06d}"
        folder.mkdir(parents=True, exist_ok=True)
        yy, xx = np.mgrid[0:h, 0:w]
        depth = (5.0 + 60.0 * (1 - yy / h) + 2 * np.sin(xx / 5.0)).astype(np.float32)
        depth[: h // 5] = 0.0
        files = {"rgb": ("rgb.png", None)}
        Image.fromarray(
            (np.stack([xx * 4 % 256, yy * 10 % 256, (xx + yy) % 256], -1)).astype(np.uint8)
        ).save(folder / "rgb.png")
        maps = {
            "depth": depth,
            "lidar_raw": np.where(rng.random((h, w)) < 0.1, depth, 0).astype(np.float32),
            "teacher_metric": (depth * 1.1).astype(np.float32),
            "teacher_relative": np.where(depth > 0, 1 / np.maximum(depth, 1e-3), 0).astype(
                np.float32
            ),
        }
        for method in methods:
            for space in [baseline_space] if method == "baseline" else list(spaces):
                maps[f"pseudo_label:{method}:{space}"] = (
                    depth * (1 + 0.1 * rng.random((h, w)))
                ).astype(np.float32)
        for kind, arr in maps.items():
            name = kind.replace(":", "_") + ".npy"
            np.save(folder / name, arr)
            files[kind] = (name, None)
        for kind, (name, _) in files.items():
            conn.execute(
                "INSERT INTO artifacts (frame_id, kind, outlier_model, outlier_rate, path) VALUES (?,?,?,?,?)",
                (fid, kind, "none", 0.0, f"artifacts/f{i:06d}/{name}"),
            )
    conn.commit()
    conn.close()
    return root


# --- batched calibration (rsd.calib.torch): frames whose outliers are far from the line --------


def make_separated_outlier_frame(
    *,
    height: int = 64,
    width: int = 200,
    space: str = "depth",
    scale: float | None = None,
    shift: float | None = None,
    outlier_fraction: float = 0.02,
    noise: float = 0.01,
    invalid_fraction: float = 0.0,
    seed: int = 0,
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_]]:
    """A frame ``target = scale·relative + shift`` (+ Gaussian ``noise``) with outliers far off the line.

    The true depth is uniform in [2, 60] m per pixel; ``relative`` is exactly affine in depth
    (``space="depth"``; default scale 20, shift 2) or inverse depth (``"disparity"``; 0.05 and
    0.002, as :func:`make_calibration_frame`). ``outlier_fraction`` of the pixels (known
    indices) get a metric depth of 3–4× the truth (at least 4 m off in depth, 0.011 1/m in
    disparity: 40× and 11× the default thresholds), and ``invalid_fraction`` get metric 0.
    ``noise`` is the std of the target's noise: metres in depth space, 1e-3 1/m in disparity.

    Returns
    -------
    metric : ndarray (H, W), float32, metres, 0 = invalid
    relative : ndarray (H, W), float32
    is_outlier : ndarray (H, W), bool
    """
    rng = np.random.default_rng(seed)
    if scale is None:
        scale = 20.0 if space == "depth" else 0.05
    if shift is None:
        shift = 2.0 if space == "depth" else 0.002
    depth = rng.uniform(2.0, 60.0, (height, width))
    if space == "depth":
        relative = (depth - shift) / scale
        metric = depth + noise * rng.standard_normal(depth.shape)
    else:
        relative = (1.0 / depth - shift) / scale
        metric = 1.0 / (1.0 / depth + 1e-3 * noise * rng.standard_normal(depth.shape))
    flat = rng.permutation(depth.size)
    n_out = round(outlier_fraction * depth.size)
    is_outlier = np.zeros(depth.size, dtype=bool)
    is_outlier[flat[:n_out]] = True
    is_outlier = is_outlier.reshape(depth.shape)
    metric[is_outlier] = depth[is_outlier] * rng.uniform(3.0, 4.0, n_out)
    n_bad = round(invalid_fraction * depth.size)
    metric.reshape(-1)[rng.permutation(depth.size)[:n_bad]] = 0.0  # outliers and inliers alike
    return metric.astype(np.float32), relative.astype(np.float32), is_outlier


# --- rendered drive folders without the renderer (rsd.datasets.kitti_export, rsd kitti CLI) -----


def make_drive_folder(
    path,
    *,
    width: int = 96,
    height: int = 32,
    frames: int = 2,
    seed: int = 0,
    annotated: bool = False,
):  # type: ignore[no-untyped-def]
    """A drive folder in the documented layout (docs/dataset-layout.md), written without Mitsuba.

    Frames: a flat road below the horizon (:func:`road_depth`, sky = 0), an RGB image coding the
    pixel position and depth, semantics road/sky. ``annotated`` adds ``lidar/annotated/NNNNNN.npy``
    (:func:`sparse_lidar` of the depth, 30 % of the pixels). Returns the :class:`rsd.camera.Camera`.
    """
    from pathlib import Path

    from rsd.camera import Camera, cam_from_lidar_kitti
    from rsd.datasets.rendered import FORMAT, frame_name, write_frame
    from rsd.io import write_json_atomic

    root = Path(path)
    camera = Camera.kitti(width, height)
    rng = np.random.default_rng(seed)
    for i in range(frames):
        depth = road_depth((height, width), seed=seed + i)
        yy, xx = np.mgrid[0:height, 0:width]
        rgb = np.stack(
            [
                xx * 255 // max(1, width - 1),
                yy * 255 // max(1, height - 1),
                np.clip(depth * 3, 0, 255),
            ],
            axis=-1,
        ).astype(np.uint8)
        rgb[..., 2] ^= rng.integers(0, 8, (height, width), dtype=np.uint8)
        write_frame(root, i, rgb, depth, np.where(depth > 0, 1, 0).astype(np.uint8))
        if annotated:
            (root / "lidar" / "annotated").mkdir(parents=True, exist_ok=True)
            np.save(
                root / "lidar" / "annotated" / f"{frame_name(i)}.npy",
                sparse_lidar(depth, density=0.3, seed=i),
            )
    write_json_atomic(
        root / "dataset.json",
        {"format": FORMAT, "frames": frames, "size": [width, height], "seed": seed},
    )
    write_json_atomic(
        root / "calib.json",
        {
            "camera": camera.to_dict(),
            "cam_from_lidar": cam_from_lidar_kitti().tolist(),
            "frames": [
                {
                    "index": i,
                    "name": frame_name(i),
                    "time": 0.1 * i,
                    "world_from_cam": np.eye(4).tolist(),
                }
                for i in range(frames)
            ],
        },
    )
    return camera


def write_street_drive(folder, *, n: int = 2, seed: int = 0, width: int = 207, height: int = 63):  # type: ignore[no-untyped-def]
    """A drive folder in the rendered layout (docs/dataset-layout.md) holding ``n`` frames of
    :func:`street_frames` (grey RGB, exact depth, semantics); readable by RenderedDrive except for
    ``scene``/``ray_caster`` (it has no recipe). Returns the folder."""
    from pathlib import Path

    from rsd.camera import cam_from_lidar_kitti
    from rsd.datasets.rendered import FORMAT, write_frame
    from rsd.io import write_json_atomic

    root = Path(folder)
    camera, _, poses, depths, labels = street_frames(n, seed=seed, width=width, height=height)
    for i in range(n):
        write_frame(root, i, np.full((height, width, 3), 128, np.uint8), depths[i], labels[i])
    write_json_atomic(
        root / "dataset.json", {"format": FORMAT, "frames": n, "seed": seed, "recipe": None}
    )
    write_json_atomic(
        root / "calib.json",
        {
            "camera": camera.to_dict(),
            "cam_from_lidar": cam_from_lidar_kitti().tolist(),
            "frames": [
                {
                    "index": i,
                    "name": f"{i:06d}",
                    "time": 0.1 * i,
                    "world_from_cam": poses[i].tolist(),
                }
                for i in range(n)
            ],
        },
    )
    return root


def tiny_depth_anything(folder, *, depth_type: str = "relative"):  # type: ignore[no-untyped-def]
    """A randomly initialised Depth Anything with a 2-layer, 32-wide Dinov2 backbone."""
    import torch
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config

    torch.manual_seed(0)
    backbone = Dinov2Config(
        hidden_size=32,
        num_hidden_layers=2,
        num_attention_heads=2,
        intermediate_size=64,
        image_size=56,
        patch_size=14,
        out_features=["stage1", "stage2"],
        reshape_hidden_states=False,
    )
    config = DepthAnythingConfig(
        backbone_config=backbone,
        reassemble_hidden_size=32,
        neck_hidden_sizes=[16, 32],
        reassemble_factors=[2, 1],
        fusion_hidden_size=16,
        head_hidden_size=8,
        depth_estimation_type=depth_type,
        max_depth=80,
    )
    DepthAnythingForDepthEstimation(config).eval().save_pretrained(folder)
    (folder / "preprocessor_config.json").write_text(
        '{"size": {"height": 56, "width": 56}, "ensure_multiple_of": 14,'
        ' "image_mean": [0.485, 0.456, 0.406], "image_std": [0.229, 0.224, 0.225]}'
    )
    return folder
