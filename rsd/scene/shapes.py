"""Mesh primitives and composed shapes (vehicles, trees, buildings, street furniture).

Every builder returns a list of ``(part, mesh)`` pairs in world coordinates; ``part`` says which
class/material the caller gives it (``"body"``, ``"glass"``, ``"wheel"``, ...). Only trimesh's
deterministic constructors are used, so the same arguments give the same vertices everywhere.
"""

from __future__ import annotations

import functools

import numpy as np
import trimesh
from numpy.typing import NDArray

__all__ = [
    "box",
    "building",
    "canopy",
    "cylinder",
    "fence",
    "guard_rail",
    "prism_roof",
    "sign_post",
    "street_light",
    "tree",
    "vehicle",
]

Part = tuple[str, trimesh.Trimesh]


def box(
    lo: tuple[float, float, float] | NDArray[np.float64],
    hi: tuple[float, float, float] | NDArray[np.float64],
) -> trimesh.Trimesh:
    """Axis-aligned box from corner ``lo`` to corner ``hi`` (metres)."""
    lo_a, hi_a = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    # trimesh.creation.box's vertices and faces, with its arithmetic ((unit - 0.5)·extents, then
    # the centre added), without its per-call normal check: a scene has thousands of boxes.
    vertices = (_UNIT_BOX_VERTICES - 0.5) * (hi_a - lo_a) + (lo_a + hi_a) / 2
    return trimesh.Trimesh(vertices, _UNIT_BOX_FACES.copy(), process=False)


_UNIT_BOX = trimesh.creation.box()
_UNIT_BOX_VERTICES = np.asarray(_UNIT_BOX.vertices, dtype=np.float64) + 0.5  # corners in {0, 1}^3
_UNIT_BOX_FACES = np.asarray(_UNIT_BOX.faces, dtype=np.int64)


def cylinder(
    base: tuple[float, float, float],
    radius: float,
    height: float,
    *,
    axis: str = "z",
    sections: int = 12,
) -> trimesh.Trimesh:
    """Cylinder of ``radius`` from ``base`` along +``axis`` for ``height`` metres."""
    unit_vertices, faces = _unit_cylinder(sections)
    # trimesh.creation.cylinder(radius, height, sections) is this unit cylinder scaled, to the bit
    # (tests/scene/test_shapes.py), without re-revolving its profile for every post and trunk.
    mesh = trimesh.Trimesh(
        unit_vertices * np.array([radius, radius, height]), faces.copy(), process=False
    )
    mesh.apply_translation((0.0, 0.0, height / 2))
    if axis == "y":
        mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))
    elif axis == "x":
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    mesh.apply_translation(base)
    return mesh


@functools.lru_cache(maxsize=8)
def _unit_cylinder(sections: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    unit = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=sections)
    return np.asarray(unit.vertices, dtype=np.float64), np.asarray(unit.faces, dtype=np.int64)


def canopy(
    center: tuple[float, float, float],
    radius: float,
    rng: np.random.Generator,
    *,
    squash: float = 0.85,
) -> trimesh.Trimesh:
    """A lumpy icosphere canopy: vertices pushed in/out by up to 25 % of the radius."""
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    v = np.asarray(mesh.vertices)
    bumps = 1.0 + 0.25 * (rng.random(len(v)) - 0.5) * 2
    v = v * bumps[:, None] * radius
    v[:, 2] *= squash
    return trimesh.Trimesh(v + np.asarray(center), np.asarray(mesh.faces), process=False)


def prism_roof(lo: NDArray[np.float64], hi: NDArray[np.float64], rise: float) -> trimesh.Trimesh:
    """A gable roof over the box ``lo``–``hi`` (ridge along x), ``rise`` metres high."""
    x0, y0, z0 = lo
    x1, y1, _ = hi
    ym = (y0 + y1) / 2
    v = np.array(
        [
            [x0, y0, z0],
            [x0, y1, z0],
            [x0, ym, z0 + rise],
            [x1, y0, z0],
            [x1, y1, z0],
            [x1, ym, z0 + rise],
        ]
    )
    f = np.array(
        [[0, 2, 1], [3, 4, 5], [0, 3, 5], [0, 5, 2], [1, 2, 5], [1, 5, 4], [0, 1, 4], [0, 4, 3]]
    )
    return trimesh.Trimesh(v, f, process=False)


