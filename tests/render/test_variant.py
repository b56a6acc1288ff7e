"""Variant selection and the scalar fallback (run in a subprocess: one variant per process)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.camera import Camera
from rsd.render import Renderer, describe_variant, select_variant
from rsd.render import variant as variant_module
from rsd.scene import build_scene, load_recipe

_SCALAR_SCRIPT = """
import json, sys, numpy as np
from rsd.camera import Camera
from rsd.render import Renderer, select_variant
from rsd.scene import build_scene, load_recipe
renderer = Renderer(build_scene(load_recipe("urban"), 7, frames=3), camera=Camera.kitti(124, 38))
depth, sem = renderer.depth_and_semantics(2)
frame = renderer.render(2, spp=2)
np.save(sys.argv[1] + "/depth.npy", depth); np.save(sys.argv[1] + "/sem.npy", sem)
np.save(sys.argv[1] + "/rgb.npy", frame.rgb)
print(json.dumps({"variant": renderer.variant, "choice": select_variant().variant}))
"""


def test_describe_variant_reports_choice_and_reason() -> None:
    facts = describe_variant()
    assert facts["mitsuba variant"] in variant_module.KNOWN_VARIANTS
    assert facts["variant reason"]
    assert select_variant() is select_variant()  # cached


def test_unknown_override_is_rejected(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RSD_MITSUBA_VARIANT", "bogus_rgb")
    with pytest.raises(
        RsdInputError, match=r"RSD_MITSUBA_VARIANT.*known: cuda_ad_rgb, llvm_ad_rgb, scalar_rgb"
    ):
        variant_module._probe()


def test_override_is_honoured_with_reason(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RSD_MITSUBA_VARIANT", "scalar_rgb")
    choice = variant_module._probe()
    assert choice.variant == "scalar_rgb" and "RSD_MITSUBA_VARIANT" in choice.reason


def test_find_libllvm_prefers_the_newest(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("libLLVM-15.so.1", "libLLVM.so.19.1", "libLLVM-14.so"):
        (tmp_path / name).write_bytes(b"")
    monkeypatch.setattr(variant_module, "_LLVM_DIRS", (str(tmp_path),))
    assert Path(variant_module.find_libllvm() or "").name == "libLLVM.so.19.1"


def test_scalar_fallback_gives_the_same_depth(tmp_path: Path) -> None:
    env = dict(os.environ, RSD_MITSUBA_VARIANT="scalar_rgb")
    env.pop("_RSD_MITSUBA_CHOICE", None)
    proc = subprocess.run(
        [sys.executable, "-c", _SCALAR_SCRIPT, str(tmp_path)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    assert info == {"variant": "scalar_rgb", "choice": "scalar_rgb"}
    scalar_depth = np.load(tmp_path / "depth.npy")
    scalar_sem = np.load(tmp_path / "sem.npy")
    renderer = Renderer(
        build_scene(load_recipe("urban"), 7, frames=3), camera=Camera.kitti(124, 38)
    )
    depth, sem = renderer.depth_and_semantics(2)
    same = scalar_sem == sem
    assert same.mean() > 0.995
    np.testing.assert_allclose(scalar_depth[same], depth[same], rtol=1e-6)
    rgb = np.load(tmp_path / "rgb.npy")
    assert rgb.shape == (38, 124, 3) and rgb.dtype == np.uint8 and rgb.std() > 5
