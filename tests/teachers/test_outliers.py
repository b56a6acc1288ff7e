from __future__ import annotations

import hashlib

import numpy as np
import pytest
from scipy import ndimage

from rsd._validate import RsdInputError
from rsd.classes import SemanticClass
from rsd.teachers import OUTLIER_MODELS, select_outliers
from rsd.teachers.outliers import _nth_free, depth_edges, outlier_count

RATES = [0.0, 0.0137, 0.1, 0.5, 0.9]


@pytest.mark.parametrize("model", sorted(OUTLIER_MODELS))
@pytest.mark.parametrize("rate", RATES)
def test_outlier_count_is_exact_and_inside_the_population(
    small_street: tuple, model: str, rate: float
) -> None:  # type: ignore[type-arg]
    _, _, _, depths, labels = small_street
    pop = depths[0] > 0
    mask, _info = select_outliers(
        model,
        rate,
        pop,
        np.random.default_rng(7),
        depth=depths[0],
        semantics=labels[0],
        patch_radius=6,
    )
    assert mask.sum() == round(rate * pop.sum()) == outlier_count(rate, int(pop.sum()))
    assert not np.any(mask & ~pop)
    again, _ = select_outliers(
        model,
        rate,
        pop,
        np.random.default_rng(7),
        depth=depths[0],
        semantics=labels[0],
        patch_radius=6,
    )
    assert np.array_equal(mask, again)


def test_models_differ_in_where_they_put_outliers(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, labels = small_street
    pop = depths[0] > 0
    rng = np.random.default_rng
    uniform, _ = select_outliers("uniform", 0.1, pop, rng(0))
    patches, info = select_outliers("patches", 0.1, pop, rng(0), patch_radius=6)
    n_uniform = ndimage.label(uniform)[1]
    n_patches = ndimage.label(patches)[1]
    assert n_patches < 0.1 * n_uniform  # blobs, not isolated pixels
    assert info["patches"] >= n_patches
    half_the_cars = 0.5 * np.count_nonzero(pop & (labels[0] == SemanticClass.VEHICLE)) / pop.sum()
    semantic, sinfo = select_outliers(
        "semantic", half_the_cars, pop, rng(0), semantics=labels[0], classes=("vehicle",)
    )
    assert np.all(labels[0][semantic] == SemanticClass.VEHICLE) and sinfo["shortfall"] == 0
    edges, _ = select_outliers("edges", 0.05, pop, rng(0), depth=depths[0])
    near_edge = ndimage.binary_dilation(depth_edges(depths[0]), iterations=2)
    assert np.mean(near_edge[edges]) > 0.99
    assert np.mean(near_edge[uniform]) < 0.5


def test_semantic_shortfall_is_filled_uniformly(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, labels = small_street
    pop = depths[0] > 0
    mask, info = select_outliers(
        "semantic", 0.8, pop, np.random.default_rng(1), semantics=labels[0], classes=("pole",)
    )
    assert mask.sum() == round(0.8 * pop.sum())
    assert info["shortfall"] == mask.sum() - info["candidates"] > 0


def test_bad_inputs() -> None:
    pop = np.ones((10, 10), bool)
    with pytest.raises(RsdInputError, match="semantics"):
        select_outliers("semantic", 0.1, pop, np.random.default_rng(0))
    with pytest.raises(RsdInputError, match="depth"):
        select_outliers("edges", 0.1, pop, np.random.default_rng(0))
    with pytest.raises(RsdInputError, match="uniform"):
        select_outliers("salt", 0.1, pop, np.random.default_rng(0))
    with pytest.raises(RsdInputError, match="rate"):
        select_outliers("uniform", 0.95, pop, np.random.default_rng(0))


@pytest.mark.parametrize("seed", range(6))
def test_nth_free_pixel_from_row_counts_is_the_raster_scan(seed: int) -> None:
    rng = np.random.default_rng(seed)
    free = rng.random((13, 17)) > rng.uniform(0.1, 0.9)
    free[rng.integers(13)] = False  # an empty row
    flat = np.flatnonzero(free)
    counts = free.sum(axis=1)
    assert [_nth_free(free, counts, n) for n in range(len(flat))] == [
        divmod(int(i), 17) for i in flat
    ]


# The patch model's masks (sha256 of the packed bits, patch count) as the model gave them when it
# scanned every free pixel for each patch centre (rsd 47aa948), before its centres came from
# per-row counts (_nth_free): the same generator draws, so the same pixels.
PATCH_MASKS = {
    (0, 0.05): (7, "58c52cb712f76de0"), (0, 0.4): (56, "431c10b7f34cb2a2"),
    (0, 0.9): (181, "cd33699731c28de5"), (1, 0.05): (6, "764591da65adbdf8"),
    (1, 0.4): (58, "73a590ef328aacdc"), (1, 0.9): (173, "fc687bf0a87686e4"),
    (2, 0.05): (6, "ebe3bc34c84d2cb4"), (2, 0.4): (60, "7c8da5c7458adbba"),
    (2, 0.9): (187, "75ea70b2f6427a9a"),
}  # fmt: skip


@pytest.mark.parametrize(("seed", "rate"), sorted(PATCH_MASKS))
def test_patch_masks_are_those_of_the_scanning_model(seed: int, rate: float) -> None:
    pop = np.random.default_rng(100 + seed).random((47, 93)) > 0.25
    pop[:5] = False  # an empty band (sky); rows fill up as patches land
    mask, info = select_outliers("patches", rate, pop, np.random.default_rng(seed), patch_radius=3)
    digest = hashlib.sha256(np.packbits(mask).tobytes()).hexdigest()[:16]
    assert (info["patches"], digest) == PATCH_MASKS[(seed, rate)]