def vehicle(
    rng: np.random.Generator, *, x: float, y: float, heading: float, van: bool
) -> list[Part]:
    """A car or van centred at ``(x, y)`` on the road, facing ``heading`` (+1 = +x, -1 = -x).

    Parts: ``body`` (lower body, roof, pillars), ``glass`` (a window band round the cabin),
    ``wheel`` (four tyres), ``light`` (tail/head lights).
    """
    if van:
        length, width = rng.uniform(4.8, 5.6), rng.uniform(1.9, 2.05)
        body_top, roof = rng.uniform(1.0, 1.15), rng.uniform(1.95, 2.3)
        cabin = (-0.5 * length + 0.15, 0.5 * length - 0.6)
    else:
        length, width = rng.uniform(3.9, 4.9), rng.uniform(1.7, 1.9)
        body_top, roof = rng.uniform(0.85, 1.0), rng.uniform(1.38, 1.55)
        cabin = (-0.28 * length, 0.2 * length)
    clearance, radius = 0.28, rng.uniform(0.30, 0.35)
    parts: list[Part] = []

    def add(part: str, lo: tuple[float, float, float], hi: tuple[float, float, float]) -> None:
        # Local frame: a along the heading, b to the left; map to world with the heading's sign.
        (a0, b0, z0), (a1, b1, z1) = lo, hi
        xs = sorted((x + heading * a0, x + heading * a1))
        ys = sorted((y + heading * b0, y + heading * b1))
        parts.append((part, box((xs[0], ys[0], z0), (xs[1], ys[1], z1))))

    half_l, half_w = length / 2, width / 2
    add("body", (-half_l, -half_w, clearance), (half_l, half_w, body_top))
    inset = 0.1
    glass_top = roof - 0.08
    add("body", (cabin[0], -half_w + inset, glass_top), (cabin[1], half_w - inset, roof))
    # The glass band is a little proud of the cabin so it is the first surface hit all round.
    add(
        "glass",
        (cabin[0] - 0.02, -half_w + inset - 0.02, body_top),
        (cabin[1] + 0.02, half_w - inset + 0.02, glass_top),
    )
    mid = 0.5 * (cabin[0] + cabin[1])
    add(
        "body",
        (mid - 0.06, -half_w + inset - 0.04, body_top),
        (mid + 0.06, half_w - inset + 0.04, glass_top),
    )
    for a in (half_l - 0.02, -half_l - 0.02):  # head and tail lights, 4 cm proud of the body
        for b in (-half_w + 0.25, half_w - 0.25):
            add("light", (a, b - 0.18, body_top - 0.25), (a + 0.04, b + 0.18, body_top - 0.1))
    axle = 0.36 * length if not van else 0.34 * length
    for a in (-axle, axle):
        for b in (-half_w + 0.12, half_w - 0.12):
            tyre_y = y + heading * b
            parts.append(
                (
                    "wheel",
                    cylinder(
                        (x + heading * a, tyre_y - 0.11, radius),
                        radius,
                        0.22,
                        axis="y",
                        sections=14,
                    ),
                )
            )
    return parts


def tree(
    rng: np.random.Generator, *, x: float, y: float, trunk_height: float, radius: float
) -> list[Part]:
    """A trunk (``trunk``) and one to three lumpy canopies (``canopy``)."""
    trunk_r = float(np.clip(0.08 * radius, 0.1, 0.35))
    parts: list[Part] = [
        ("trunk", cylinder((x, y, -0.1), trunk_r, trunk_height + radius * 0.6, sections=10))
    ]
    for k in range(int(rng.integers(1, 4))):
        r = radius * (1.0 if k == 0 else rng.uniform(0.5, 0.75))
        dx, dy = (0.0, 0.0) if k == 0 else tuple(rng.uniform(-0.6, 0.6, 2) * radius)
        dz = 0.0 if k == 0 else rng.uniform(0.0, 0.6) * radius
        parts.append(("canopy", canopy((x + dx, y + dy, trunk_height + r * 0.8 + dz), r, rng)))
    return parts


