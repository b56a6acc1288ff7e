from __future__ import annotations

import pytest

from tests.factories import street_frames


@pytest.fixture(scope="session")
def small_street() -> tuple:  # type: ignore[type-arg]
    """Two 414x125 frames of the synthetic street: (camera, caster, poses, depths, semantics)."""
    return street_frames(2, seed=3, width=414, height=125)
