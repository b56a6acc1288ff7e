"""Roadside content, drawn per 50 m chunk and side: building lots (with fences, hedges, driveways), trees, street lights and signs."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from rsd.classes import SemanticClass as C
from rsd.scene import shapes
from rsd.scene.palette import FACADES
from rsd.scene.streams import (
    _STREAM_LOTS,
    _STREAM_SIGNS,
    _STREAM_TREES,
    CHUNK_LENGTH,
    _draw,
    _draw_int,
    _rng,
)

if TYPE_CHECKING:
    from rsd.scene.builder import _Builder

__all__ = ["lots", "poles", "trees"]


def lots(bld: _Builder, chunk: int, side: int) -> None:
    """Add the building lots of one chunk and side, each with maybe a fence, hedge or driveway."""
    rec, lay = bld.recipe.buildings, bld.layout
    rng = _rng(bld.seed, _STREAM_LOTS, chunk + 10_000, side + 1)
    x, end = chunk * CHUNK_LENGTH, (chunk + 1) * CHUNK_LENGTH
    outer = lay.outer(side)
    k = 0
    while x < end - 4.0:
        width = min(_draw(rng, rec.width), end - x)
        if width < 4.0:
            break
        setback = _draw(rng, rec.setback)
        name = f"lot{chunk}_{side}_{k}"
        if rng.random() < _draw(rng, rec.probability):
            floors = _draw_int(rng, rec.floors)
            facade = f"facade{int(rng.integers(0, len(FACADES)))}"
            parts = shapes.building(
                rng,
                x0=x,
                x1=x + width,
                y_front=outer + side * setback,
                depth=_draw(rng, rec.depth),
                side=side,
                floors=floors,
                floor_height=_draw(rng, rec.floor_height),
                window_width=_draw(rng, rec.window_width),
                window_spacing=_draw(rng, rec.window_spacing),
                pitched=bool(rng.random() < _draw(rng, rec.roof)),
            )
            for j, (part, mesh) in enumerate(parts):
                cls, mat = {
                    "wall": (C.BUILDING, facade),
                    "glass": (C.GLASS, "glass"),
                    "roof": (C.BUILDING, "roof"),
                    "door": (C.BUILDING, "door"),
                }[part]
                bld.add(f"{name}_{part}{j}", mesh, cls, mat)
            if setback > 4.0 and rng.random() < 0.7:
                xd = x + rng.uniform(0.5, max(0.6, width - 3.5))
                a, b = sorted((outer, outer + side * setback))
                bld.add(
                    f"{name}_driveway",
                    shapes.box((xd, a, -0.2), (xd + 3.0, b, 0.04)),
                    C.SIDEWALK,
                    "concrete",
                )
        fy = outer + side * rng.uniform(0.3, 0.6)
        if rng.random() < _draw(rng, bld.recipe.fences.fence_probability):
            height = _draw(rng, bld.recipe.fences.fence_height)
            for j, (_, mesh) in enumerate(
                shapes.fence(
                    x0=x + 0.2,
                    x1=x + width - 0.2,
                    y=fy,
                    height=height,
                    pickets=bool(rng.random() < 0.6),
                )
            ):
                bld.add(f"{name}_fence{j}", mesh, C.FENCE, "fence")
        elif rng.random() < _draw(rng, bld.recipe.vegetation.hedge_probability):
            a, b = sorted((fy - side * 0.1, fy + side * 0.8))
            bld.add(
                f"{name}_hedge",
                shapes.box((x + 0.3, a, -0.1), (x + width - 0.3, b, rng.uniform(0.8, 1.6))),
                C.VEGETATION,
                f"foliage{int(rng.integers(0, 3))}",
            )
        x += width + _draw(rng, rec.gap)
        k += 1


def trees(bld: _Builder, chunk: int, side: int) -> None:
    """Add the trees of one chunk and side (Poisson count per 100 m)."""
    veg, lay = bld.recipe.vegetation, bld.layout
    rng = _rng(bld.seed, _STREAM_TREES, chunk + 10_000, side + 1)
    count = int(rng.poisson(_draw(rng, veg.trees_per_100m) * CHUNK_LENGTH / 100.0))
    base = lay.edge(side) + side * (0.15 if lay.curb > 0 else 0.0)
    for k in range(count):
        x = chunk * CHUNK_LENGTH + rng.uniform(1.0, CHUNK_LENGTH - 1.0)
        y = base + side * _draw(rng, veg.offset)
        foliage = f"foliage{int(rng.integers(0, 3))}"
        for j, (part, mesh) in enumerate(
            shapes.tree(
                rng,
                x=x,
                y=y,
                trunk_height=_draw(rng, veg.trunk_height),
                radius=_draw(rng, veg.canopy_radius),
            )
        ):
            bld.add(
                f"tree{chunk}_{side}_{k}_{j}",
                mesh,
                C.VEGETATION,
                "bark" if part == "trunk" else foliage,
            )


def poles(bld: _Builder, chunk: int) -> None:
    """Add the street lights (both sides, at the drive's spacing) and signs of one chunk."""
    lay = bld.layout
    x0, x1 = chunk * CHUNK_LENGTH, (chunk + 1) * CHUNK_LENGTH
    for si, side in enumerate((-1, 1)):
        y = lay.edge(side) + side * (0.5 if lay.curb > 0 or lay.sidewalk > 0 else 1.2)
        first = math.ceil((x0 - bld.light_phase[si]) / bld.light_spacing)
        for k in range(first, first + int(CHUNK_LENGTH // bld.light_spacing) + 2):
            x = bld.light_phase[si] + k * bld.light_spacing
            if x0 <= x < x1:
                for j, (part, mesh) in enumerate(
                    shapes.street_light(x=x, y=y, height=bld.light_height, toward=-side)
                ):
                    bld.add(
                        f"light{side}_{k}_{j}",
                        mesh,
                        C.POLE,
                        "metal" if part == "pole" else "curb",
                    )
    rng = _rng(bld.seed, _STREAM_SIGNS, chunk + 10_000)
    for k in range(
        int(rng.poisson(_draw(rng, bld.recipe.poles.signs_per_100m) * CHUNK_LENGTH / 100.0))
    ):
        side = -1 if rng.random() < 0.7 else 1
        x = x0 + rng.uniform(1.0, CHUNK_LENGTH - 1.0)
        y = lay.edge(side) + side * rng.uniform(0.4, 1.0)
        color = "sign_red" if rng.random() < 0.5 else "sign_blue"
        for j, (part, mesh) in enumerate(shapes.sign_post(rng, x=x, y=y)):
            bld.add(f"sign{chunk}_{k}_{j}", mesh, C.POLE, "metal" if part == "pole" else color)
