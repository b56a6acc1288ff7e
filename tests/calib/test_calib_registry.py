"""Registries: lookup, listing, unknown names list the known ones."""

from __future__ import annotations

import pytest

from rsd._validate import RsdInputError
from rsd.calib import ESTIMATORS, METHODS, SPACES, SUPPORTS, Method, Registry, UnknownNameError

PAPER = ("baseline", "mse", "masked_mse", "ransac", "masked_ransac")


def test_methods_hold_the_papers_five_and_ours() -> None:
    for name in PAPER:
        assert METHODS[name].paper
    ours = [m for m in METHODS.values() if not m.paper]
    assert {m.estimator for m in ours} >= {"msac", "lo_ransac", "huber", "theil_sen"}
    assert METHODS["mse"] == Method("mse", "lsq", "all", paper=True)
    assert METHODS["masked_ransac"].support == "percentile"
    assert METHODS["baseline"].estimator is None


def test_every_method_names_registered_parts() -> None:
    for m in METHODS.values():
        assert m.estimator is None or m.estimator in ESTIMATORS
        assert m.support is None or m.support in SUPPORTS


@pytest.mark.parametrize("registry", [METHODS, ESTIMATORS, SUPPORTS, SPACES])
def test_unknown_name_lists_known_names(registry: Registry) -> None:  # type: ignore[type-arg]
    with pytest.raises(UnknownNameError) as info:
        registry["no-such-name"]
    message = str(info.value)
    assert "no-such-name" in message
    for name in registry.names():
        assert name in message
    assert isinstance(info.value, RsdInputError) and isinstance(info.value, KeyError)


def test_registry_register_get_and_duplicates() -> None:
    reg: Registry[int] = Registry("thing")
    reg.register("a", 1)
    assert reg["a"] == 1 and "a" in reg and list(reg) == ["a"] and len(reg) == 1
    assert reg.get("b") is None  # Mapping.get works because lookups raise a KeyError subclass
    with pytest.raises(RsdInputError, match="already registered"):
        reg.register("a", 2)


def test_method_with_unknown_estimator_is_rejected() -> None:
    with pytest.raises(UnknownNameError, match="lsq"):
        Method("bad", "no-such-estimator", "all")
