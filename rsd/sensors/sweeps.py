"""The sweeps of a drive: poses past its ends, and sweeps traced once for several frames.

The annotated mode (:mod:`rsd.sensors.annotated`) gathers the sweeps of frames ``i − window …
i + window`` into frame ``i``. :func:`extend_poses` gives the LiDAR a pose at every frame of that
window, rendered or not; :class:`SweepMemo` keeps the traced sweeps for the drive's next frames,
whose windows share all sweeps but one.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Hashable, Sequence

import numpy as np
from numpy.typing import NDArray

from rsd._memo import LruMemo
from rsd.render.raycast import RayCaster
from rsd.sensors.lidar import LidarParams, frame_rng, trace_sweep
from rsd.sensors.pattern import ScanPattern

__all__ = ["Sweep", "SweepMemo", "extend_poses", "pattern_key"]

Sweep = tuple[
    NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.uint8], NDArray[np.bool_]
]


class SweepMemo(LruMemo[Sweep]):
    """Traced sweeps of *one* drive, kept for the next frames' windows.

    Frame ``i``'s annotated map gathers the sweeps ``i − window … i + window``; frame ``i + 1``'s
    window shares all but one of them. A caller that scans several frames of the same drive in one
    process passes one memo to every :func:`scan_annotated` call, and each sweep is traced once
    instead of up to ``2·window + 1`` times. The results are those of the unmemoised call to the
    bit: a sweep depends only on what the key holds (sweep index, LiDAR pose, scan pattern, sensor
    parameters, seed) and on the scene, which is why a memo must never serve two drives.

    Parameters
    ----------
    maxsize : int
        Sweeps kept (least recently used dropped first); ``2·window + 2`` covers consecutive
        frames. One sweep at the native 1242×375 pattern is about 2 MB.
    """

    def __init__(self, maxsize: int = 24) -> None:
        super().__init__(maxsize)

    def sweep(
        self,
        j: int,
        caster_at: Callable[[int], RayCaster],
        world_from_lidar: NDArray[np.float64],
        pattern: ScanPattern,
        params: LidarParams,
        seed: int,
    ) -> Sweep:
        """Sweep ``j`` of the drive (:func:`rsd.sensors.lidar.trace_sweep` in the scene
        ``caster_at(j)`` with the generator ``frame_rng(seed, j)``) from the LiDAR pose
        ``world_from_lidar``, traced when not held (``caster_at`` is then not called)."""
        key = (int(j), np.asarray(world_from_lidar, dtype=np.float64).tobytes(),
               pattern_key(pattern, params, seed))  # fmt: skip
        return self.get(
            key,
            lambda: trace_sweep(
                caster_at(j), world_from_lidar, pattern, params, frame_rng(seed, j)
            ),
        )

    def get(self, key: Hashable, compute: Callable[[], Sweep]) -> Sweep:
        """The sweep under ``key``, traced by ``compute()`` when it is not held; its arrays are
        read-only (shared between frames: nobody may edit them in place)."""
        return super().get(key, lambda: _read_only(compute()))


def _read_only(sweep: Sweep) -> Sweep:
    for array in sweep:
        array.setflags(write=False)
    return sweep


def pattern_key(pattern: ScanPattern, params: LidarParams, seed: int) -> str:
    """What a sweep depends on besides its index, pose and scene: the scan pattern, the sensor
    parameters and the drive's seed (a digest, for :class:`SweepMemo`'s keys)."""
    digest = hashlib.sha256(repr((params, int(seed), pattern.shape)).encode())
    for array in (pattern.elevation_deg, pattern.azimuth_deg):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def extend_poses(
    world_from_cam: Sequence[NDArray[np.floating]],
) -> Callable[[int], NDArray[np.float64] | None]:
    """The camera pose of any frame of a drive driven at constant motion between frames.

    Parameters
    ----------
    world_from_cam : sequence of ndarray of shape (4, 4)
        Poses of frames ``0 … n − 1``.

    Returns
    -------
    pose_at : callable
        ``pose_at(j)``: the given pose for ``0 ≤ j < n``; before frame 0 the first pose moved back by
        the first step (``p0 · (p0⁻¹ p1)^j``), after frame ``n − 1`` the last pose moved on by the
        last step (``p[n−1] · (p[n−2]⁻¹ p[n−1])^(j−n+1)``): the drive's frame spacing, exact for
        rsd's scenes (constant ego speed). ``None`` when the drive has one frame (no motion known).
    """
    poses = [np.asarray(p, dtype=np.float64) for p in world_from_cam]
    n = len(poses)
    first = np.linalg.inv(poses[0]) @ poses[1] if n > 1 else None
    last = np.linalg.inv(poses[-2]) @ poses[-1] if n > 1 else None

    def pose_at(j: int) -> NDArray[np.float64] | None:
        if 0 <= j < n:
            return poses[j]
        if first is None or last is None:
            return None
        if j < 0:
            return poses[0] @ np.linalg.matrix_power(first, j)
        return poses[-1] @ np.linalg.matrix_power(last, j - n + 1)

    return pose_at
