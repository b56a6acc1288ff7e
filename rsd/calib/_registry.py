"""The calibration registries use rsd's one registry type (:mod:`rsd._registry`)."""

from rsd._registry import Registry, UnknownNameError

__all__ = ["Registry", "UnknownNameError"]
