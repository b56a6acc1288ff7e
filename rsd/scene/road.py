"""The road itself: asphalt, curbs, sidewalks, guard rails, lane markings and the terrain beside it."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import trimesh

from rsd.classes import SemanticClass as C
from rsd.scene import shapes
from rsd.scene.streams import CHUNK_LENGTH, _smooth_noise

if TYPE_CHECKING:
    from rsd.scene.builder import _Builder

__all__ = ["markings", "road", "terrain"]


def road(bld: _Builder) -> None:
    """Add the carriageway, median, curbs, sidewalks, guard rails and (via :func:`markings`) the paint."""
    lay, x0, x1 = bld.layout, bld.x_min - 5, bld.x_max + 5
    strips = [(lay.edge(-1), lay.y_right + lay.forward * lay.lane_width)]
    left_start = lay.y_right + lay.forward * lay.lane_width + lay.median
    if lay.median > 0:
        strips.append((left_start, lay.edge(1)))
        bld.add(
            "median",
            shapes.box((x0, strips[0][1], -0.2), (x1, left_start, 0.12)),
            C.TERRAIN,
            "grass",
        )
    else:
        strips[0] = (strips[0][0], lay.edge(1))
    for k, (ya, yb) in enumerate(strips):
        bld.add(f"asphalt{k}", shapes.box((x0, ya, -0.3), (x1, yb, 0.0)), C.ROAD, "asphalt")
    markings(bld, x0, x1, left_start)
    for side in (-1, 1):
        edge = lay.edge(side)
        z_top = lay.curb if lay.curb > 0 else 0.0
        if lay.curb > 0:
            a, b = sorted((edge, edge + side * 0.15))
            bld.add(f"curb{side}", shapes.box((x0, a, -0.3), (x1, b, lay.curb)), C.SIDEWALK, "curb")
        if lay.sidewalk > 0:
            inner = edge + side * (0.15 if lay.curb > 0 else 0.0)
            a, b = sorted((inner, inner + side * lay.sidewalk))
            bld.add(
                f"sidewalk{side}",
                shapes.box((x0, a, -0.3), (x1, b, max(z_top, 0.02))),
                C.SIDEWALK,
                "concrete",
            )
        if bld.guard_rail:
            y = edge + side * 0.4
            for c in bld.chunks:
                cx0, cx1 = c * CHUNK_LENGTH, (c + 1) * CHUNK_LENGTH
                for part, mesh in shapes.guard_rail(x0=cx0, x1=cx1, y=y):
                    bld.add(f"rail{side}_{c}_{part}", mesh, C.FENCE, "metal")
    if bld.guard_rail and lay.median > 2.0:
        y = (strips[0][1] + left_start) / 2
        for c in bld.chunks:
            for part, mesh in shapes.guard_rail(
                x0=c * CHUNK_LENGTH, x1=(c + 1) * CHUNK_LENGTH, y=y
            ):
                bld.add(f"rail_median_{c}_{part}", mesh, C.FENCE, "metal")


def markings(bld: _Builder, x0: float, x1: float, left_start: float) -> None:
    """Add the edge, lane and centre lines between ``x0`` and ``x1`` (metres along the road)."""
    lay = bld.layout
    w, z = lay.marking, 0.003

    def line(name: str, y: float, dashed: bool) -> None:
        if not dashed:
            bld.add(
                name,
                shapes.box((x0, y - w / 2, -0.01), (x1, y + w / 2, z)),
                C.LANE_MARKING,
                "marking",
            )
            return
        period = lay.dash + lay.gap
        start = x0 + ((bld.dash_phase - x0) % period) - period
        for k, xs in enumerate(np.arange(start, x1, period)):
            a, b = max(xs, x0), min(xs + lay.dash, x1)
            if b > a:
                bld.add(
                    f"{name}_{k}",
                    shapes.box((a, y - w / 2, -0.01), (b, y + w / 2, z)),
                    C.LANE_MARKING,
                    "marking",
                )

    inset = w / 2 + (0.1 if lay.shoulder < 0.3 else 0.0)
    line("edge_right", lay.y_right - (w / 2 if lay.shoulder >= 0.3 else -inset), dashed=False)
    line("edge_left", lay.y_left + (w / 2 if lay.shoulder >= 0.3 else -inset), dashed=False)
    for k in range(1, lay.forward):
        line(f"lane_fwd{k}", lay.y_right + k * lay.lane_width, dashed=True)
    back = lay.lanes - lay.forward
    for k in range(1, back):
        line(f"lane_back{k}", left_start + k * lay.lane_width, dashed=True)
    if back > 0:
        centre = lay.y_right + lay.forward * lay.lane_width
        if lay.median > 0:
            line("median_right", centre - w, dashed=False)
            line("median_left", left_start + w, dashed=False)
        else:
            line("centre_a", centre - 0.1, dashed=False)
            line("centre_b", centre + 0.1, dashed=False)


def terrain(bld: _Builder) -> None:
    """Add the terrain beside the road on both sides: a grid of fine and hill noise, metres."""
    lay = bld.layout
    xs = np.arange(bld.x_min - 8, bld.x_max + 8 + 1e-9, 4.0)
    dists = np.array(
        [
            0,
            0.5,
            1,
            2,
            3,
            5,
            7,
            10,
            14,
            19,
            25,
            32,
            40,
            50,
            62,
            76,
            92,
            110,
            135,
            165,
            200,
            240,
            290,
            350,
            400,
        ]
    )
    dists = np.unique(np.append(dists[dists < bld.terrain_width], bld.terrain_width))
    for side in (-1, 1):
        y0 = lay.outer(side)
        gx, gd = np.meshgrid(xs, dists, indexing="ij")
        gy = y0 + side * gd
        fine = _smooth_noise(gx, gy, 3.0, bld.seed * 7 + side + 11) - 0.5
        coarse = _smooth_noise(gx, gy, 60.0, bld.seed * 7 + side + 29)
        ramp = np.clip(gd / 2.0, 0, 1)
        hill = np.clip((gd - 25.0) / max(bld.terrain_width - 25.0, 1.0), 0, 1)
        gz = 2 * bld.roughness * fine * ramp + bld.hills * (hill * hill * (3 - 2 * hill)) * coarse
        gz = gz - 0.005 * (1 - ramp)  # meet the sidewalk/road edge just below its top
        verts = np.stack([gx, gy, gz], axis=-1).reshape(-1, 3)
        nx, nd = gx.shape
        idx = np.arange(nx * nd).reshape(nx, nd)
        a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
        faces = np.concatenate(
            [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
        )
        bld.add(f"terrain{side}", trimesh.Trimesh(verts, faces, process=False), C.TERRAIN, "grass")
