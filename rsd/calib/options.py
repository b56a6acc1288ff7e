"""Calibration options: one frozen, validated :class:`CalibrationOptions` that owns every default.

Both engines (:func:`rsd.calib.calibrate` in numpy, :func:`rsd.calib.torch.calibrate_batch`),
the benchmark suites (``[calibration] params``) and the ``rsd calibrate`` CLI read their defaults
and their validation from here:

=====================  =====================  ===============================================
option                 default                meaning
=====================  =====================  ===============================================
``method``             ``"masked_ransac"``    a name in :data:`rsd.calib.METHODS`
``space``              ``"disparity"``        the fit space (:data:`rsd.calib.SPACES`)
``fit_region``         ``"uncapped"``         pixels a fit may use (:data:`rsd.calib.FIT_REGIONS`)
``seed``               0                      randomness of the sampling estimators
``metric_cap``         80.0                   the metric teacher's maximum depth, metres
``clip_to_cap``        true                   calibrated depths above the cap become the cap
``threshold``          (the space's)          inlier threshold in the space's unit; 0.1 m / 0.1 1/m
``low``, ``high``      10, 90                 percentiles of the ``percentile`` support
``restrict_to_valid``  false                  output 0 where the fit inputs were invalid
estimator options      :class:`FitConfig`     ``iterations`` (1000), ``sample_size`` (50),
                                              ``schedule``, ``local_iterations``, ``huber_k``, ...
=====================  =====================  ===============================================

:meth:`CalibrationOptions.from_mapping` builds options from a flat mapping (a TOML table, keyword
arguments); the estimator options go into :attr:`CalibrationOptions.fit`. Every error names the
source file, the table and the key; an unknown key is an error with a "did you mean".
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rsd._options import build_options, field_types
from rsd._validate import RsdInputError, check_range
from rsd.calib.estimators import FitConfig
from rsd.calib.methods import METHODS
from rsd.calib.regions import DEFAULT_FIT_REGION, DEFAULT_METRIC_CAP, FIT_REGIONS
from rsd.calib.spaces import DEFAULT_SPACE, SPACES
from rsd.calib.support import DEFAULT_PERCENTILES, check_percentiles

__all__ = ["DEFAULT_METHOD", "CalibrationOptions"]

#: The calibration method when none is given: the paper's best.
DEFAULT_METHOD = "masked_ransac"

#: Options a suite's ``[calibration] params`` may not set: each task sets them.
PER_TASK = ("method", "space", "fit_region", "seed")


@dataclass(frozen=True)
class CalibrationOptions:
    """Everything a calibration takes besides its arrays (see the module docstring).

    Attributes
    ----------
    method : str
        A name in :data:`rsd.calib.METHODS`.
    space : str
        A name in :data:`rsd.calib.SPACES`: ``"depth"`` or ``"disparity"``.
    fit_region : str
        A name in :data:`rsd.calib.FIT_REGIONS`: ``"all"``, ``"uncapped"`` or ``"eval"``.
    seed : int or numpy.random.Generator or None
        Seed (>= 0; ``None`` means 0) or generator of the sampling estimators.
    metric_cap : float
        The metric teacher's maximum depth, metres (> 0).
    clip_to_cap : bool
        Calibrated depths above ``metric_cap`` become ``metric_cap``.
    threshold : float or None
        Inlier threshold in the space's unit (> 0); ``None`` is the space's default
        (:attr:`rsd.calib.FitSpace.default_threshold`), see :attr:`inlier_threshold`.
    low, high : float
        Percentiles in [0, 100], ``low <= high``, of the ``percentile`` support.
    restrict_to_valid : bool
        Output 0 wherever the fit inputs were invalid.
    fit : FitConfig
        The estimator options (its ``threshold`` is replaced by :attr:`inlier_threshold`).
    """

    method: str = DEFAULT_METHOD
    space: str = DEFAULT_SPACE
    fit_region: str = DEFAULT_FIT_REGION
    seed: int | np.random.Generator | None = 0
    metric_cap: float = DEFAULT_METRIC_CAP
    clip_to_cap: bool = True
    threshold: float | None = None
    low: float = DEFAULT_PERCENTILES[0]
    high: float = DEFAULT_PERCENTILES[1]
    restrict_to_valid: bool = False
    fit: FitConfig = field(default_factory=FitConfig)

    def __post_init__(self) -> None:
        METHODS.check(self.method, where="method: ")
        SPACES.check(self.space, where="space: ")
        FIT_REGIONS.check(self.fit_region, where="fit_region: ")
        seed = self.seed
        if not isinstance(seed, np.random.Generator) and seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
                raise RsdInputError(
                    f"seed: expected an int or numpy.random.Generator, got {seed!r}"
                )
            check_range(seed, name="seed", low=0)
        check_range(self.metric_cap, name="metric_cap", low=0.0, low_open=True)
        if self.threshold is not None:
            check_range(self.threshold, name="threshold", low=0.0, low_open=True)
        check_percentiles(self.low, self.high)
        for name in ("clip_to_cap", "restrict_to_valid"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise RsdInputError(f"{name}: expected a bool, got {getattr(self, name)!r}")
        if not isinstance(self.fit, FitConfig):
            raise RsdInputError(f"fit: expected a FitConfig, got {type(self.fit).__name__}")
        self.fit.validated()

    # -- derived ---------------------------------------------------------------------------------
    @property
    def inlier_threshold(self) -> float:
        """``threshold``, or the space's default threshold when it is ``None``."""
        return (
            SPACES[self.space].default_threshold
            if self.threshold is None
            else float(self.threshold)
        )

    @property
    def fit_config(self) -> FitConfig:
        """The estimator options with the resolved :attr:`inlier_threshold`."""
        return dataclasses.replace(self.fit, threshold=self.inlier_threshold)

    # -- building ----------------------------------------------------------------------------------
    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The flat keys :meth:`from_mapping` reads: the options' own and the estimator options."""
        return tuple(_flat_types())

    @classmethod
    def from_mapping(
        cls,
        values: Mapping[str, Any],
        *,
        source: str | None = None,
        table: str | None = None,
        base: CalibrationOptions | None = None,
        exclude: tuple[str, ...] = (),
    ) -> CalibrationOptions:
        """Options from a flat mapping: the fields above plus the :class:`FitConfig` fields.

        Parameters
        ----------
        values : mapping of str to value
            E.g. a suite's ``[calibration] params`` table or :func:`calibrate`'s keywords.
        source : str, optional
            The file the values came from (``"bench/x.toml"``), for the messages.
        table : str, optional
            The table they came from (``"calibration.params"``), for the messages.
        base : CalibrationOptions, optional
            Options the values override (default: the defaults).
        exclude : tuple of str
            Keys ``values`` may not set (they are unknown here).

        Raises
        ------
        RsdInputError
            An unknown key (with a "did you mean"), a value of the wrong type or out of range;
            the message names ``source``, ``table`` and the key.
        """
        types_of = {k: v for k, v in _flat_types().items() if k not in exclude}
        start = base if base is not None else _DEFAULTS
        return build_options(
            lambda **kw: start.updated(**kw), values, types_of=types_of, source=source, table=table,
            what="calibration option",
        )  # fmt: skip

    @classmethod
    def resolve(
        cls, options: CalibrationOptions | None, overrides: Mapping[str, Any]
    ) -> CalibrationOptions:
        """``options`` (default: the defaults) with keyword ``overrides``: what the engines take."""
        start = options if options is not None else _DEFAULTS
        if not overrides:
            return start
        # Per-frame callers pass the same keywords again and again: the validated result is
        # cached by value *and type* (so ``clip_to_cap=1`` never reuses ``clip_to_cap=True``).
        key = (start, tuple(sorted((k, type(v), v) for k, v in overrides.items())))
        try:
            hash(key)
        except TypeError:  # a list value (a TOML schedule): validate every time
            return cls.from_mapping(overrides, base=start)
        return _resolve_cached(key)

    def updated(self, **overrides: Any) -> CalibrationOptions:
        """A copy with flat ``overrides`` (estimator options go into :attr:`fit`), validated."""
        fit_keys = _FIT_KEYS.intersection(overrides)
        fit = self.fit
        if fit_keys:
            fit_values = {k: overrides.pop(k) for k in fit_keys}
            if "schedule" in fit_values:
                fit_values["schedule"] = _schedule(fit_values["schedule"])
            fit = dataclasses.replace(fit, **fit_values)
        return dataclasses.replace(self, fit=fit, **overrides)

    def to_dict(self) -> dict[str, Any]:
        """The flat, JSON-ready options (``from_mapping(o.to_dict()) == o`` for an int seed)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "fit"}
        fit = dataclasses.asdict(self.fit)
        fit.pop("threshold")
        fit["schedule"] = [list(s) for s in self.fit.schedule]
        return {**out, **fit}


def _schedule(value: Any) -> tuple[tuple[int, int], ...]:
    try:
        return tuple((int(m), int(k)) for m, k in value)
    except (TypeError, ValueError):
        raise RsdInputError(f"schedule: expected pairs [m, keep] of ints, got {value!r}") from None


_FIT_KEYS = frozenset(f.name for f in dataclasses.fields(FitConfig)) - {"threshold"}


@functools.cache
def _flat_types() -> dict[str, Any]:
    own = {k: v for k, v in field_types(CalibrationOptions).items() if k != "fit"}
    fit = {k: v for k, v in field_types(FitConfig).items() if k in _FIT_KEYS}
    return {**own, **fit}


_DEFAULTS = CalibrationOptions()


@functools.lru_cache(maxsize=256)
def _resolve_cached(
    key: tuple[CalibrationOptions, tuple[tuple[str, type, Any], ...]],
) -> CalibrationOptions:
    start, items = key
    return CalibrationOptions.from_mapping({k: v for k, _, v in items}, base=start)
