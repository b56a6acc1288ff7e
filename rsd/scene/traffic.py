"""Vehicles per 50 m chunk: parked on wide shoulders, moving in every lane but the ego lane."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from rsd.classes import SemanticClass as C
from rsd.scene import shapes
from rsd.scene.palette import PAINTS
from rsd.scene.streams import _STREAM_MOVING, _STREAM_PARKED, CHUNK_LENGTH, _draw, _rng

if TYPE_CHECKING:
    from rsd.scene.builder import _Builder

__all__ = ["vehicles"]


def _vehicle(
    bld: _Builder,
    rng: np.random.Generator,
    name: str,
    *,
    x: float,
    y: float,
    heading: float,
    velocity: float,
) -> None:
    """Add one vehicle (car or van) centred at ``(x, y)``; ``velocity`` m/s along x."""
    paint = f"paint{int(rng.integers(0, len(PAINTS)))}"
    van = bool(rng.random() < _draw(rng, bld.recipe.vehicles.van_probability))
    vel = (velocity, 0.0, 0.0)
    group = name if velocity != 0.0 else ""
    for j, (part, mesh) in enumerate(shapes.vehicle(rng, x=x, y=y, heading=heading, van=van)):
        cls = C.GLASS if part == "glass" else C.VEHICLE
        mat = {"body": paint, "glass": "glass", "wheel": "tyre", "light": "light"}[part]
        bld.add(f"{name}_{part}{j}", mesh, cls, mat, group=group, velocity=vel)


def _slots(rng: np.random.Generator, chunk: int, per_100m: float) -> list[float]:
    """Vehicle centres in a chunk, >= 8 m apart and >= 4 m from the chunk's ends."""
    xs: list[float] = []
    if per_100m <= 0:
        return xs
    x = chunk * CHUNK_LENGTH + 4.0
    end = (chunk + 1) * CHUNK_LENGTH - 4.0
    while True:
        x += (
            max(8.0, rng.exponential(100.0 / per_100m)) if xs else rng.exponential(100.0 / per_100m)
        )
        if x > end:
            return xs
        xs.append(x)


def vehicles(bld: _Builder, chunk: int) -> None:
    """Add the parked and moving vehicles of one chunk."""
    lay, rec = bld.layout, bld.recipe.vehicles
    if lay.shoulder >= 2.0:
        for side in (-1, 1):
            rng = _rng(bld.seed, _STREAM_PARKED, chunk + 10_000, side + 1)
            y = (lay.y_right - lay.shoulder / 2) if side < 0 else (lay.y_left + lay.shoulder / 2)
            for k, x in enumerate(_slots(rng, chunk, _draw(rng, rec.parked_per_100m))):
                _vehicle(
                    bld,
                    rng,
                    f"parked{chunk}_{side}_{k}",
                    x=x,
                    y=y + rng.uniform(-0.15, 0.15),
                    heading=1.0 if side < 0 else -1.0,
                    velocity=0.0,
                )
    left_start = lay.y_right + lay.forward * lay.lane_width + lay.median
    for lane in range(lay.lanes):
        if lane == 0:
            continue  # the ego lane stays free
        forward = lane < lay.forward
        y = (
            lay.y_right + (lane + 0.5) * lay.lane_width
            if forward
            else left_start + (lane - lay.forward + 0.5) * lay.lane_width
        )
        rng = _rng(bld.seed, _STREAM_MOVING, chunk + 10_000, lane)
        speed = bld.lane_speed[lane] * (1.0 if forward else -1.0)
        for k, x in enumerate(_slots(rng, chunk, _draw(rng, rec.moving_per_100m))):
            _vehicle(
                bld,
                rng,
                f"moving{chunk}_{lane}_{k}",
                x=x,
                y=y,
                heading=1.0 if forward else -1.0,
                velocity=speed,
            )
