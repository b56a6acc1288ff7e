"""The scene's materials: road, roadside, vegetation, facades and vehicle paints, by name."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rsd.scene.materials import Material

__all__ = ["FACADES", "PAINTS", "materials"]

#: Vehicle paints (``paint0`` …).
PAINTS = [
    (0.55, 0.03, 0.03),
    (0.02, 0.05, 0.25),
    (0.7, 0.7, 0.72),
    (0.05, 0.05, 0.05),
    (0.3, 0.32, 0.35),
    (0.85, 0.85, 0.82),
    (0.12, 0.25, 0.1),
    (0.6, 0.4, 0.1),
]
#: Facade patterns and colours (``facade0`` …).
FACADES = [
    ("brick", (0.55, 0.3, 0.22)),
    ("brick", (0.45, 0.38, 0.32)),
    ("plaster", (0.8, 0.75, 0.65)),
    ("plaster", (0.65, 0.68, 0.7)),
    ("plaster", (0.85, 0.8, 0.7)),
    ("concrete", (0.6, 0.6, 0.58)),
]


def materials(wear: float, seeds: NDArray[np.int64]) -> dict[str, Material]:
    """The named materials of one scene; ``wear`` ages the road, ``seeds`` seed the textures."""
    w = wear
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
        "sign_red": Material("sign_red", kind="plastic", color=(0.7, 0.05, 0.05), roughness=0.2),
        "sign_blue": Material("sign_blue", kind="plastic", color=(0.05, 0.15, 0.6), roughness=0.2),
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
    for k, (pattern, color) in enumerate(FACADES):
        m[f"facade{k}"] = Material(
            f"facade{k}",
            color=color,
            pattern=pattern,
            texture_seed=next(s),
            texture_scale=3.0 if pattern != "brick" else 2.0,
            wear=0.7,
        )
    for k, color in enumerate(PAINTS):
        m[f"paint{k}"] = Material(f"paint{k}", kind="plastic", color=color, roughness=0.15)
    return m
