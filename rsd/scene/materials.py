"""Materials and their procedural textures (numpy images, generated in memory, deterministic).

A :class:`Material` names a BSDF kind, a base colour and a texture pattern; the renderer turns it
into a Mitsuba BSDF with ``mi.Bitmap(texture_image(material))``. Textures tile in world metres
(``texture_scale`` metres per tile) through the box-projected UVs of :mod:`rsd.scene.scene`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

__all__ = ["MATERIAL_KINDS", "TEXTURE_PATTERNS", "Material", "texture_image"]

#: BSDF kinds: "diffuse" (textured Lambertian), "plastic" (car paint, signs), "metal" (poles,
#: rails), "glass" (thin dielectric windows).
MATERIAL_KINDS = ("diffuse", "plastic", "metal", "glass")

_TEX = 128  # texture side, pixels: enough detail at road distances, cheap to build and sample


@dataclass(frozen=True)
class Material:
    """A surface material.

    Attributes
    ----------
    name : str
        Unique within a scene; objects sharing it share one BSDF.
    kind : str
        One of :data:`MATERIAL_KINDS`.
    color : tuple of 3 float
        Linear RGB base reflectance in [0, 1] (multiplies the texture).
    pattern : str
        Texture pattern (:data:`TEXTURE_PATTERNS`), ``"flat"`` for none.
    texture_seed : int
        Seed of the pattern's noise.
    texture_scale : float
        Metres per texture tile.
    wear : float
        Pattern contrast in [0, 1].
    roughness : float
        Roughness of plastic/metal kinds.
    """

    name: str
    kind: str = "diffuse"
    color: tuple[float, float, float] = (0.5, 0.5, 0.5)
    pattern: str = "flat"
    texture_seed: int = 0
    texture_scale: float = 4.0
    wear: float = 0.5
    roughness: float = 0.3

    @property
    def albedo(self) -> float:
        """Mean diffuse reflectance (a LiDAR intensity proxy) in [0, 1]."""
        if self.kind == "glass":
            return 0.05
        if self.pattern == "flat":
            return float(np.mean(self.color))
        return float(np.mean(texture_image(self)))


def _value_noise(rng: np.random.Generator, size: int, cells: int) -> NDArray[np.float64]:
    """Tileable smooth noise in [0, 1]: a random lattice of ``cells``² bilinearly smoothed."""
    lattice = rng.random((cells, cells))
    t = np.arange(size) * cells / size
    i0 = np.floor(t).astype(int)
    f = t - i0
    f = f * f * (3 - 2 * f)
    i1 = (i0 + 1) % cells
    rows = lattice[i0][:, i0] * (1 - f)[None, :] + lattice[i0][:, i1] * f[None, :]
    rows1 = lattice[i1][:, i0] * (1 - f)[None, :] + lattice[i1][:, i1] * f[None, :]
    return rows * (1 - f)[:, None] + rows1 * f[:, None]


def _fractal(rng: np.random.Generator, size: int, octaves: tuple[int, ...]) -> NDArray[np.float64]:
    total = np.zeros((size, size))
    weight = 0.0
    for k, cells in enumerate(octaves):
        w = 0.5**k
        total += w * _value_noise(rng, size, cells)
        weight += w
    return total / weight


def _asphalt(rng: np.random.Generator, wear: float) -> NDArray[np.float64]:
    base = _fractal(rng, _TEX, (4, 16, 64))
    grit = rng.random((_TEX, _TEX))
    shade = 0.75 + 0.5 * wear * (base - 0.5) + 0.25 * (grit - 0.5)
    cracks = _value_noise(rng, _TEX, 8)
    shade = np.where(np.abs(cracks - 0.5) < 0.01 * wear, shade * 0.6, shade)
    return np.repeat(shade[..., None], 3, axis=2)


def _concrete(rng: np.random.Generator, wear: float) -> NDArray[np.float64]:
    shade = (
        0.85
        + 0.25 * wear * (_fractal(rng, _TEX, (8, 32)) - 0.5)
        + 0.08 * (rng.random((_TEX, _TEX)) - 0.5)
    )
    joint = np.zeros((_TEX, _TEX), dtype=bool)
    joint[:2, :] = True
    joint[:, :2] = True
    shade = np.where(joint, shade * 0.6, shade)
    return np.repeat(shade[..., None], 3, axis=2)


def _brick(rng: np.random.Generator, wear: float) -> NDArray[np.float64]:
    rows, per_row = 16, 4
    h = _TEX // rows
    w = _TEX // per_row
    img = np.empty((_TEX, _TEX))
    tones = 0.8 + 0.4 * wear * (rng.random((rows, per_row + 1)) - 0.5)
    for r in range(rows):
        shift = (w // 2) * (r % 2)
        cols = (np.arange(_TEX) + shift) // w
        img[r * h : (r + 1) * h, :] = tones[r, cols % (per_row + 1)][None, :]
        img[r * h : r * h + 1, :] = 0.55
        edge = ((np.arange(_TEX) + shift) % w) == 0
        img[r * h : (r + 1) * h, edge] = 0.55
    img += 0.1 * (_fractal(rng, _TEX, (16, 64)) - 0.5)
    return np.repeat(img[..., None], 3, axis=2)


def _plaster(rng: np.random.Generator, wear: float) -> NDArray[np.float64]:
    shade = 0.9 + 0.3 * wear * (_fractal(rng, _TEX, (4, 16, 64)) - 0.5)
    band = (np.arange(_TEX) % (_TEX // 2)) < 2  # a floor-line groove
    shade[band, :] *= 0.8
    return np.repeat(shade[..., None], 3, axis=2)


def _foliage(rng: np.random.Generator, wear: float) -> NDArray[np.float64]:
    blobs = _fractal(rng, _TEX, (8, 32, 64))
    leaves = rng.random((_TEX, _TEX)) ** 2
    shade = 0.55 + 0.7 * (blobs - 0.5) + 0.35 * leaves
    tint = np.stack([shade * (0.9 + 0.2 * wear * blobs), shade, shade * 0.8], axis=2)
    return np.asarray(tint)


def _grass(rng: np.random.Generator, wear: float) -> NDArray[np.float64]:
    patches = _fractal(rng, _TEX, (2, 8, 32))
    blades = rng.random((_TEX, _TEX))
    shade = 0.7 + 0.5 * (patches - 0.5) + 0.25 * (blades - 0.5)
    dry = np.clip((patches - 0.55) * 3 * wear, 0, 1)
    return np.stack([shade * (1 + 0.6 * dry), shade, shade * (1 - 0.3 * dry)], axis=2)


def _bark(rng: np.random.Generator, wear: float) -> NDArray[np.float64]:
    streaks = _value_noise(rng, _TEX, 32)[:, :1].repeat(_TEX, axis=1).T
    shade = 0.7 + 0.5 * (streaks - 0.5) + 0.2 * (_fractal(rng, _TEX, (16, 64)) - 0.5)
    return np.repeat(shade[..., None], 3, axis=2)


def _flat(rng: np.random.Generator, wear: float) -> NDArray[np.float64]:
    return np.ones((4, 4, 3))


TEXTURE_PATTERNS: dict[str, Callable[[np.random.Generator, float], NDArray[np.float64]]] = {
    "flat": _flat,
    "asphalt": _asphalt,
    "concrete": _concrete,
    "brick": _brick,
    "plaster": _plaster,
    "foliage": _foliage,
    "grass": _grass,
    "bark": _bark,
}


@lru_cache(maxsize=256)
def texture_image(material: Material) -> NDArray[np.float32]:
    """The material's linear-RGB texture (base colour × pattern), clipped to [0, 1].

    Returns
    -------
    image : ndarray of shape (S, S, 3), float32
        Tileable; the same material always gives the same bytes.
    """
    rng = np.random.default_rng(material.texture_seed)
    pattern = TEXTURE_PATTERNS[material.pattern](rng, material.wear)
    image = np.clip(pattern * np.asarray(material.color)[None, None, :], 0.0, 1.0).astype(
        np.float32
    )
    image.setflags(write=False)
    return image
