from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from rsd._validate import RsdInputError
from rsd.classes import SemanticClass
from rsd.teachers import OUTLIER_MODELS, select_outliers
from rsd.teachers.outliers import depth_edges, outlier_count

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
