"""CPU seconds of the LiDAR emulation over a suite's rendered drives, in this process, and a digest
of every map (a script, not a test).

Every drive of a stage cache's ``render`` folder (a cold ``rsd bench run SUITE --out DIR`` leaves
one in ``DIR/cache``) is scanned frame by frame as the sensors stage does: the raw scan and the
annotated map (±``--window`` sweeps along the trajectory), with one sweep memo per drive. It
prints the path of the rsd it ran, a digest of every map (depth, parallax, through-glass, the
annotated map's facts), the total CPU seconds and those of the annotated maps. To compare two
versions, alternate runs with ``PYTHONPATH`` at a worktree of each (the script's own folder, not
the current one, comes first on ``sys.path``): equal digests say the maps are the same::

    PYTHONPATH=/tmp/old .venv/bin/python bench/sensors_cpu.py runs/quick/cache
    .venv/bin/python bench/sensors_cpu.py runs/quick/cache
"""

from __future__ import annotations

import argparse
import hashlib
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("cache", type=Path, help="the stage cache of a suite's run")
    parser.add_argument("--window", type=int, default=5, help="annotated sweeps each side (5)")
    args = parser.parse_args()

    import rsd
    from rsd.bench._stage_io import rendered_drive, sweep_memo
    from rsd.sensors import LidarParams, drive_sweeps, scan_annotated, scan_frame

    renders = sorted(p for p in (args.cache / "render").iterdir() if not p.name.startswith("."))
    digest = hashlib.sha1()
    start, annotated = time.process_time(), 0.0
    for folder in renders:
        drive, memo = rendered_drive(folder), sweep_memo(folder)
        n = int(drive.metadata["frames"])
        poses = [drive.world_from_cam(j) for j in range(n)]
        caster_at, built = drive_sweeps(drive, n)
        for i in range(n):
            exact = drive.read_depth(i)
            raw = scan_frame(drive.ray_caster(i), drive.camera, poses[i], drive.cam_from_lidar,
                             seed=0, frame=i, params=LidarParams(), exact_depth=exact, memo=memo)  # fmt: skip
            t0 = time.process_time()
            ann = scan_annotated(caster_at, drive.camera, poses, drive.cam_from_lidar, i, seed=0,
                                 window=args.window, params=LidarParams(), exact_depth=exact,
                                 built=built, memo=memo)  # fmt: skip
            annotated += time.process_time() - t0
            for scan in (raw, ann):
                for array in (scan.depth, scan.parallax, scan.through_glass):
                    digest.update(array.tobytes())
            digest.update(repr(sorted(ann.extra.items())).encode())
    cpu = time.process_time() - start
    print(f"{Path(rsd.__file__).parent.parent}: {len(renders)} drives, maps {digest.hexdigest()[:16]}, "
          f"{cpu:.2f} CPU-s ({annotated:.2f} in the annotated maps)")  # fmt: skip


if __name__ == "__main__":
    main()
