"""The names the results store's producers and readers agree on.

One place for what the bench runner writes and the report reads besides the table layout of
``schema.sql``: the store's file name and schema version, the stage order, the formats of the
frame and student ids, the region names of ``metrics.region`` and the datasets a row can belong
to. Nothing here imports the rest of
rsd beyond :mod:`rsd._validate`.
"""

from __future__ import annotations

from rsd._validate import check_choice

__all__ = [
    "BAND_PREFIX",
    "BIN_PREFIX",
    "CURVE_METRIC",
    "DATASETS",
    "LOCK_NAME",
    "REPORT_STAGE",
    "SCHEMA_VERSION",
    "STAGES",
    "STORE_NAME",
    "distance_edges",
    "distance_region",
    "frame_id",
    "student_id",
    "table_order",
]

#: The store's file inside a results directory.
STORE_NAME = "results.sqlite"
#: The run lock's file inside a results directory.
LOCK_NAME = ".lock"
#: Written to ``meta.schema_version``; a store of another version is refused (use a new directory).
#: 2: fit_region in calibrations and metrics, scale_error. 3: ``students.dataset``. 4: ``metrics``
#: is a WITHOUT ROWID table (its primary key is the table: 43 % smaller than a table plus a key index).
SCHEMA_VERSION = "4"

#: Row order of a whole-table dump: insertion order, or the primary key of a WITHOUT ROWID table.
TABLE_ORDER: dict[str, str] = {
    "metrics": "frame_id, subject, method, space, fit_region, outlier_model, outlier_rate, gt, region, metric",
}


def table_order(table: str) -> str:
    """The ``ORDER BY`` of a whole-table dump of ``table`` (:data:`TABLE_ORDER`, else ``rowid``)."""
    return TABLE_ORDER.get(table, "rowid")


#: The stage whose task writes no result row and runs again on every run (the report).
REPORT_STAGE = "report"

#: The bench stages, in run order (``tasks.stage``; tables and summaries list stages so).
STAGES: tuple[str, ...] = (
    "render",
    "sensors",
    "teachers",
    "pseudo_labels",
    "evaluation",
    "student",
    REPORT_STAGE,
)

#: Datasets of ``frames.dataset`` and ``students.dataset``: rendered frames or real KITTI frames.
DATASETS: tuple[str, ...] = ("synthetic", "kitti")


#: ``metrics.region`` of a distance band of the suite's ``evaluation.bands`` (every metric):
#: ``band:<lo>-<hi>``, metres of ground-truth depth.
BAND_PREFIX = "band:"
#: ``metrics.region`` of a bin of the error-vs-distance curve (``evaluation.curve_bin_m``;
#: abs_rel only): ``bin:<lo>-<hi>``. The other regions are ``all``, ``clean`` and ``class:<name>``.
BIN_PREFIX = "bin:"
#: The one metric of the ``bin:`` rows (one metric bounds the row count).
CURVE_METRIC = "abs_rel"


def distance_region(prefix: str, lo: float, hi: float) -> str:
    """The region name of ground-truth depths in ``[lo, hi)`` m (:data:`BAND_PREFIX` or
    :data:`BIN_PREFIX`).

    >>> distance_region(BIN_PREFIX, 2.0, 4.0)
    'bin:2-4'
    """
    return f"{prefix}{lo:g}-{hi:g}"


def distance_edges(region: str) -> tuple[float, float] | None:
    """``(lo, hi)`` in metres of a :func:`distance_region` name, None for any other region.

    >>> distance_edges("band:10-20"), distance_edges("class:road")
    ((10.0, 20.0), None)
    """
    if not region.startswith((BAND_PREFIX, BIN_PREFIX)):
        return None
    try:
        lo, hi = region.split(":", 1)[1].split("-", 1)
        return float(lo), float(hi)
    except ValueError:
        return None


def frame_id(recipe: str, seed: int, index: int) -> str:
    """The store's id of a rendered frame: ``'<recipe>/s<seed>/f<index:06d>'``.

    A KITTI frame's id is its dataset name (:attr:`rsd.datasets.kitti.KittiFrame.name`).

    >>> frame_id("urban", 3, 12)
    'urban/s3/f000012'
    """
    return f"{recipe}/s{seed}/f{int(index):06d}"


def student_id(label_source: str, space: str, preset: str, *, dataset: str = "synthetic") -> str:
    """The store's id of a trained student: ``'<label source>/<space>/<preset>'``.

    A student trained on KITTI frames gets the ``kitti:`` prefix, so that it and the synthetic
    student of the same settings have distinct ids; which dataset a student belongs to is read
    from ``students.dataset``, never parsed from the id.

    >>> student_id("masked_ransac", "disparity", "tiny", dataset="kitti")
    'kitti:masked_ransac/disparity/tiny'
    """
    check_choice(dataset, DATASETS, name="dataset")
    prefix = "" if dataset == "synthetic" else f"{dataset}:"
    return f"{prefix}{label_source}/{space}/{preset}"
