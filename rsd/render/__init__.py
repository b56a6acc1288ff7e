"""Mitsuba rendering: variant selection, RGB path tracing, exact z-depth, semantics, ray casting.

>>> from rsd.scene import load_recipe, build_scene
>>> from rsd.render import Renderer
>>> frame = Renderer(build_scene(load_recipe("urban"), seed=0)).render(0, spp=16)

The names load their module on first use: :mod:`rsd.render.raycast` (the ray-caster protocol the
LiDAR emulator is typed against) is light, the casters import trimesh and Mitsuba.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rsd._lazy import lazy_names

if TYPE_CHECKING:
    from rsd.render.casters import MitsubaRayCaster, TrimeshRayCaster
    from rsd.render.frame import RenderedFrame, Renderer, render_depth, render_frame
    from rsd.render.mitsuba_scene import MitsubaScene, camera_rays, frame_seed, linear_to_srgb8
    from rsd.render.raycast import RayCaster, RayHits
    from rsd.render.variant import (
        KNOWN_VARIANTS,
        VariantChoice,
        describe_variant,
        select_variant,
        use_variant,
    )

#: Where each public name lives.
_HOME = {
    "MitsubaRayCaster": "casters", "TrimeshRayCaster": "casters",
    "RenderedFrame": "frame", "Renderer": "frame", "render_depth": "frame", "render_frame": "frame",
    "MitsubaScene": "mitsuba_scene", "camera_rays": "mitsuba_scene", "frame_seed": "mitsuba_scene",
    "linear_to_srgb8": "mitsuba_scene",
    "RayCaster": "raycast", "RayHits": "raycast",
    "KNOWN_VARIANTS": "variant", "VariantChoice": "variant", "describe_variant": "variant",
    "select_variant": "variant", "use_variant": "variant",
}  # fmt: skip

__all__ = [
    "KNOWN_VARIANTS",
    "MitsubaRayCaster",
    "MitsubaScene",
    "RayCaster",
    "RayHits",
    "RenderedFrame",
    "Renderer",
    "TrimeshRayCaster",
    "VariantChoice",
    "camera_rays",
    "describe_variant",
    "frame_seed",
    "linear_to_srgb8",
    "render_depth",
    "render_frame",
    "select_variant",
    "use_variant",
]

__getattr__, __dir__ = lazy_names(__name__, _HOME)
