"""A :class:`rsd.scene.Scene` as a Mitsuba scene, built in memory and kept across frames.

Static geometry is uploaded once; per frame only the moving vehicles' vertex buffers change
(:meth:`MitsubaScene.set_frame`) and the camera is a parameter of the sensor, so no scene is
rebuilt and no kernel recompiled while a drive renders.

Exact depth
-----------
Mitsuba (float32) decides *which* triangle each ray hits first; the hit distance is then
recomputed in float64 against that triangle's plane, ``t = n·(v0 − o) / n·d``. The result is
exact to float64 rounding and identical on every variant whenever the variants agree on the
triangle, which makes depth a property of the geometry rather than of the renderer.

Long because: :class:`MitsubaScene` is one object, the Mitsuba scene kept across frames, and its
parts (the meshes it uploads, the per-frame vertex updates, the exact-depth intersection and its JIT
variant, the sensor and the RGB render) all work on the same uploaded buffers; the sensor plugin and
the BSDF mapping beside it exist only for it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rsd._validate import check_choice
from rsd.camera import Camera
from rsd.render.integrators import INTEGRATORS, integrator_dict
from rsd.render.variant import use_variant
from rsd.scene.materials import Material, texture_image
from rsd.scene.scene import Scene

__all__ = ["Hits", "MitsubaScene", "linear_to_srgb8"]

_SENSOR_PLUGIN = "rsd_pinhole"
#: Share of the unoccluded sun+sky irradiance the ``direct`` integrator adds as ambient light.
_AMBIENT_FRACTION = 0.3
_registered: set[str] = set()


@dataclass(frozen=True)
class Hits:
    """First hits of N rays, from Mitsuba's triangle choice and a float64 plane intersection.

    Attributes
    ----------
    distance : ndarray (N,), float64, metres along the unit direction; inf = miss
    group : ndarray (N,), int64, index into ``scene.groups``; -1 = miss
    triangle : ndarray (N,), int64, triangle index within the group; -1 = miss
    """

    distance: NDArray[np.float64]
    group: NDArray[np.int64]
    triangle: NDArray[np.int64]


def linear_to_srgb8(rgb: NDArray[np.floating], exposure: float = 1.0) -> NDArray[np.uint8]:
    """Linear RGB → 8-bit sRGB (IEC 61966-2-1 curve) after multiplying by ``exposure``."""
    x = np.clip(np.asarray(rgb, dtype=np.float64) * exposure, 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(s * 255.0).astype(np.uint8)


def _register_sensor(mi: Any) -> None:
    """A pinhole sensor with an exact K (fx ≠ fy allowed) and an opaque pose, as a Python plugin."""
    variant = mi.variant()
    if variant in _registered:
        return
    dr = __import__("drjit")

    class RsdPinhole(mi.Sensor):  # type: ignore[misc, name-defined]
        def __init__(self, props: Any) -> None:
            super().__init__(props)
            self.intrinsics = (props.get("fx"), props.get("fy"), props.get("cx"), props.get("cy"))
            self.set_pose(np.eye(4))

        def set_pose(self, world_from_cam: NDArray[np.float64]) -> None:
            # OpenCV camera axes are used directly: the ray direction is built in camera frame.
            m = np.asarray(world_from_cam, dtype=np.float32)
            self.world_from_cam = (
                mi.Transform4f(m) if "scalar" in mi.variant() else mi.Transform4f(mi.Matrix4f(m))
            )
            dr.make_opaque(self.world_from_cam)

        def sample_ray(
            self, time: Any, sample1: Any, sample2: Any, sample3: Any, active: Any = True
        ) -> Any:
            fx, fy, cx, cy = self.intrinsics
            size = self.film().size()
            d = mi.Vector3f((sample2.x * size.x - cx) / fx, (sample2.y * size.y - cy) / fy, 1.0)
            ray = mi.Ray3f(
                self.world_from_cam @ mi.Point3f(0.0, 0.0, 0.0),
                dr.normalize(self.world_from_cam @ d),
            )
            ray.time = time
            return ray, dr.full(mi.Color3f, 1.0)

        def sample_ray_differential(
            self, time: Any, sample1: Any, sample2: Any, sample3: Any, active: Any = True
        ) -> Any:
            ray, weight = self.sample_ray(time, sample1, sample2, sample3, active)
            return mi.RayDifferential3f(ray), weight

        def to_string(self) -> str:
            return f"RsdPinhole[fx={self.intrinsics[0]}, fy={self.intrinsics[1]}]"

    mi.register_sensor(_SENSOR_PLUGIN, lambda props: RsdPinhole(props))
    _registered.add(variant)


def _bsdf(mi: Any, material: Material) -> dict[str, Any]:
    if material.kind == "glass":
        return {"type": "thindielectric", "int_ior": 1.5, "ext_ior": 1.0}
    if material.kind == "plastic":
        return {
            "type": "roughplastic",
            "distribution": "ggx",
            "alpha": float(material.roughness),
            "diffuse_reflectance": {"type": "rgb", "value": list(material.color)},
        }
    if material.kind == "metal":
        return {
            "type": "roughconductor",
            "material": "none",
            "alpha": float(material.roughness),
            "specular_reflectance": {"type": "rgb", "value": list(material.color)},
        }
    if material.pattern == "flat":
        return {"type": "diffuse", "reflectance": {"type": "rgb", "value": list(material.color)}}
    bitmap = mi.Bitmap(np.array(texture_image(material), dtype=np.float32, order="C"))
    return {
        "type": "diffuse",
        "reflectance": {
            "type": "bitmap",
            "bitmap": bitmap,
            "raw": True,
            "wrap_mode": "repeat",
            "filter_type": "bilinear",
        },
    }


_BSDFS: dict[tuple[str, Material], Any] = {}


def _load_bsdf(mi: Any, material: Material) -> Any:
    """The Mitsuba BSDF of ``material``, loaded once per process and variant: a ``roughplastic``
    integrates its reflectance tables when it is built (~40 ms each, ~1.3 s for a scene's 31
    materials), and the drives of a suite share their palette. A BSDF's parameters are never
    changed after loading (only shapes' vertices move), so scenes may share it. Not with the
    opt-in frozen render (``RSD_FREEZE=1``, set for the whole process): Dr.Jit's recording needs
    every live BSDF instance to be reachable from the frozen function's inputs, which BSDFs kept
    for other scenes are not, so each scene then loads its own and none is kept."""
    if os.environ.get("RSD_FREEZE", "0") == "1":
        return mi.load_dict(_bsdf(mi, material))
    key = (mi.variant(), material)
    if key not in _BSDFS:
        _BSDFS[key] = mi.load_dict(_bsdf(mi, material))
    return _BSDFS[key]


class MitsubaScene:
    """A Mitsuba scene for one :class:`Scene`, kept across the frames of a drive.

    Parameters
    ----------
    scene : Scene
        The concrete scene (geometry in :attr:`Scene.groups`).
    max_depth : int
        Path length of the ``path`` integrator (2 = direct light only).
    integrator : {"direct", "path"}
        RGB integrator (:mod:`rsd.render.integrators`); depth and semantics do not depend on it.
    """

    def __init__(self, scene: Scene, *, max_depth: int = 4, integrator: str = "direct") -> None:
        self.mi = mi = use_variant()
        self.dr = __import__("drjit")
        self.scene = scene
        self.variant: str = mi.variant()
        self.scalar = self.variant.startswith("scalar")
        self.groups = scene.groups
        self.frame = 0
        bsdfs = {g.material.name: _load_bsdf(mi, g.material) for g in self.groups}
        shapes = {
            g.key: self._mesh(g.key, g.vertices, g.faces, g.uv, bsdfs[g.material.name])
            for g in self.groups
        }
        sun = np.asarray(scene.sun_direction, dtype=np.float64)
        self.mi_scene = mi.load_dict(
            {
                "type": "scene",
                "sky": {
                    "type": "sunsky",
                    "sun_direction": (sun / np.linalg.norm(sun)).tolist(),
                    "turbidity": float(scene.turbidity),
                },
                **shapes,
            }
        )
        self.params = mi.traverse(self.mi_scene)
        check_choice(integrator, INTEGRATORS, name="integrator")
        self.ambient = tuple(_AMBIENT_FRACTION * c / math.pi for c in self._sky_irradiance())
        self.integrator_name = integrator if not self.scalar else "path"
        self.integrator = mi.load_dict(
            integrator_dict(mi, integrator, max_depth=max_depth, ambient=self.ambient)  # type: ignore[arg-type]
        )
        key_to_group = {g.key: i for i, g in enumerate(self.groups)}
        self._group_of_name = {s.id(): key_to_group[s.id()] for s in self.mi_scene.shapes()}
        if not self.scalar:
            ids = [
                int(self.dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s))[0])
                for s in self.mi_scene.shapes()
            ]
            self._lut = np.full(max(ids) + 1, -1, dtype=np.int64)
            for s, i in zip(self.mi_scene.shapes(), ids):
                self._lut[i] = self._group_of_name[s.id()]
        self._face_offset = np.cumsum([0] + [len(g.faces) for g in self.groups])
        self._tri_cache: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self._all: tuple[int, NDArray[np.float64], NDArray[np.float64]] | None = None
        self._sensors: dict[Camera, Any] = {}
        self._moving = [i for i, g in enumerate(self.groups) if g.moving]
        self._frozen: dict[tuple[Camera, int], Any] = {}

    def _sky_irradiance(self) -> tuple[float, float, float]:
        """Irradiance of the sun and sky on an unoccluded horizontal surface (RGB, Monte Carlo with
        the emitter's own importance sampling, fixed samples so it is deterministic)."""
        mi, dr = self.mi, self.dr
        emitter = self.mi_scene.environment()
        samples = np.random.default_rng(12345).random((512 if self.scalar else 8192, 2))
        if self.scalar:
            total = np.zeros(3)
            it = dr.zeros(mi.Interaction3f)
            for a, b in samples:
                ds, weight = emitter.sample_direction(it, mi.Point2f(float(a), float(b)))
                total += np.asarray(weight, dtype=np.float64).ravel()[:3] * max(float(ds.d[2]), 0.0)
            e = total / len(samples)
        else:
            it = dr.zeros(mi.Interaction3f, len(samples))
            ds, weight = emitter.sample_direction(
                it,
                mi.Point2f(
                    mi.Float(samples[:, 0].astype(np.float32)),
                    mi.Float(samples[:, 1].astype(np.float32)),
                ),
            )
            w = (
                np.asarray(weight, dtype=np.float64).reshape(3, -1)
                if np.asarray(weight).shape[0] == 3
                else np.asarray(weight, dtype=np.float64).T
            )
            cos = np.maximum(np.asarray(ds.d.z, dtype=np.float64), 0.0)
            e = np.nan_to_num(w * cos[None, :]).mean(axis=1)
        return float(e[0]), float(e[1]), float(e[2])

    # -- geometry ------------------------------------------------------------------------------
    def _mesh(
        self,
        key: str,
        vertices: NDArray[np.float64],
        faces: NDArray[np.uint32],
        uv: NDArray[np.float32],
        bsdf: Any,
    ) -> Any:
        mi = self.mi
        props = mi.Properties()
        props["bsdf"] = bsdf
        mesh = mi.Mesh(
            key,
            len(vertices),
            len(faces),
            props=props,
            has_vertex_normals=False,
            has_vertex_texcoords=True,
        )
        p = mi.traverse(mesh)
        p["vertex_positions"] = type(p["vertex_positions"])(
            np.ascontiguousarray(vertices, dtype=np.float32).ravel()
        )
        p["faces"] = type(p["faces"])(np.ascontiguousarray(faces, dtype=np.uint32).ravel())
        p["vertex_texcoords"] = type(p["vertex_texcoords"])(
            np.ascontiguousarray(uv, dtype=np.float32).ravel()
        )
        p.update()
        return mesh

    @cached_property
    def group_facts(self) -> tuple[NDArray[np.uint8], NDArray[np.float64]]:
        """Class id and albedo per group, and a last entry (0, 0.0) for a miss (group -1): what a
        ray caster reports per hit, computed once rather than by each frame's caster."""
        classes = np.array([g.class_id for g in self.groups] + [0], dtype=np.uint8)
        return classes, np.array([g.material.albedo for g in self.groups] + [0.0])

    def set_frame(self, index: int) -> None:
        """Move the moving vehicles to their positions at frame ``index`` (vertex-buffer update)."""
        if index == self.frame:
            return
        t = self.scene.time(index)
        for gi in self._moving:
            g = self.groups[gi]
            key = f"{g.key}.vertex_positions"
            self.params[key] = type(self.params[key])(
                np.ascontiguousarray(g.vertices_at(t), dtype=np.float32).ravel()
            )
            self._tri_cache.pop(gi, None)
        if self._moving:
            self.params.update()
        self.frame = index

    def _triangles(self, gi: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(v0, unit normal) per triangle of group ``gi`` at the current frame, float64."""
        if gi not in self._tri_cache:
            g = self.groups[gi]
            v = g.vertices_at(self.scene.time(self.frame))[g.faces.astype(np.int64)]
            n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
            self._tri_cache[gi] = (v[:, 0], n)
        return self._tri_cache[gi]

    def _all_triangles(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(v0, unit normal) of every triangle, groups concatenated in order, at the current frame."""
        if self._all is None or self._all[0] != self.frame:
            parts = [self._triangles(gi) for gi in range(len(self.groups))]
            self._all = (
                self.frame,
                np.concatenate([p[0] for p in parts]),
                np.concatenate([p[1] for p in parts]),
            )
        return self._all[1], self._all[2]

    # -- ray casting ---------------------------------------------------------------------------
    def _intersect_mitsuba(
        self, origins: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        mi, dr = self.mi, self.dr
        n = len(origins)
        group = np.full(n, -1, dtype=np.int64)
        prim = np.full(n, -1, dtype=np.int64)
        if n == 0:
            return group, prim
        if self.scalar:
            # Python lists and the shape objects themselves as keys: ~3x faster than numpy rows
            # and shape.id() strings in this per-ray loop.
            o32 = origins.astype(np.float32).tolist()
            d32 = directions.astype(np.float32).tolist()
            intersect = self.mi_scene.ray_intersect_preliminary
            lookup = {shape: self._group_of_name[shape.id()] for shape in self.mi_scene.shapes()}
            point, vector, make_ray = mi.Point3f, mi.Vector3f, mi.Ray3f
            for k in range(n):
                pi = intersect(make_ray(point(o32[k]), vector(d32[k])))
                if pi.is_valid():
                    group[k] = lookup[pi.shape]
                    prim[k] = pi.prim_index
            return group, prim
        ray = mi.Ray3f(
            mi.Point3f(np.ascontiguousarray(origins.T, dtype=np.float32)),
            mi.Vector3f(np.ascontiguousarray(directions.T, dtype=np.float32)),
        )
        pi = self.mi_scene.ray_intersect_preliminary(ray, coherent=True)
        valid = dr.select(pi.is_valid(), 1, 0)
        shape_id = dr.reinterpret_array(mi.UInt32, pi.shape)
        dr.eval(valid, shape_id, pi.prim_index)
        hit = np.asarray(valid, dtype=bool)
        sid = np.asarray(shape_id, dtype=np.int64)
        group[hit] = self._lut[sid[hit]]
        prim[hit] = np.asarray(pi.prim_index, dtype=np.int64)[hit]
        return group, prim

    def intersect(self, origins: NDArray[np.float64], directions: NDArray[np.float64]) -> Hits:
        """First hits of world-frame rays (unit directions) at the current frame.

        Parameters
        ----------
        origins, directions : ndarray of shape (N, 3), float64
        """
        origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
        directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        if not self.scalar and len(origins):
            F64 = self.mi.Float64
            o = [F64(np.ascontiguousarray(origins[:, k])) for k in range(3)]
            d = [F64(np.ascontiguousarray(directions[:, k])) for k in range(3)]
            t_jit, group_jit, prim_jit, ok = self._refine_jit(o, d)
            t_jit = self.dr.select(ok, t_jit, np.inf)
            self.dr.eval(t_jit, group_jit, prim_jit)
            return Hits(
                np.asarray(t_jit, dtype=np.float64),
                np.asarray(group_jit, dtype=np.int64),
                np.asarray(prim_jit, dtype=np.int64),
            )
        group, prim = self._intersect_mitsuba(origins, directions)
        distance = np.full(len(origins), np.inf)
        sel = np.flatnonzero(group >= 0)
        v0, nrm = self._all_triangles()
        tri = self._face_offset[group[sel]] + prim[sel]
        n_hit = nrm[tri]
        num = np.einsum("ij,ij->i", n_hit, v0[tri] - origins[sel])
        den = np.einsum("ij,ij->i", n_hit, directions[sel])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        distance[sel] = np.where(np.isfinite(t) & (t > 0), t, np.inf)
        group = np.where(np.isfinite(distance), group, -1)
        prim = np.where(np.isfinite(distance), prim, -1)
        return Hits(distance, group, prim)

    def pixel_depth(
        self, camera: Camera, world_from_cam: NDArray[np.float64]
    ) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
        """Exact z-depth and group index at every pixel centre of ``camera`` (current frame).

        Same arithmetic as :func:`camera_rays` + :meth:`intersect` (float64 directions and plane
        refinement), fused into one Dr.Jit kernel on the vectorised variants: rays are generated
        from the pixel index in the kernel, so nothing per pixel crosses to numpy but the result.

        Returns
        -------
        depth : ndarray of shape (H, W), float32, metres, 0 = miss
        group : ndarray of shape (H, W), int64, index into ``groups``, -1 = miss
        """
        if self.scalar:
            origins, directions, z_per_distance = camera_rays(camera, world_from_cam)
            hits = self.intersect(origins, directions)
            z = np.where(np.isfinite(hits.distance), hits.distance * z_per_distance, 0.0)
            return z.astype(np.float32).reshape(camera.shape), hits.group.reshape(camera.shape)
        mi, dr = self.mi, self.dr
        F64, U32 = mi.Float64, mi.UInt32
        pose = np.asarray(world_from_cam, dtype=np.float64)
        p = [F64(float(pose[i, j])) for i in range(3) for j in range(4)]
        for value in p:
            dr.make_opaque(value)
        idx = dr.arange(U32, camera.width * camera.height)
        u, v = idx % camera.width, idx // camera.width
        x = (F64(u) + 0.5 - camera.cx) / camera.fx
        y = (F64(v) + 0.5 - camera.cy) / camera.fy
        inv = dr.rsqrt(x * x + y * y + 1.0)
        cx, cy, cz = x * inv, y * inv, inv
        d = [p[4 * k] * cx + p[4 * k + 1] * cy + p[4 * k + 2] * cz for k in range(3)]
        o = [p[4 * k + 3] for k in range(3)]
        t, group, _, ok = self._refine_jit(o, d)
        z = dr.select(ok, t * cz, 0.0)
        depth32, group32 = mi.Float(z), group
        dr.eval(depth32, group32)
        depth = np.asarray(depth32, dtype=np.float32).reshape(camera.shape)
        return depth, np.asarray(group32, dtype=np.int64).reshape(camera.shape)

    def _refine_jit(self, o: list[Any], d: list[Any]) -> tuple[Any, Any, Any, Any]:
        """Trace float32 rays (Mitsuba picks the triangle), then intersect that triangle's plane in
        float64: ``t = n·(v0 − o) / n·d``. Returns (t, group, triangle-in-group, ok) as Dr.Jit
        arrays; group and triangle are -1 where not ok."""
        mi, dr = self.mi, self.dr
        U32 = mi.UInt32
        v0, nrm = self._jit_triangles()
        ray = mi.Ray3f(
            mi.Point3f(*(mi.Float(c) for c in o)), mi.Vector3f(*(mi.Float(c) for c in d))
        )
        pi = self.mi_scene.ray_intersect_preliminary(ray, coherent=True)
        valid = pi.is_valid()
        group = dr.gather(mi.Int32, self._jit_lut, dr.reinterpret_array(U32, pi.shape), valid)
        tri = dr.gather(U32, self._jit_offsets, U32(dr.maximum(group, 0)), valid) + pi.prim_index
        n = [dr.gather(mi.Float64, nrm[k], tri, valid) for k in range(3)]
        a = [dr.gather(mi.Float64, v0[k], tri, valid) - o[k] for k in range(3)]
        num = n[0] * a[0] + n[1] * a[1] + n[2] * a[2]
        den = n[0] * d[0] + n[1] * d[1] + n[2] * d[2]
        t = num / den
        ok = valid & (den != 0) & (t > 0) & dr.isfinite(t)
        return t, dr.select(ok, group, -1), dr.select(ok, mi.Int32(pi.prim_index), -1), ok

    def _jit_triangles(self) -> tuple[list[Any], list[Any]]:
        """Dr.Jit copies of ``_all_triangles`` (per component, Float64), refreshed per frame."""
        if getattr(self, "_jit_frame", None) != self.frame:
            v0, nrm = self._all_triangles()
            F64 = self.mi.Float64
            self._jit_tri = (
                [F64(np.ascontiguousarray(v0[:, k])) for k in range(3)],
                [F64(np.ascontiguousarray(nrm[:, k])) for k in range(3)],
            )
            self._jit_frame = self.frame
            if not hasattr(self, "_jit_lut"):
                self._jit_lut = self.mi.Int32(self._lut.astype(np.int32))
                self._jit_offsets = self.mi.UInt32(self._face_offset[:-1].astype(np.uint32))
        return self._jit_tri

    def face_normals(self, hits: Hits) -> NDArray[np.float64]:
        """Unit geometric normals (world frame) of the triangles hit; 0 for misses."""
        out = np.zeros((len(hits.distance), 3))
        sel = np.flatnonzero(hits.group >= 0)
        out[sel] = self._all_triangles()[1][self._face_offset[hits.group[sel]] + hits.triangle[sel]]
        return out

    # -- RGB -----------------------------------------------------------------------------------
    def sensor(self, camera: Camera) -> Any:
        """The (cached) pinhole sensor of ``camera``; its pose is set per frame."""
        if camera not in self._sensors:
            _register_sensor(self.mi)
            self._sensors[camera] = self.mi.load_dict(
                {
                    "type": _SENSOR_PLUGIN,
                    "fx": float(camera.fx),
                    "fy": float(camera.fy),
                    "cx": float(camera.cx),
                    "cy": float(camera.cy),
                    "film": {
                        "type": "hdrfilm",
                        "width": camera.width,
                        "height": camera.height,
                        "rfilter": {"type": "box"},
                        "pixel_format": "rgb",
                        "sample_border": False,
                    },
                }
            )
        return self._sensors[camera]

    def render_rgb(
        self, camera: Camera, world_from_cam: NDArray[np.float64], *, spp: int, seed: int
    ) -> NDArray[np.float32]:
        """Path-traced linear RGB, shape (H, W, 3), float32 (box filter: each pixel's own square)."""
        sensor = self.sensor(camera)
        sensor.set_pose(world_from_cam)
        seed32 = int(seed) & 0xFFFFFFFF
        # Freezing is opt-in (RSD_FREEZE=1): moving vehicles change the scene every frame, so the
        # recording is redone each frame and Dr.Jit warns about it, for no measured gain (full
        # 1242x375 frame, 16 spp: 0.944 s median either way on 2 cores).
        if self.scalar or os.environ.get("RSD_FREEZE", "0") != "1":
            image = _render(
                self.mi,
                self.mi_scene,
                sensor,
                self.integrator,
                sensor.world_from_cam,
                seed32,
                int(spp),
            )
        else:
            # A frozen render replays the recorded kernel launch instead of re-tracing the Python
            # sensor and integrator every frame; the pose and seed are its inputs, so results are
            # identical to an unfrozen render (tested). One recording per (camera, spp): a replay
            # does not notice a different film size by itself.
            key = (camera, int(spp))
            if key not in self._frozen:
                self._frozen[key] = self.dr.freeze(_render)
            image = self._frozen[key](
                self.mi,
                self.mi_scene,
                sensor,
                self.integrator,
                sensor.world_from_cam,
                self.mi.UInt32(seed32),
                int(spp),
            )
        rgb = np.asarray(image, dtype=np.float32)
        return np.nan_to_num(rgb, nan=0.0, posinf=0.0, neginf=0.0)


def _render(
    mi: Any, scene: Any, sensor: Any, integrator: Any, pose: Any, seed: Any, spp: int
) -> Any:
    """``mi.render`` with the sensor pose as an explicit input (so a frozen copy sees it change)."""
    del pose  # read by the sensor; passed so that freezing tracks it as an input
    return mi.render(scene, sensor=sensor, integrator=integrator, spp=spp, seed=seed)


def frame_seed(seed: int, index: int) -> int:
    """The Monte-Carlo seed of frame ``index`` of a drive with scene seed ``seed``."""
    return int(np.random.SeedSequence([seed, 991, index]).generate_state(1)[0])


def camera_rays(
    camera: Camera, world_from_cam: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """World-frame unit rays through every pixel centre.

    Returns
    -------
    origins, directions : ndarray of shape (H·W, 3), float64 (row-major pixel order)
    z_per_distance : ndarray of shape (H·W,), float64
        The optical-axis component of each unit camera-frame direction: ``z = distance · this``.
    """
    unit, z_per_distance = _unit_pixel_rays(camera)
    pose = np.asarray(world_from_cam, dtype=np.float64)
    r = pose[:3, :3]
    # Explicit columns instead of ``unit @ r.T``: a BLAS call for a 3-wide product is slower here
    # and spins threads on a busy machine.
    world = np.empty_like(unit)
    for k in range(3):
        world[:, k] = unit[:, 0] * r[k, 0] + unit[:, 1] * r[k, 1] + unit[:, 2] * r[k, 2]
    origins = np.broadcast_to(pose[:3, 3], world.shape)
    return np.ascontiguousarray(origins), world, z_per_distance


@lru_cache(maxsize=8)
def _unit_pixel_rays(camera: Camera) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    dirs = camera.pixel_directions().reshape(-1, 3)
    norm = np.sqrt(np.einsum("ij,ij->i", dirs, dirs))
    unit, z = dirs / norm[:, None], 1.0 / norm
    unit.setflags(write=False)
    z.setflags(write=False)
    return unit, z


__all__ += ["camera_rays", "frame_seed"]
