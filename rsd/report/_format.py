"""Names, orders and number formats shared by the report's tables and figures."""

from __future__ import annotations

import math
from collections.abc import Iterable

from rsd.results.names import BAND_PREFIX, BIN_PREFIX, distance_edges

__all__ = [
    "DEFAULT_METRICS",
    "GT_LABELS",
    "HIGHER_IS_BETTER",
    "KNOWN_METRICS",
    "METRIC_LABELS",
    "better",
    "fmt",
    "fmt_change",
    "fmt_rate",
    "gt_label",
    "gt_order",
    "method_order",
    "metric_label",
    "region_sort_key",
    "space_order",
]

METRIC_LABELS: dict[str, str] = {
    "d1": "δ1 ↑",
    "d2": "δ2 ↑",
    "d3": "δ3 ↑",
    "abs_rel": "AbsRel ↓",
    "sq_rel": "SqRel ↓",
    "rmse": "RMSE ↓",
    "rmse_log": "RMSE log ↓",
    "log10": "log10 ↓",
    "silog": "SILog ↓",
}
KNOWN_METRICS: tuple[str, ...] = tuple(METRIC_LABELS)
DEFAULT_METRICS: tuple[str, ...] = ("d1", "d2", "d3", "abs_rel", "rmse", "rmse_log")
HIGHER_IS_BETTER = frozenset({"d1", "d2", "d3"})

GT_LABELS: dict[str, str] = {
    "exact": "exact depth",
    "lidar_raw": "LiDAR (raw)",
    "lidar_annotated": "LiDAR (annotated)",
}

# The paper's order first (Table 2), then anything else alphabetically.
_METHOD_ORDER = ("baseline", "mse", "masked_mse", "ransac", "masked_ransac")
_SPACE_ORDER = ("depth", "disparity", "-")
_GT_ORDER = ("exact", "lidar_annotated", "lidar_raw")


def metric_label(metric: str) -> str:
    return METRIC_LABELS.get(metric, metric)


def gt_label(gt: str) -> str:
    return GT_LABELS.get(gt, gt)


def _ordered(values: Iterable[str], first: tuple[str, ...]) -> list[str]:
    vals = set(values)
    return [v for v in first if v in vals] + sorted(vals - set(first))


def method_order(methods: Iterable[str]) -> list[str]:
    return _ordered(methods, _METHOD_ORDER)


def space_order(spaces: Iterable[str]) -> list[str]:
    return _ordered(spaces, _SPACE_ORDER)


def gt_order(gts: Iterable[str]) -> list[str]:
    return _ordered(gts, _GT_ORDER)


def region_sort_key(region: str) -> tuple[int, float, str]:
    """Bands ``band:lo-hi`` (and curve bins ``bin:lo-hi``) sort by their lower edge; everything
    else by name."""
    if region.startswith((BAND_PREFIX, BIN_PREFIX)):
        edges = distance_edges(region)
        return (1, math.inf if edges is None else edges[0], region)
    return (0, 0.0, region)


def better(metric: str, a: float, b: float) -> bool:
    """Whether value ``a`` of ``metric`` is strictly better than ``b``."""
    return a > b if metric in HIGHER_IS_BETTER else a < b


def fmt(value: float | None, digits: int = 3) -> str:
    """A number as the tables show it (3 decimals, as the paper's tables); '–' when undefined."""
    if value is None or not math.isfinite(value):
        return "–"
    text = f"{value:.{digits}f}"
    return "0." + "0" * digits if text == "-0." + "0" * digits else text


def fmt_change(value: float, reference: float) -> str:
    """Relative change ``(value − reference) / reference`` in per cent, signed."""
    if reference == 0 or not math.isfinite(reference):
        return "–"
    pct = 100.0 * (value - reference) / abs(reference)
    return f"{pct:+.1f} %"


def fmt_rate(rate: float) -> str:
    """An outlier rate (fraction) as per cent."""
    return f"{100.0 * rate:g} %"
