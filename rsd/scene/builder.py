"""``build_scene(recipe, seed)``: draw one concrete road scene and drive from a recipe.

Determinism: every random number comes from a ``numpy.random.Generator`` seeded by
``SeedSequence([seed, stream, ...])``. Global parameters (lane count, widths, sky, ego speed) use
stream 0; roadside content is drawn per 50 m chunk of road and per side from its own stream, so
an object at a given place does not depend on how many frames the drive has (a longer drive only
adds chunks). The scene at frame ``i`` is therefore a pure function of (recipe, seed, i).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import NDArray

from rsd._validate import check_range
from rsd.camera import CAMERA_HEIGHT
from rsd.classes import SemanticClass as C
from rsd.scene import shapes
from rsd.scene.materials import Material
from rsd.scene.recipe import Recipe
from rsd.scene.scene import Scene, SceneObject

__all__ = ["CHUNK_LENGTH", "build_scene"]

#: Road length per independently drawn chunk, metres.
CHUNK_LENGTH = 50.0
#: Road built behind the first camera position, metres (the LiDAR sees all round).
BEHIND = 40.0

_STREAM_GLOBAL, _STREAM_LOTS, _STREAM_TREES, _STREAM_PARKED, _STREAM_MOVING, _STREAM_SIGNS = range(
    6
)

_PAINT = [
    (0.55, 0.03, 0.03),
    (0.02, 0.05, 0.25),
    (0.7, 0.7, 0.72),
    (0.05, 0.05, 0.05),
    (0.3, 0.32, 0.35),
    (0.85, 0.85, 0.82),
    (0.12, 0.25, 0.1),
    (0.6, 0.4, 0.1),
]
_FACADE = [
    ("brick", (0.55, 0.3, 0.22)),
    ("brick", (0.45, 0.38, 0.32)),
    ("plaster", (0.8, 0.75, 0.65)),
    ("plaster", (0.65, 0.68, 0.7)),
    ("plaster", (0.85, 0.8, 0.7)),
    ("concrete", (0.6, 0.6, 0.58)),
]


def _draw(rng: np.random.Generator, span: tuple[float, float]) -> float:
    low, high = span
    return float(low) if low == high else float(rng.uniform(low, high))


def _draw_int(rng: np.random.Generator, span: tuple[int, int]) -> int:
    return int(rng.integers(span[0], span[1] + 1))


def _rng(seed: int, *stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, *stream]))


def _hash_noise(ix: NDArray[np.int64], iy: NDArray[np.int64], seed: int) -> NDArray[np.float64]:
    """Integer-lattice hash → [0, 1): a pure function of position (identical on every machine)."""
    h = (ix.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)) ^ (
        iy.astype(np.uint64) * np.uint64(0xC2B2AE3D27D4EB4F)
    )
    h ^= np.uint64(((seed & 0xFFFFFFFF) * 0x165667B19E3779F9) & 0xFFFFFFFFFFFFFFFF)
    h ^= h >> np.uint64(33)
    h *= np.uint64(0xFF51AFD7ED558CCD)
    h ^= h >> np.uint64(33)
    return (h >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def _smooth_noise(
    x: NDArray[np.float64], y: NDArray[np.float64], cell: float, seed: int
) -> NDArray[np.float64]:
    gx, gy = x / cell, y / cell
    ix, iy = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
    fx, fy = gx - ix, gy - iy
    fx, fy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    n00, n10 = _hash_noise(ix, iy, seed), _hash_noise(ix + 1, iy, seed)
    n01, n11 = _hash_noise(ix, iy + 1, seed), _hash_noise(ix + 1, iy + 1, seed)
    return (n00 * (1 - fx) + n10 * fx) * (1 - fy) + (n01 * (1 - fx) + n11 * fx) * fy


@dataclass(frozen=True)
class _Layout:
    """Resolved global parameters of one scene (metres; world y left, ego lane centred on y = 0)."""

    lanes: int
    forward: int
    lane_width: float
    shoulder: float
    curb: float
    sidewalk: float
    marking: float
    dash: float
    gap: float
    median: float
    y_right: float  # right edge of the rightmost forward lane
    y_left: float  # left edge of the leftmost oncoming lane

    def edge(self, side: int) -> float:
        """Outer edge of the paved road (shoulder included); side -1 = right, +1 = left."""
        return self.y_right - self.shoulder if side < 0 else self.y_left + self.shoulder

    def outer(self, side: int) -> float:
        """Outer edge of the sidewalk (or the road where there is none)."""
        width = (0.15 if self.curb > 0 else 0.0) + self.sidewalk
        return self.edge(side) + side * width


class _Builder:
    def __init__(self, recipe: Recipe, seed: int, frames: int) -> None:
        self.recipe, self.seed = recipe, seed
        g = _rng(seed, _STREAM_GLOBAL)
        r = recipe.road
        lanes = _draw_int(g, r.lanes)
        forward = max(1, (lanes + 1) // 2)
        lane_width = _draw(g, r.lane_width)
        median = _draw(g, r.median) if lanes > forward else 0.0
        y_right = -lane_width / 2
        self.layout = _Layout(
            lanes=lanes,
            forward=forward,
            lane_width=lane_width,
            shoulder=_draw(g, r.shoulder),
            curb=_draw(g, r.curb_height),
            sidewalk=_draw(g, r.sidewalk_width),
            marking=_draw(g, r.marking_width),
            dash=_draw(g, r.dash_length),
            gap=_draw(g, r.dash_gap),
            median=median,
            y_right=y_right,
            y_left=y_right + lanes * lane_width + median,
        )
        self.wear = _draw(g, r.wear)
        d = recipe.drive
        self.speed = _draw(g, d.speed)
        self.fps = _draw(g, d.fps)
        ahead = _draw(g, d.ahead)
        sky = recipe.sky
        hour = _draw(g, sky.hour)
        azimuth = math.radians(_draw(g, sky.sun_azimuth))
        elevation = math.radians(max(4.0, 70.0 * math.sin(math.pi * (hour - 6.0) / 12.0)))
        self.sun = (
            math.cos(elevation) * math.cos(azimuth),
            math.cos(elevation) * math.sin(azimuth),
            math.sin(elevation),
        )
        self.turbidity = _draw(g, sky.turbidity)
        self.exposure = _draw(g, sky.exposure)
        self.dash_phase = float(g.uniform(0, self.layout.dash + self.layout.gap))
        self.light_phase = (float(g.uniform(0, 30)), float(g.uniform(0, 30)))
        self.light_spacing = _draw(g, recipe.poles.spacing)
        self.light_height = _draw(g, recipe.poles.height)
        self.guard_rail = bool(g.random() < _draw(g, recipe.fences.guard_rail))
        t = recipe.terrain
        self.terrain_width, self.hills, self.roughness = (
            _draw(g, t.width),
            _draw(g, t.hill_height),
            _draw(g, t.roughness),
        )
        self.lane_speed = [_draw(g, recipe.vehicles.speed) for _ in range(lanes)]
        seeds = g.integers(0, 2**31, size=32)
        self.materials = self._materials(seeds)
        drive = (frames - 1) / self.fps * self.speed if frames > 0 else 0.0
        self.x_min = -BEHIND
        self.x_max = drive + ahead
        self.chunks = range(
            math.floor(self.x_min / CHUNK_LENGTH), math.ceil(self.x_max / CHUNK_LENGTH)
        )
        self.objects: list[SceneObject] = []

    # -- materials ---------------------------------------------------------------------------
    def _materials(self, seeds: NDArray[np.int64]) -> dict[str, Material]:
        w = self.wear
        s = iter(int(v) for v in seeds)
        m = {
            "asphalt": Material(
                "asphalt",
                color=(0.16, 0.16, 0.17),
                pattern="asphalt",
                texture_seed=next(s),
                texture_scale=3.0,
                wear=w,
            ),
            "marking": Material(
                "marking",
                color=(0.8, 0.8, 0.75),
                pattern="concrete",
                texture_seed=next(s),
                texture_scale=2.0,
                wear=0.3,
            ),
            "concrete": Material(
                "concrete",
                color=(0.5, 0.5, 0.48),
                pattern="concrete",
                texture_seed=next(s),
                texture_scale=1.5,
                wear=0.6,
            ),
            "curb": Material(
                "curb",
                color=(0.6, 0.6, 0.58),
                pattern="concrete",
                texture_seed=next(s),
                texture_scale=1.0,
                wear=0.4,
            ),
            "grass": Material(
                "grass",
                color=(0.12, 0.25, 0.06),
                pattern="grass",
                texture_seed=next(s),
                texture_scale=3.0,
                wear=0.6,
            ),
            "bark": Material(
                "bark",
                color=(0.18, 0.12, 0.08),
                pattern="bark",
                texture_seed=next(s),
                texture_scale=1.0,
            ),
            "glass": Material("glass", kind="glass", color=(0.9, 0.92, 0.95)),
            "tyre": Material("tyre", color=(0.03, 0.03, 0.03)),
            "light": Material("light", kind="plastic", color=(0.6, 0.1, 0.05), roughness=0.1),
            "metal": Material("metal", kind="metal", color=(0.55, 0.56, 0.58), roughness=0.35),
            "roof": Material(
                "roof",
                color=(0.3, 0.15, 0.1),
                pattern="concrete",
                texture_seed=next(s),
                texture_scale=0.8,
            ),
            "door": Material(
                "door",
                color=(0.25, 0.16, 0.1),
                pattern="bark",
                texture_seed=next(s),
                texture_scale=2.0,
            ),
            "fence": Material(
                "fence",
                color=(0.55, 0.45, 0.33),
                pattern="bark",
                texture_seed=next(s),
                texture_scale=1.0,
            ),
            "sign_red": Material(
                "sign_red", kind="plastic", color=(0.7, 0.05, 0.05), roughness=0.2
            ),
            "sign_blue": Material(
                "sign_blue", kind="plastic", color=(0.05, 0.15, 0.6), roughness=0.2
            ),
        }
        for k in range(3):
            m[f"foliage{k}"] = Material(
                f"foliage{k}",
                color=(0.1 + 0.05 * k, 0.28 - 0.03 * k, 0.06),
                pattern="foliage",
                texture_seed=next(s),
                texture_scale=1.5,
                wear=0.5,
            )
        for k, (pattern, color) in enumerate(_FACADE):
            m[f"facade{k}"] = Material(
                f"facade{k}",
                color=color,
                pattern=pattern,
                texture_seed=next(s),
                texture_scale=3.0 if pattern != "brick" else 2.0,
                wear=0.7,
            )
        for k, color in enumerate(_PAINT):
            m[f"paint{k}"] = Material(f"paint{k}", kind="plastic", color=color, roughness=0.15)
        return m

    def add(
        self,
        name: str,
        mesh: trimesh.Trimesh,
        class_id: int,
        material: str,
        *,
        group: str = "",
        velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        self.objects.append(
            SceneObject(name, mesh, int(class_id), self.materials[material], group, velocity)
        )

    # -- road ----------------------------------------------------------------------------------
    def road(self) -> None:
        lay, x0, x1 = self.layout, self.x_min - 5, self.x_max + 5
        strips = [(lay.edge(-1), lay.y_right + lay.forward * lay.lane_width)]
        left_start = lay.y_right + lay.forward * lay.lane_width + lay.median
        if lay.median > 0:
            strips.append((left_start, lay.edge(1)))
            self.add(
                "median",
                shapes.box((x0, strips[0][1], -0.2), (x1, left_start, 0.12)),
                C.TERRAIN,
                "grass",
            )
        else:
            strips[0] = (strips[0][0], lay.edge(1))
        for k, (ya, yb) in enumerate(strips):
            self.add(f"asphalt{k}", shapes.box((x0, ya, -0.3), (x1, yb, 0.0)), C.ROAD, "asphalt")
        self.markings(x0, x1, left_start)
        for side in (-1, 1):
            edge = lay.edge(side)
            z_top = lay.curb if lay.curb > 0 else 0.0
            if lay.curb > 0:
                a, b = sorted((edge, edge + side * 0.15))
                self.add(
                    f"curb{side}", shapes.box((x0, a, -0.3), (x1, b, lay.curb)), C.SIDEWALK, "curb"
                )
            if lay.sidewalk > 0:
                inner = edge + side * (0.15 if lay.curb > 0 else 0.0)
                a, b = sorted((inner, inner + side * lay.sidewalk))
                self.add(
                    f"sidewalk{side}",
                    shapes.box((x0, a, -0.3), (x1, b, max(z_top, 0.02))),
                    C.SIDEWALK,
                    "concrete",
                )
            if self.guard_rail:
                y = edge + side * 0.4
                for c in self.chunks:
                    cx0, cx1 = c * CHUNK_LENGTH, (c + 1) * CHUNK_LENGTH
                    for part, mesh in shapes.guard_rail(x0=cx0, x1=cx1, y=y):
                        self.add(f"rail{side}_{c}_{part}", mesh, C.FENCE, "metal")
        if self.guard_rail and lay.median > 2.0:
            y = (strips[0][1] + left_start) / 2
            for c in self.chunks:
                for part, mesh in shapes.guard_rail(
                    x0=c * CHUNK_LENGTH, x1=(c + 1) * CHUNK_LENGTH, y=y
                ):
                    self.add(f"rail_median_{c}_{part}", mesh, C.FENCE, "metal")

    def markings(self, x0: float, x1: float, left_start: float) -> None:
        lay = self.layout
        w, z = lay.marking, 0.003

        def line(name: str, y: float, dashed: bool) -> None:
            if not dashed:
                self.add(
                    name,
                    shapes.box((x0, y - w / 2, -0.01), (x1, y + w / 2, z)),
                    C.LANE_MARKING,
                    "marking",
                )
                return
            period = lay.dash + lay.gap
            start = x0 + ((self.dash_phase - x0) % period) - period
            for k, xs in enumerate(np.arange(start, x1, period)):
                a, b = max(xs, x0), min(xs + lay.dash, x1)
                if b > a:
                    self.add(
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

    # -- terrain --------------------------------------------------------------------------------
    def terrain(self) -> None:
        lay = self.layout
        xs = np.arange(self.x_min - 8, self.x_max + 8 + 1e-9, 4.0)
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
        dists = np.unique(np.append(dists[dists < self.terrain_width], self.terrain_width))
        for side in (-1, 1):
            y0 = lay.outer(side)
            gx, gd = np.meshgrid(xs, dists, indexing="ij")
            gy = y0 + side * gd
            fine = _smooth_noise(gx, gy, 3.0, self.seed * 7 + side + 11) - 0.5
            coarse = _smooth_noise(gx, gy, 60.0, self.seed * 7 + side + 29)
            ramp = np.clip(gd / 2.0, 0, 1)
            hill = np.clip((gd - 25.0) / max(self.terrain_width - 25.0, 1.0), 0, 1)
            gz = (
                2 * self.roughness * fine * ramp
                + self.hills * (hill * hill * (3 - 2 * hill)) * coarse
            )
            gz = gz - 0.005 * (1 - ramp)  # meet the sidewalk/road edge just below its top
            verts = np.stack([gx, gy, gz], axis=-1).reshape(-1, 3)
            nx, nd = gx.shape
            idx = np.arange(nx * nd).reshape(nx, nd)
            a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
            faces = np.concatenate(
                [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
            )
            self.add(
                f"terrain{side}", trimesh.Trimesh(verts, faces, process=False), C.TERRAIN, "grass"
            )

    # -- roadside content, per chunk ------------------------------------------------------------
    def lots(self, chunk: int, side: int) -> None:
        rec, lay = self.recipe.buildings, self.layout
        rng = _rng(self.seed, _STREAM_LOTS, chunk + 10_000, side + 1)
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
                facade = f"facade{int(rng.integers(0, len(_FACADE)))}"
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
                    self.add(f"{name}_{part}{j}", mesh, cls, mat)
                if setback > 4.0 and rng.random() < 0.7:
                    xd = x + rng.uniform(0.5, max(0.6, width - 3.5))
                    a, b = sorted((outer, outer + side * setback))
                    self.add(
                        f"{name}_driveway",
                        shapes.box((xd, a, -0.2), (xd + 3.0, b, 0.04)),
                        C.SIDEWALK,
                        "concrete",
                    )
            fy = outer + side * rng.uniform(0.3, 0.6)
            if rng.random() < _draw(rng, self.recipe.fences.fence_probability):
                height = _draw(rng, self.recipe.fences.fence_height)
                for j, (_, mesh) in enumerate(
                    shapes.fence(
                        x0=x + 0.2,
                        x1=x + width - 0.2,
                        y=fy,
                        height=height,
                        pickets=bool(rng.random() < 0.6),
                    )
                ):
                    self.add(f"{name}_fence{j}", mesh, C.FENCE, "fence")
            elif rng.random() < _draw(rng, self.recipe.vegetation.hedge_probability):
                a, b = sorted((fy - side * 0.1, fy + side * 0.8))
                self.add(
                    f"{name}_hedge",
                    shapes.box((x + 0.3, a, -0.1), (x + width - 0.3, b, rng.uniform(0.8, 1.6))),
                    C.VEGETATION,
                    f"foliage{int(rng.integers(0, 3))}",
                )
            x += width + _draw(rng, rec.gap)
            k += 1

    def trees(self, chunk: int, side: int) -> None:
        veg, lay = self.recipe.vegetation, self.layout
        rng = _rng(self.seed, _STREAM_TREES, chunk + 10_000, side + 1)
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
                self.add(
                    f"tree{chunk}_{side}_{k}_{j}",
                    mesh,
                    C.VEGETATION,
                    "bark" if part == "trunk" else foliage,
                )

    def poles(self, chunk: int) -> None:
        lay = self.layout
        x0, x1 = chunk * CHUNK_LENGTH, (chunk + 1) * CHUNK_LENGTH
        for si, side in enumerate((-1, 1)):
            y = lay.edge(side) + side * (0.5 if lay.curb > 0 or lay.sidewalk > 0 else 1.2)
            first = math.ceil((x0 - self.light_phase[si]) / self.light_spacing)
            for k in range(first, first + int(CHUNK_LENGTH // self.light_spacing) + 2):
                x = self.light_phase[si] + k * self.light_spacing
                if x0 <= x < x1:
                    for j, (part, mesh) in enumerate(
                        shapes.street_light(x=x, y=y, height=self.light_height, toward=-side)
                    ):
                        self.add(
                            f"light{side}_{k}_{j}",
                            mesh,
                            C.POLE,
                            "metal" if part == "pole" else "curb",
                        )
        rng = _rng(self.seed, _STREAM_SIGNS, chunk + 10_000)
        for k in range(
            int(rng.poisson(_draw(rng, self.recipe.poles.signs_per_100m) * CHUNK_LENGTH / 100.0))
        ):
            side = -1 if rng.random() < 0.7 else 1
            x = x0 + rng.uniform(1.0, CHUNK_LENGTH - 1.0)
            y = lay.edge(side) + side * rng.uniform(0.4, 1.0)
            color = "sign_red" if rng.random() < 0.5 else "sign_blue"
            for j, (part, mesh) in enumerate(shapes.sign_post(rng, x=x, y=y)):
                self.add(f"sign{chunk}_{k}_{j}", mesh, C.POLE, "metal" if part == "pole" else color)

    def _vehicle(
        self,
        rng: np.random.Generator,
        name: str,
        *,
        x: float,
        y: float,
        heading: float,
        velocity: float,
    ) -> None:
        paint = f"paint{int(rng.integers(0, len(_PAINT)))}"
        van = bool(rng.random() < _draw(rng, self.recipe.vehicles.van_probability))
        vel = (velocity, 0.0, 0.0)
        group = name if velocity != 0.0 else ""
        for j, (part, mesh) in enumerate(shapes.vehicle(rng, x=x, y=y, heading=heading, van=van)):
            cls = C.GLASS if part == "glass" else C.VEHICLE
            mat = {"body": paint, "glass": "glass", "wheel": "tyre", "light": "light"}[part]
            self.add(f"{name}_{part}{j}", mesh, cls, mat, group=group, velocity=vel)

    def _slots(self, rng: np.random.Generator, chunk: int, per_100m: float) -> list[float]:
        """Vehicle centres in a chunk, >= 8 m apart and >= 4 m from the chunk's ends."""
        xs: list[float] = []
        if per_100m <= 0:
            return xs
        x = chunk * CHUNK_LENGTH + 4.0
        end = (chunk + 1) * CHUNK_LENGTH - 4.0
        while True:
            x += (
                max(8.0, rng.exponential(100.0 / per_100m))
                if xs
                else rng.exponential(100.0 / per_100m)
            )
            if x > end:
                return xs
            xs.append(x)

    def vehicles(self, chunk: int) -> None:
        lay, rec = self.layout, self.recipe.vehicles
        if lay.shoulder >= 2.0:
            for side in (-1, 1):
                rng = _rng(self.seed, _STREAM_PARKED, chunk + 10_000, side + 1)
                y = (
                    (lay.y_right - lay.shoulder / 2)
                    if side < 0
                    else (lay.y_left + lay.shoulder / 2)
                )
                for k, x in enumerate(self._slots(rng, chunk, _draw(rng, rec.parked_per_100m))):
                    self._vehicle(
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
            rng = _rng(self.seed, _STREAM_MOVING, chunk + 10_000, lane)
            speed = self.lane_speed[lane] * (1.0 if forward else -1.0)
            for k, x in enumerate(self._slots(rng, chunk, _draw(rng, rec.moving_per_100m))):
                self._vehicle(
                    rng,
                    f"moving{chunk}_{lane}_{k}",
                    x=x,
                    y=y,
                    heading=1.0 if forward else -1.0,
                    velocity=speed,
                )

    def build(self, frames: int) -> Scene:
        self.road()
        self.terrain()
        for chunk in self.chunks:
            for side in (-1, 1):
                self.lots(chunk, side)
                self.trees(chunk, side)
            self.poles(chunk)
            self.vehicles(chunk)
        lay = self.layout
        return Scene(
            recipe_name=self.recipe.name,
            seed=self.seed,
            objects=self.objects,
            frames=frames,
            fps=self.fps,
            speed=self.speed,
            camera_height=CAMERA_HEIGHT,
            sun_direction=self.sun,
            turbidity=self.turbidity,
            exposure=self.exposure,
            extent=(self.x_min, self.x_max),
            info={
                "lanes": lay.lanes,
                "lane_width": lay.lane_width,
                "shoulder": lay.shoulder,
                "curb": lay.curb,
                "sidewalk": lay.sidewalk,
                "median": lay.median,
                "guard_rail": self.guard_rail,
            },
        )


def build_scene(recipe: Recipe, seed: int, *, frames: int = 20) -> Scene:
    """Draw one concrete scene and its drive from ``recipe``.

    Parameters
    ----------
    recipe : Recipe
        A validated recipe (:func:`rsd.scene.load_recipe`).
    seed : int
        Non-negative; the same recipe and seed give the same scene on any machine.
    frames : int
        Frames of the drive the geometry must cover (the road extends ``drive.ahead`` metres past
        the last camera position and 40 m behind the first). Objects do not depend on it.

    Returns
    -------
    Scene
    """
    check_range(seed, name="seed", low=0, high=2**63 - 1)
    check_range(frames, name="frames", low=1, high=100_000)
    return _Builder(recipe, int(seed), int(frames)).build(int(frames))
