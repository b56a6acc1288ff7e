"""Calibration methods: named estimator × support combinations, and the ``METHODS`` registry.

The paper's five methods (Sec. 3.2) plus rsd's robust variants:

====================  ============  ============  =====================================
method                estimator     support       origin
====================  ============  ============  =====================================
``baseline``          (none)        (none)        the paper: the metric teacher unchanged
``mse``               lsq           all           the paper
``masked_mse``        lsq           percentile    the paper
``ransac``            ransac        all           the paper
``masked_ransac``     ransac        percentile    the paper (its best)
``msac``              msac          all           rsd
``masked_msac``       msac          percentile    rsd
``lo_ransac``         lo_ransac     all           rsd
``masked_lo_ransac``  lo_ransac     percentile    rsd
``huber``             huber         all           rsd
``masked_huber``      huber         percentile    rsd
``theil_sen``         theil_sen     all           rsd
``masked_theil_sen``  theil_sen     percentile    rsd
====================  ============  ============  =====================================

A new method is ``METHODS.register(name, Method(name, estimator, support))`` over registered
estimator and support names.
"""

from __future__ import annotations

from dataclasses import dataclass

from rsd.calib._registry import Registry
from rsd.calib.estimators import ESTIMATORS
from rsd.calib.support import SUPPORTS

__all__ = ["METHODS", "Method", "seed_family"]


@dataclass(frozen=True)
class Method:
    """A calibration method.

    Attributes
    ----------
    name : str
    estimator : str or None
        Name in ``ESTIMATORS``; ``None`` for ``baseline`` (no calibration).
    support : str or None
        Name in ``SUPPORTS``; ``None`` for ``baseline``.
    paper : bool
        One of the five methods of the paper.
    """

    name: str
    estimator: str | None
    support: str | None
    paper: bool = False

    def __post_init__(self) -> None:
        if self.estimator is not None:
            ESTIMATORS[self.estimator]  # an unknown name raises, listing the known ones
        if self.support is not None:
            SUPPORTS[self.support]


#: Registry of calibration methods by name.
METHODS: Registry[Method] = Registry("method")
METHODS.register("baseline", Method("baseline", None, None, paper=True))
METHODS.register("mse", Method("mse", "lsq", "all", paper=True))
METHODS.register("masked_mse", Method("masked_mse", "lsq", "percentile", paper=True))
METHODS.register("ransac", Method("ransac", "ransac", "all", paper=True))
METHODS.register("masked_ransac", Method("masked_ransac", "ransac", "percentile", paper=True))
for _est in ("msac", "lo_ransac", "huber", "theil_sen"):
    METHODS.register(_est, Method(_est, _est, "all"))
    METHODS.register(f"masked_{_est}", Method(f"masked_{_est}", _est, "percentile"))


def seed_family(name: str) -> str:
    """The method whose seed a benchmark gives a fit of method ``name``: for a consensus method
    (``ransac``, ``msac``, ``lo_ransac`` and their ``masked_`` forms) the paper RANSAC of the same
    support, for any other method ``name`` itself.

    Consensus methods of one support then draw the same hypotheses on a frame (common random
    numbers): ``msac`` and ``lo_ransac`` differ from ``ransac`` by their scoring and their local
    rounds only, not by another draw, so their paired differences have less variance; and a
    :class:`~rsd.calib.FrameCalibrator` computes the shared hypotheses, and ``lo_ransac``'s
    starting fit, once.
    """
    method = METHODS[name]
    if method.estimator is None or not ESTIMATORS[method.estimator].consensus:
        return name
    for other in METHODS.names():
        m = METHODS[other]
        if m.estimator == "ransac" and m.support == method.support:
            return other
    return name
