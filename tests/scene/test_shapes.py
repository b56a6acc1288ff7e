"""Shape primitives: the fast box is trimesh's box, to the last bit."""

from __future__ import annotations

import numpy as np
import trimesh

from rsd.scene.shapes import box


def _trimesh_box(lo: np.ndarray, hi: np.ndarray) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=hi - lo)
    mesh.apply_translation((lo + hi) / 2)
    return mesh


def test_box_equals_trimesh_creation_box_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    for _ in range(200):
        lo = rng.uniform(-300, 300, 3)
        hi = lo + rng.uniform(1e-3, 40, 3)
        fast, ref = box(lo, hi), _trimesh_box(lo, hi)
        assert np.array_equal(np.asarray(fast.vertices), np.asarray(ref.vertices))
        assert np.array_equal(np.asarray(fast.faces), np.asarray(ref.faces))
        assert np.allclose(fast.face_normals, ref.face_normals, atol=1e-12)


def test_boxes_do_not_share_their_face_arrays() -> None:
    a, b = box((0, 0, 0), (1, 1, 1)), box((0, 0, 0), (2, 2, 2))
    a.faces[0] = [0, 0, 0]
    assert not np.array_equal(np.asarray(a.faces), np.asarray(b.faces))


def _trimesh_cylinder(base, radius, height, axis, sections):  # type: ignore[no-untyped-def]
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    mesh.apply_translation((0.0, 0.0, height / 2))
    if axis == "y":
        mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))
    elif axis == "x":
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    mesh.apply_translation(base)
    return mesh


def test_cylinder_equals_trimesh_creation_cylinder_bit_for_bit() -> None:
    from rsd.scene.shapes import cylinder

    rng = np.random.default_rng(11)
    for k in range(150):
        base = tuple(rng.uniform(-200, 200, 3))
        radius, height = rng.uniform(0.01, 3.0), rng.uniform(0.01, 25.0)
        axis, sections = ("x", "y", "z")[k % 3], (8, 12, 16)[k % 3 - 1]
        fast = cylinder(base, radius, height, axis=axis, sections=sections)
        ref = _trimesh_cylinder(base, radius, height, axis, sections)
        assert np.array_equal(np.asarray(fast.vertices), np.asarray(ref.vertices))
        assert np.array_equal(np.asarray(fast.faces), np.asarray(ref.faces))
