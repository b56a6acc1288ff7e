"""Procedural road scenes: recipes (TOML distributions) → concrete scenes (trimesh + classes).

>>> from rsd.scene import load_recipe, build_scene
>>> scene = build_scene(load_recipe("urban"), seed=0, frames=20)

The names load their module on first use: the recipes (:mod:`rsd.scene.recipe`) are light, the
builder imports trimesh (~1.6 s), which a suite's checks and a rerun with nothing to render never
need.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rsd._lazy import lazy_names

if TYPE_CHECKING:
    from rsd.scene.builder import CHUNK_LENGTH, build_scene
    from rsd.scene.materials import MATERIAL_KINDS, TEXTURE_PATTERNS, Material, texture_image
    from rsd.scene.recipe import (
        RECIPE_DIR,
        Recipe,
        list_recipes,
        load_recipe,
        recipe_from_dict,
        resolve_recipe_path,
    )
    from rsd.scene.scene import MeshGroup, Scene, SceneObject

#: Where each public name lives.
_HOME = {
    "CHUNK_LENGTH": "builder",
    "build_scene": "builder",
    "MATERIAL_KINDS": "materials",
    "TEXTURE_PATTERNS": "materials",
    "Material": "materials",
    "texture_image": "materials",
    "RECIPE_DIR": "recipe",
    "Recipe": "recipe",
    "list_recipes": "recipe",
    "load_recipe": "recipe",
    "recipe_from_dict": "recipe",
    "resolve_recipe_path": "recipe",
    "MeshGroup": "scene",
    "Scene": "scene",
    "SceneObject": "scene",
}

__all__ = [
    "CHUNK_LENGTH",
    "MATERIAL_KINDS",
    "RECIPE_DIR",
    "TEXTURE_PATTERNS",
    "Material",
    "MeshGroup",
    "Recipe",
    "Scene",
    "SceneObject",
    "build_scene",
    "list_recipes",
    "load_recipe",
    "recipe_from_dict",
    "resolve_recipe_path",
    "texture_image",
]


__getattr__, __dir__ = lazy_names(__name__, _HOME)
