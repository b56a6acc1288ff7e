"""A concrete scene: objects (trimesh geometry + class + material), moving vehicles and the drive.

The scene at frame ``i`` is a pure function of the recipe, the seed and ``i``: static objects never
move, a moving object is translated by ``velocity · time(i)``, and the camera pose is
``world_from_cam(i)``. For rendering and ray casting, objects are merged into :class:`MeshGroup`
s, one per (class, material) for static geometry and one per (vehicle, material) for moving
vehicles, so a Mitsuba scene has few shapes and a moving vehicle is a vertex-buffer update.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

from rsd.camera import CAMERA_HEIGHT, world_from_cam_pose
from rsd.scene.materials import Material

__all__ = ["MeshGroup", "Scene", "SceneObject", "box_uv"]


@dataclass(frozen=True)
class SceneObject:
    """One object: a triangle mesh in world coordinates with a semantic class and a material.

    Attributes
    ----------
    name : str
        Descriptive name (``"building_12_window"``).
    mesh : trimesh.Trimesh
        Geometry at time 0, world frame, metres.
    class_id : int
        Semantic class (:class:`rsd.classes.SemanticClass`).
    material : Material
        Surface material.
    group : str
        Moving objects with the same group move together (one vehicle); ``""`` for static.
    velocity : tuple of 3 float
        World-frame velocity, m/s (zero for static objects).
    """

    name: str
    mesh: trimesh.Trimesh
    class_id: int
    material: Material
    group: str = ""
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def moving(self) -> bool:
        return any(v != 0.0 for v in self.velocity)


@dataclass
class MeshGroup:
    """Merged triangles sharing a class and material (and motion).

    Attributes
    ----------
    key : str
        Unique, stable name (used as the Mitsuba shape id).
    vertices : ndarray of shape (V, 3), float64
        World-frame positions at time 0; faces do not share vertices (flat shading, box UVs).
    faces : ndarray of shape (F, 3), uint32
    uv : ndarray of shape (V, 2), float32
        Texture coordinates (tiles).
    class_id : int
    material : Material
    velocity : ndarray of shape (3,), float64
    """

    key: str
    vertices: NDArray[np.float64]
    faces: NDArray[np.uint32]
    uv: NDArray[np.float32]
    class_id: int
    material: Material
    velocity: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    @property
    def moving(self) -> bool:
        return bool(np.any(self.velocity != 0.0))

    def vertices_at(self, time: float) -> NDArray[np.float64]:
        """Positions at ``time`` seconds, shape (V, 3), float64."""
        if not self.moving:
            return self.vertices
        return self.vertices + self.velocity[None, :] * time


def box_uv(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], scale: float
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float32]]:
    """Unshare vertices and give each face planar UVs along its dominant normal axis.

    Returns ``(vertices (3F, 3), faces (F, 3), uv (3F, 2) in tiles of ``scale`` metres)``.
    """
    tri = vertices[faces]  # (F, 3, 3)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    axis = np.argmax(np.abs(normal), axis=1)
    # Planar axes per dominant axis: x-facing → (y, z), y-facing → (x, z), z-facing → (x, y).
    pick = np.array([[1, 2], [0, 2], [0, 1]])[axis]  # (F, 2)
    flat = tri.reshape(-1, 3)
    cols = np.repeat(pick, 3, axis=0)
    uv = np.take_along_axis(flat, cols, axis=1) / scale
    new_faces = np.arange(len(flat), dtype=np.int64).reshape(-1, 3)
    return flat, new_faces, uv.astype(np.float32)


@dataclass
class Scene:
    """A concrete scene drawn from a recipe, and its drive.

    Attributes
    ----------
    recipe_name : str
    seed : int
    objects : list of SceneObject
    frames : int
        Number of frames the geometry was built to cover.
    fps : float
        Frame rate, Hz.
    speed : float
        Ego speed, m/s, along world +x.
    camera_height : float
        Camera height above the road, m.
    sun_direction : tuple of 3 float
        Unit world-frame direction toward the sun.
    turbidity, exposure : float
        Sky haze and linear exposure for the sRGB output.
    extent : tuple of 2 float
        ``(x_min, x_max)`` of the built road stretch, m.
    """

    recipe_name: str
    seed: int
    objects: list[SceneObject]
    frames: int
    fps: float
    speed: float
    camera_height: float = CAMERA_HEIGHT
    sun_direction: tuple[float, float, float] = (0.3, 0.2, 0.93)
    turbidity: float = 3.0
    exposure: float = 1.0
    extent: tuple[float, float] = (0.0, 0.0)
    info: dict[str, Any] = field(default_factory=dict)

    def time(self, index: int) -> float:
        """Time of frame ``index``, seconds."""
        return index / self.fps

    def world_from_cam(self, index: int) -> NDArray[np.float64]:
        """4×4 camera pose at frame ``index`` (level, looking along +x, in the ego lane)."""
        return world_from_cam_pose((self.speed * self.time(index), 0.0, self.camera_height))

    @cached_property
    def groups(self) -> list[MeshGroup]:
        """Objects merged per (class, material) for static ones, per (vehicle, material) for moving."""
        buckets: dict[tuple[str, int, str], list[SceneObject]] = {}
        for obj in self.objects:
            buckets.setdefault(
                (obj.group if obj.moving else "", obj.class_id, obj.material.name), []
            ).append(obj)
        groups = []
        for (group, class_id, material_name), objs in sorted(buckets.items()):
            verts, faces, uvs = [], [], []
            offset = 0
            for obj in objs:
                v, f, uv = box_uv(
                    np.asarray(obj.mesh.vertices),
                    np.asarray(obj.mesh.faces),
                    obj.material.texture_scale,
                )
                verts.append(v)
                faces.append(f + offset)
                uvs.append(uv)
                offset += len(v)
            key = f"{group or 'static'}__c{class_id}__{material_name}"
            groups.append(
                MeshGroup(
                    key=key,
                    vertices=np.concatenate(verts),
                    faces=np.concatenate(faces).astype(np.uint32),
                    uv=np.concatenate(uvs),
                    class_id=class_id,
                    material=objs[0].material,
                    velocity=np.asarray(objs[0].velocity, dtype=np.float64),
                )
            )
        return groups

    def trimesh_at(
        self, index: int
    ) -> tuple[trimesh.Trimesh, NDArray[np.uint8], NDArray[np.int64]]:
        """All geometry at frame ``index`` as one mesh.

        Returns
        -------
        mesh : trimesh.Trimesh
            Concatenated groups (in :attr:`groups` order), faces not merged.
        face_class : ndarray of shape (F,), uint8
            Semantic class per face.
        face_group : ndarray of shape (F,), int64
            Index into :attr:`groups` per face (faces of a group are contiguous, in order).
        """
        t = self.time(index)
        verts, faces, cls, grp = [], [], [], []
        offset = 0
        for gi, g in enumerate(self.groups):
            verts.append(g.vertices_at(t))
            faces.append(g.faces.astype(np.int64) + offset)
            cls.append(np.full(len(g.faces), g.class_id, dtype=np.uint8))
            grp.append(np.full(len(g.faces), gi, dtype=np.int64))
            offset += len(g.vertices)
        mesh = trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)
        return mesh, np.concatenate(cls), np.concatenate(grp)

    @property
    def triangle_count(self) -> int:
        return int(sum(len(g.faces) for g in self.groups))
