"""``build_scene(recipe, seed)``: draw one concrete road scene and drive from a recipe.

Determinism: every random number comes from a ``numpy.random.Generator`` seeded by
``SeedSequence([seed, stream, ...])``. Global parameters (lane count, widths, sky, ego speed) use
stream 0; roadside content is drawn per 50 m chunk of road and per side from its own stream, so
an object at a given place does not depend on how many frames the drive has (a longer drive only
adds chunks). The scene at frame ``i`` is therefore a pure function of (recipe, seed, i).

This module holds the drawn global layout and the object list (``_Builder``); what is built lives
by concept beside it: :mod:`rsd.scene.streams` (seeded streams, noise), :mod:`rsd.scene.palette`
(materials), :mod:`rsd.scene.road` (road, markings, terrain), :mod:`rsd.scene.roadside` (lots,
trees, poles) and :mod:`rsd.scene.traffic` (vehicles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import trimesh

from rsd._validate import check_range
from rsd.camera import CAMERA_HEIGHT
from rsd.scene.palette import materials
from rsd.scene.recipe import Recipe
from rsd.scene.road import road, terrain
from rsd.scene.roadside import lots, poles, trees
from rsd.scene.scene import Scene, SceneObject
from rsd.scene.streams import _STREAM_GLOBAL, BEHIND, CHUNK_LENGTH, _draw, _draw_int, _rng
from rsd.scene.traffic import vehicles

__all__ = ["CHUNK_LENGTH", "build_scene"]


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
    """One scene being built: the drawn global parameters and the objects added so far."""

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
        self.materials = materials(self.wear, seeds)
        drive = (frames - 1) / self.fps * self.speed if frames > 0 else 0.0
        self.x_min = -BEHIND
        self.x_max = drive + ahead
        self.chunks = range(
            math.floor(self.x_min / CHUNK_LENGTH), math.ceil(self.x_max / CHUNK_LENGTH)
        )
        self.objects: list[SceneObject] = []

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

    def build(self, frames: int) -> Scene:
        road(self)
        terrain(self)
        for chunk in self.chunks:
            for side in (-1, 1):
                lots(self, chunk, side)
                trees(self, chunk, side)
            poles(self, chunk)
            vehicles(self, chunk)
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