def building(
    rng: np.random.Generator,
    *,
    x0: float,
    x1: float,
    y_front: float,
    depth: float,
    side: float,
    floors: int,
    floor_height: float,
    window_width: float,
    window_spacing: float,
    pitched: bool,
) -> list[Part]:
    """A building from ``x0`` to ``x1`` whose facade plane is ``y = y_front``; ``side`` = +1 if it
    stands on the left of the road (facade faces -y), -1 on the right (facade faces +y).

    Parts: ``wall``, ``glass`` (windows, 3 cm proud of the facade), ``roof``, ``door``.
    """
    height = floors * floor_height
    y_back = y_front + side * depth
    lo = np.array([x0, min(y_front, y_back), -0.3])
    hi = np.array([x1, max(y_front, y_back), height])
    parts: list[Part] = [("wall", box(lo, hi))]
    if pitched:
        parts.append(
            (
                "roof",
                prism_roof(
                    np.array([x0 - 0.3, lo[1] - 0.3, height]),
                    np.array([x1 + 0.3, hi[1] + 0.3, height]),
                    rng.uniform(1.5, 3.0),
                ),
            )
        )
    else:
        parts.append(
            ("roof", box((x0 - 0.1, lo[1] - 0.1, height), (x1 + 0.1, hi[1] + 0.1, height + 0.3)))
        )
    length = x1 - x0
    n_windows = int(max(0, (length - 0.6) // window_spacing))
    if n_windows == 0:
        return parts
    margin = (length - n_windows * window_spacing) / 2
    width = min(window_width, window_spacing - 0.4)
    win_h = 0.55 * floor_height
    door_at = int(rng.integers(0, n_windows))
    for k in range(floors):
        z0 = k * floor_height + (0.9 if k > 0 else 0.6)
        for j in range(n_windows):
            xc = x0 + margin + (j + 0.5) * window_spacing
            y_a, y_b = y_front - 0.03, y_front + 0.03
            if k == 0 and j == door_at:
                parts.append(
                    (
                        "door",
                        box(
                            (xc - 0.55, min(y_a, y_b) - 0.01, 0.0),
                            (xc + 0.55, max(y_a, y_b) + 0.01, 2.2),
                        ),
                    )
                )
                continue
            top = min(z0 + win_h, (k + 1) * floor_height - 0.25)
            parts.append(("glass", box((xc - width / 2, y_a, z0), (xc + width / 2, y_b, top))))
    return parts


def street_light(*, x: float, y: float, height: float, toward: float) -> list[Part]:
    """A pole with an arm reaching ``toward`` (+1 = +y) over the road and a lamp head (``pole``)."""
    arm = 1.4
    y_end = y + toward * arm
    return [
        ("pole", cylinder((x, y, -0.05), 0.08, height + 0.05, sections=10)),
        ("pole", box((x - 0.05, min(y, y_end), height - 0.1), (x + 0.05, max(y, y_end), height))),
        (
            "lamp",
            box(
                (x - 0.25, min(y_end, y_end - toward * 0.5), height - 0.18),
                (x + 0.25, max(y_end, y_end - toward * 0.5), height - 0.05),
            ),
        ),
    ]


def sign_post(rng: np.random.Generator, *, x: float, y: float) -> list[Part]:
    """A post (``pole``) with a square or round plate (``sign``) facing -x (oncoming ego)."""
    top = rng.uniform(2.2, 2.8)
    size = rng.uniform(0.5, 0.8)
    parts: list[Part] = [("pole", cylinder((x, y, -0.05), 0.04, top + 0.05, sections=8))]
    if rng.random() < 0.5:
        parts.append(
            ("sign", box((x - 0.06, y - size / 2, top - size), (x - 0.03, y + size / 2, top)))
        )
    else:
        parts.append(
            ("sign", cylinder((x - 0.06, y, top - size / 2), size / 2, 0.03, axis="x", sections=16))
        )
    return parts


def fence(*, x0: float, x1: float, y: float, height: float, pickets: bool) -> list[Part]:
    """Posts every 2.5 m, two rails, and pickets every 0.2 m when ``pickets`` (``fence``)."""
    parts: list[Part] = []
    for xp in np.arange(x0, x1 + 1e-9, 2.5):
        parts.append(
            ("fence", box((xp - 0.05, y - 0.05, -0.05), (xp + 0.05, y + 0.05, height + 0.05)))
        )
    for z in (0.25 * height, 0.8 * height):
        parts.append(("fence", box((x0, y - 0.03, z), (x1, y + 0.03, z + 0.08))))
    if pickets:
        for xp in np.arange(x0 + 0.1, x1, 0.2):
            parts.append(
                ("fence", box((xp - 0.04, y - 0.015, 0.05), (xp + 0.04, y + 0.015, height - 0.05)))
            )
    return parts


def guard_rail(*, x0: float, x1: float, y: float) -> list[Part]:
    """A W-beam guard rail (as a beam 0.45–0.8 m high) on posts every 4 m (``rail``)."""
    parts: list[Part] = [("rail", box((x0, y - 0.04, 0.45), (x1, y + 0.04, 0.8)))]
    for xp in np.arange(x0 + 2.0, x1, 4.0):
        parts.append(("rail", box((xp - 0.06, y - 0.12, -0.05), (xp + 0.06, y - 0.04, 0.75))))
    return parts
