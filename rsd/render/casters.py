"""Two independent :class:`~rsd.render.raycast.RayCaster` implementations over a Scene.

* :class:`MitsubaRayCaster` — Mitsuba's BVH picks the triangle, the distance is recomputed in
  float64 (the renderer's own depth path, see :mod:`rsd.render.mitsuba_scene`).
* :class:`TrimeshRayCaster` — trimesh (Embree through embreex when installed, else trimesh's
  pure-numpy triangle test) on the same meshes: a second implementation for cross-checks.

Both return glass (class 9) as an ordinary hit; the LiDAR emulator decides about pass-through.
"""

from __future__ import annotations

import numpy as np
import trimesh
from numpy.typing import NDArray

from rsd._validate import check_array
from rsd.render.mitsuba_scene import MitsubaScene
from rsd.render.raycast import RayHits
from rsd.scene.scene import Scene

__all__ = ["MitsubaRayCaster", "TrimeshRayCaster"]


def _check_rays(
    origins: NDArray[np.float64], directions: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    o = check_array(origins, name="origins", shape=(None, 3), dtype_kind="fiu").astype(np.float64)
    d = check_array(directions, name="directions", shape=(len(o), 3), dtype_kind="fiu").astype(
        np.float64
    )
    return o, d


def _facing(normal: NDArray[np.float64], directions: NDArray[np.float64]) -> NDArray[np.float64]:
    """Flip normals so they face the ray origin (against the direction)."""
    sign = np.where(np.einsum("ij,ij->i", normal, directions) > 0, -1.0, 1.0)
    return normal * sign[:, None]


class MitsubaRayCaster:
    """Cast rays into a scene at one frame with Mitsuba (any variant).

    Parameters
    ----------
    scene : Scene
    frame : int
        Frame whose vehicle positions are used.
    mitsuba_scene : MitsubaScene, optional
        Reuse an existing Mitsuba scene of ``scene`` (it is moved to ``frame``).
    """

    def __init__(
        self, scene: Scene, frame: int = 0, *, mitsuba_scene: MitsubaScene | None = None
    ) -> None:
        self.scene = scene
        self.frame = int(frame)
        self.mitsuba = mitsuba_scene or MitsubaScene(scene)
        self._class, self._albedo = self.mitsuba.group_facts

    def cast(self, origins: NDArray[np.float64], directions: NDArray[np.float64]) -> RayHits:
        """First hits of world-frame rays (unit directions), see :class:`RayHits`."""
        o, d = _check_rays(origins, directions)
        self.mitsuba.set_frame(self.frame)
        hits = self.mitsuba.intersect(o, d)
        normal = _facing(self.mitsuba.face_normals(hits), d)
        normal[~np.isfinite(hits.distance)] = 0.0
        return RayHits(hits.distance, self._class[hits.group], normal, self._albedo[hits.group])

    def cast_triangles(
        self, origins: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Distances and the global triangle index (``Scene.trimesh_at`` order; -1 = miss)."""
        o, d = _check_rays(origins, directions)
        self.mitsuba.set_frame(self.frame)
        hits = self.mitsuba.intersect(o, d)
        offsets = np.cumsum([0] + [len(g.faces) for g in self.mitsuba.groups])
        tri = np.where(hits.group >= 0, offsets[np.maximum(hits.group, 0)] + hits.triangle, -1)
        return hits.distance, tri


class TrimeshRayCaster:
    """Cast rays into a scene at one frame with trimesh (independent of Mitsuba).

    Parameters
    ----------
    scene : Scene
    frame : int
    """

    def __init__(self, scene: Scene, frame: int = 0) -> None:
        self.scene = scene
        self.frame = int(frame)
        self.mesh, self.face_class, face_group = scene.trimesh_at(self.frame)
        albedo = np.array([g.material.albedo for g in scene.groups])
        self.face_albedo = albedo[face_group]
        try:
            from trimesh.ray.ray_pyembree import RayMeshIntersector

            self.intersector: object = RayMeshIntersector(self.mesh)
        except Exception:  # embreex missing: trimesh's own numpy implementation
            self.intersector = trimesh.ray.ray_triangle.RayMeshIntersector(self.mesh)

    def cast_triangles(
        self, origins: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Distances (inf = miss) and the triangle index (-1 = miss) of the first hits."""
        o, d = _check_rays(origins, directions)
        tri, ray, loc = self.intersector.intersects_id(  # type: ignore[attr-defined]
            o, d, multiple_hits=False, return_locations=True
        )
        distance = np.full(len(o), np.inf)
        triangle = np.full(len(o), -1, dtype=np.int64)
        if len(ray):
            distance[ray] = np.einsum("ij,ij->i", np.asarray(loc) - o[ray], d[ray])
            triangle[ray] = tri
        return distance, triangle

    def cast(self, origins: NDArray[np.float64], directions: NDArray[np.float64]) -> RayHits:
        """First hits of world-frame rays (unit directions), see :class:`RayHits`."""
        o, d = _check_rays(origins, directions)
        distance, tri = self.cast_triangles(o, d)
        hit = tri >= 0
        class_id = np.zeros(len(o), dtype=np.uint8)
        albedo = np.zeros(len(o))
        normal = np.zeros((len(o), 3))
        class_id[hit] = self.face_class[tri[hit]]
        albedo[hit] = self.face_albedo[tri[hit]]
        normal[hit] = _facing(np.asarray(self.mesh.face_normals)[tri[hit]], d[hit])
        return RayHits(distance, class_id, normal, albedo)
