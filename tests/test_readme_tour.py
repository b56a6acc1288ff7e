"""The README's tour is a test: its shell and Python blocks run (at small sizes) and give sane numbers.

The first ```bash block of "## A tour" is run line by line through ``rsd.cli.main`` in a temporary
folder, with only the sizes shrunk (frames, image size, samples, epochs); lines that need what a
test machine does not have (real KITTI, the full quick suite) are skipped by name. The numbers a
new user would look at are checked: the calibration's scale and inlier fraction, the pseudo-label's
AbsRel, the student's run. Then the Python block runs on the tour's own files.
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from rsd.cli import main

README = Path(__file__).resolve().parents[1] / "README.md"

#: Lines of the tour not run here, and why.
SKIP = {
    "rsd bench run quick": "the whole quick suite (minutes); CI's `make quick` check runs it",
    "rsd report runs/quick": "needs the quick suite's results",
    "rsd kitti check": "needs real KITTI",
}
#: Only sizes change: what a newcomer types, at a size a test can afford.
SHRINK = [
    (r"--frames 20\b", "--frames 3"),
    (r"--size 1242x375\b", "--size 208x64"),
    (r"--spp 16\b", "--spp 1"),
    (r"--preset quick --size 416x128", "--preset quick --size 128x64 --epochs 1"),
    (r"--out /tmp/", "--out "),  # absolute outputs land in the test's folder, not in /tmp for good
]


def _tour_blocks() -> tuple[list[str], str]:
    text = README.read_text(encoding="utf-8")
    tour = text[text.index("## A tour") :]
    shell = re.search(r"```bash\n(.*?)```", tour, re.S)
    python = re.search(r"```python\n(.*?)```", tour, re.S)
    assert shell and python, "README: the tour has a bash and a python block"
    joined = shell.group(1).replace("\\\n", " ")
    lines = [re.sub(r"\s+#.*$", "", ln).strip() for ln in joined.splitlines()]
    return [ln for ln in lines if ln.startswith("rsd ")], python.group(1)


def test_the_readme_tour_runs_and_gives_sane_numbers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    commands, python = _tour_blocks()
    assert len(commands) >= 8
    ran = []
    for line in commands:
        if any(line.startswith(prefix) for prefix in SKIP):
            continue
        for pattern, repl in SHRINK:
            line = re.sub(pattern, repl, line)
        argv = shlex.split(line)[1:]
        if argv[0] == "eval":
            argv += ["--out", "eval.json"]
        assert main(argv) == 0, f"README tour line failed: {line}"
        ran.append(argv[0])
    assert {"render", "sensors", "teachers", "calibrate", "eval", "train", "export"} <= set(ran)

    labels = tmp_path / "runs/urban0/labels/masked_ransac"
    sidecars = [json.loads(p.read_text()) for p in sorted(labels.glob("*.json"))]
    assert len(sidecars) == 3
    for side in sidecars:  # the fit is the right way up and explains most of its support
        assert side["space"] == "disparity" and side["scale"] > 0
        assert side["inlier_fraction"] >= 0.5
    scores = json.loads((tmp_path / "eval.json").read_text())
    text = json.dumps(scores)
    abs_rel = [float(v) for v in re.findall(r'"abs_rel": ([0-9.eE+-]+)', text)]
    assert abs_rel and all(0.0 < v < 0.5 for v in abs_rel), abs_rel  # a sane pseudo-label, not 2.5
    assert (tmp_path / "runs/student").is_dir()

    # The Python block, on the tour's own files.
    from rsd.io import read_depth

    name = sorted((tmp_path / "runs/urban0/depth").glob("*.exr"))[0].stem
    metric = read_depth(
        next((tmp_path / "runs/urban0/teachers/metric-emulator/metric").glob(f"{name}.*"))
    )
    relative = read_depth(
        next((tmp_path / "runs/urban0/teachers/relative-emulator/relative").glob(f"{name}.*")),
        negative="keep",
    )
    gt = read_depth(tmp_path / "runs/urban0/depth" / f"{name}.exr")
    scope: dict[str, object] = {"metric": metric, "relative": relative, "gt": gt}
    exec(compile(python, "README.md (tour)", "exec"), scope)
    label, result = scope["label"], scope["scores"]
    assert isinstance(label, np.ndarray) and label.shape == gt.shape
    assert 0.0 < result["abs_rel"] < 0.5  # type: ignore[index]
