"""The results store's reader: read-only access to ``RESULTS/results.sqlite``.

The schema is ``rsd/results/schema.sql``, the names around it :mod:`rsd.results.names`; the bench
runner writes the store through :mod:`rsd.results.writer`. The report reads it through this
module and never writes it: the database is opened through SQLite's
read-only URI (``file:...?mode=ro``), so a report built while a run is still going cannot disturb
it. A store written by an older runner may lack a table; a missing table reads as empty.

Whole tables for notebooks: :meth:`Results.to_pandas` (needs pandas) and :meth:`Results.to_arrow`
(needs pyarrow).

The row types it returns are in :mod:`rsd.results.rows` (re-exported here).

Long because: :class:`Results` is the report's whole read interface (every query it makes, each a
few lines of SQL), and splitting the class would split that contract.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import os
import pickle
import sqlite3
import zlib
from collections import defaultdict
from collections.abc import Iterable, Mapping
from functools import cached_property
from operator import itemgetter
from pathlib import Path
from types import TracebackType
from typing import Any

from rsd._validate import RsdInputError, check_choice
from rsd.results.names import REPORT_STAGE, SCHEMA_VERSION, STORE_NAME, table_order
from rsd.results.rows import CalibrationRow, RunInfo, SeriesKey, Setting, StudentRow

__all__ = [
    "STORE_NAME",
    "CalibrationRow",
    "Results",
    "RunInfo",
    "SeriesKey",
    "Setting",
    "StudentRow",
    "find_store",
    "open_results",
]


def find_store(results: str | Path) -> Path:
    """The store file of a results directory (or the file itself when given one).

    Raises
    ------
    RsdInputError
        When neither ``results`` nor ``results/results.sqlite`` is an existing file.
    """
    path = Path(results)
    candidate = path / STORE_NAME if path.is_dir() else path
    if not candidate.is_file():
        raise RsdInputError(
            f"{path}: expected a results directory holding {STORE_NAME} (written by "
            f"'rsd bench run') or the store file itself; found no such file"
        )
    return candidate


def _check_recognised(store: Path, conn: sqlite3.Connection, tables: frozenset[str]) -> None:
    """Refuse a file that is not an rsd results store: empty, unrelated, or without any run."""
    hint = "expected a results store written by 'rsd bench run'"
    if store.stat().st_size == 0:
        raise RsdInputError(f"{store}: empty file, {hint}")
    version = None
    if "meta" in tables:
        row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        version = None if row is None else row[0]
    if version is None or "runs" not in tables:
        raise RsdInputError(f"{store}: not an rsd results store (no schema version); {hint}")
    if version != SCHEMA_VERSION:
        raise RsdInputError(
            f"{store}: results store schema version {version}; this rsd reads version {SCHEMA_VERSION}"
        )
    if conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 0:
        raise RsdInputError(
            f"{store}: the results store holds no run yet; run 'rsd bench run' first"
        )


def _json(text: str | None) -> dict[str, Any]:
    if not text:
        return {}
    try:
        value = json.loads(text)
    except (TypeError, ValueError):
        return {}
    return value if isinstance(value, dict) else {}


class _MetricIndex:
    """The metric rows of a store as series, grouped by ``(dataset, subject, metric, region,
    outlier_model, outlier_rate)``.

    ``groups[group][key]`` is the series of one :class:`SeriesKey` (method, space, setting, ground
    truth, region, metric): its ``(frame_id, value)`` pairs in frame order, the value a float (None
    where the store holds NULL). The setting is part of the group so that a query for one setting
    reads only its series (the outlier sweep's report asks for one setting at a time, of 29).

    Built from ``rows`` of ``(series, rate, frame_id, value)``, where ``series`` is the key's text
    fields and the subject joined by :data:`_SEP` (SQLite joins them: Python handles four objects
    a row instead of ten, and one dictionary lookup).
    """

    def __init__(
        self, rows: Iterable[tuple[Any, ...]], datasets: Mapping[str, str] | None = None
    ) -> None:
        self.groups: dict[tuple[str, str, str, str, str, float], dict[SeriesKey, list[Any]]] = {}
        self.settings: dict[tuple[str, str], set[Setting]] = defaultdict(set)
        self.methods: dict[tuple[str, str], set[str]] = defaultdict(set)
        datasets = datasets or {}
        series: dict[tuple[str, float], list[tuple[str, float | None]]] = {}
        get = series.get
        frames: dict[str, str] = {}  # one object per frame id: pickled once, as back-references
        keep = frames.setdefault
        for joined, rate, frame, value in rows:  # the loop runs once per row: kept minimal
            pts = get((joined, rate))
            if pts is None:
                pts = series[(joined, rate)] = []
            pts.append((keep(frame, frame), value))
        for (joined, rate), pts in series.items():
            method, space, model, gt, region, metric, subject = joined.split(_SEP)
            rate = float(rate)
            key = SeriesKey(method, space, model, rate, gt, region, metric)
            pts.sort(
                key=itemgetter(0)
            )  # the store's order within a series (a scan gives it already)
            by_dataset: dict[str, list[tuple[str, float | None]]] = {}
            for pt in pts:  # frames absent from ``frames`` are synthetic
                by_dataset.setdefault(datasets.get(pt[0], "synthetic"), []).append(pt)
            for dataset, part in by_dataset.items():
                group = (dataset, subject, metric, region, model, rate)
                self.groups.setdefault(group, {})[key] = part
                self.settings[(dataset, subject)].add((model, rate))
                self.methods[(dataset, subject)].add(method)

    @property
    def pairs(self) -> set[tuple[str, str]]:
        """The ``(dataset, subject)`` pairs that have rows."""
        return set(self.settings)


#: Joins the text fields of a series key in the metric index's query (no name holds it).
_SEP = "\x1f"


def _series_key(item: tuple[SeriesKey, Any]) -> tuple[str, str, str, float, str, str, str]:
    """:class:`SeriesKey`'s order as a plain tuple (compared far faster than the dataclass)."""
    k = item[0]
    return (k.method, k.space, k.outlier_model, k.outlier_rate, k.gt, k.region, k.metric)


class Results:
    """A read-only view of one results store.

    Use as a context manager, or call :meth:`close`. Every query returns plain Python values
    sorted deterministically, so a report built twice from the same store is the same.
    """

    def __init__(
        self,
        store: Path,
        *,
        cache_dir: Path | None = None,
        metrics: Iterable[str] | None = None,
    ) -> None:
        self.path = store
        self.root = store.parent
        self.cache_dir = cache_dir
        #: The metrics :meth:`metric_series` may be asked for (None: all): the metric index holds
        #: only their rows, so :meth:`datasets`, :meth:`settings`, :meth:`methods` and
        #: :meth:`subjects` say what has rows of them (a report reads six of a suite's ten
        #: metrics; ``standard`` stores 5M values).
        self.metrics: frozenset[str] | None = None if metrics is None else frozenset(metrics)
        uri = store.resolve().as_uri() + "?mode=ro"
        try:
            self._conn = sqlite3.connect(uri, uri=True)
            names = self._conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
            self.tables: frozenset[str] = frozenset(r[0] for r in names)
        except sqlite3.DatabaseError as exc:
            raise RsdInputError(f"{store}: not a readable SQLite results store ({exc})") from exc
        try:
            _check_recognised(store, self._conn, self.tables)
        except BaseException:
            self._conn.close()
            raise

    # -- plumbing ---------------------------------------------------------------------------
    def __enter__(self) -> Results:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        self._conn.close()

    def _rows(self, table: str, sql: str, params: Iterable[Any] = ()) -> list[tuple[Any, ...]]:
        if table not in self.tables:
            return []
        return list(self._conn.execute(sql, tuple(params)))

    def has(self, table: str) -> bool:
        return table in self.tables

    @cached_property
    def headline_fit_region(self) -> str:
        """The fit region of the headline rows: the first ``[calibration] fit_regions`` of the last run."""
        runs = self.runs()
        regions = runs[-1].config.get("calibration", {}).get("fit_regions") if runs else None
        return str(regions[0]) if regions else "uncapped"

    def _method(self, table: str, alias: str) -> str:
        """SQL for the method as the report names it: ``masked_ransac`` in the headline fit
        region, ``masked_ransac [all]`` in another (``[eval]`` marks the ground-truth oracle)."""
        if "fit_region" not in self.columns(table):
            return f"{alias}.method"
        region = self.headline_fit_region.replace("'", "")
        return (
            f"CASE WHEN {alias}.fit_region IN ('-', '{region}') THEN {alias}.method "
            f"ELSE {alias}.method || ' [' || {alias}.fit_region || ']' END"
        )

    # -- facts about the run ----------------------------------------------------------------
    def meta(self) -> dict[str, str]:
        return dict(self._rows("meta", "SELECT key, value FROM meta ORDER BY key"))

    def runs(self) -> list[RunInfo]:
        rows = self._rows(
            "runs",
            "SELECT run_id, suite, suite_hash, command, config_json, env_json, started_at, "
            "finished_at, status FROM runs ORDER BY started_at, run_id",
        )
        return [
            RunInfo(r[0], r[1], r[2], r[3], _json(r[4]), _json(r[5]), r[6], r[7], r[8])
            for r in rows
        ]

    def columns(self, table: str) -> list[str]:
        """Column names of ``table`` (empty when the table is absent)."""
        if table not in self.tables:
            return []
        return [r[1] for r in self._conn.execute(f"PRAGMA table_info({table})")]

    def stage_timings(self) -> list[tuple[str, str, int, float, float | None, float | None]]:
        """``(run_id, stage, n_tasks, wall_s, task_s, cpu_s)`` rows; ``task_s`` (summed task wall
        time) and ``cpu_s`` (summed task CPU time) are None in stores that predate them."""
        have = self.columns("stage_timings")
        extra = ", ".join(c if c in have else "NULL" for c in ("task_s", "cpu_s"))
        return self._rows(
            "stage_timings",
            f"SELECT run_id, stage, n_tasks, wall_s, {extra} FROM stage_timings ORDER BY run_id, stage",
        )  # type: ignore[return-value]

    def task_counts(self) -> dict[tuple[str, str], int]:
        """Number of tasks per ``(stage, status)``."""
        rows = self._rows(
            "tasks",
            "SELECT stage, status, COUNT(*) FROM tasks GROUP BY stage, status ORDER BY 1, 2",
        )
        return {(r[0], r[1]): int(r[2]) for r in rows}

    def task_times(self) -> list[tuple[str, str, int, float]]:
        """``(run_id, stage, n_tasks, summed wall_s)`` from ``tasks``."""
        return self._rows(
            "tasks",
            "SELECT run_id, stage, COUNT(*), COALESCE(SUM(wall_s), 0) FROM tasks "
            "GROUP BY run_id, stage ORDER BY run_id, stage",
        )  # type: ignore[return-value]

    def failed_tasks(self) -> list[tuple[str, str, str | None]]:
        """``(stage, label, error)`` of every failed task."""
        return self._rows(
            "tasks",
            "SELECT stage, label, error FROM tasks WHERE status = 'failed' ORDER BY stage, label",
        )  # type: ignore[return-value]

    def frame_counts(self) -> dict[tuple[str, str], int]:
        """Number of frames per ``(dataset, split)``."""
        rows = self._rows(
            "frames",
            "SELECT dataset, split, COUNT(*) FROM frames GROUP BY dataset, split ORDER BY 1, 2",
        )
        return {(r[0], r[1]): int(r[2]) for r in rows}

    def datasets(self) -> list[str]:
        """Datasets that have metric rows (frames absent from ``frames`` count as synthetic)."""
        return sorted({dataset for dataset, _ in self._metric_index.pairs})

    # -- metrics ----------------------------------------------------------------------------
    @cached_property
    def _metric_index(self) -> _MetricIndex:
        """Every metric row, read once (one scan of the table instead of one per query).

        With a ``cache_dir``, the index is kept there for the next reader of the same store
        (:func:`_index_cache_key`: the metrics' count and value sum, the frames, the schema and
        the headline fit region), so a rebuilt report does not build it again.
        """
        if "metrics" not in self.tables:
            return _MetricIndex([], {})
        if self.cache_dir is None:
            return self._read_metric_index()
        key = _index_cache_key(self._conn, self.path, self.headline_fit_region, self.metrics)
        path = Path(self.cache_dir) / f"metric-index-{key}.pickle.z"
        try:
            index = pickle.loads(zlib.decompress(path.read_bytes()))
            if isinstance(index, _MetricIndex):
                return index
        except (OSError, zlib.error, pickle.UnpicklingError, EOFError, AttributeError, TypeError):
            pass  # absent, unreadable or from another rsd: rebuild it
        index = self._read_metric_index()
        _save_index(path, index)
        return index

    def _read_metric_index(self) -> _MetricIndex:
        datasets: dict[str, str] = {}
        if "frames" in self.tables:
            datasets = dict(
                self._conn.execute("SELECT frame_id, dataset FROM frames WHERE dataset IS NOT NULL")
            )
        joined = f" || char({ord(_SEP)}) || ".join(
            [self._method("metrics", "m"), "m.space", "m.outlier_model", "m.gt", "m.region",
             "m.metric", "m.subject"]
        )  # fmt: skip
        sql = f"SELECT {joined}, m.outlier_rate, m.frame_id, m.value FROM metrics m"
        if self.metrics is None:
            return _MetricIndex(self._conn.execute(sql), datasets)
        wanted = sorted(self.metrics)
        sql += f" WHERE m.metric IN ({', '.join('?' * len(wanted))})"
        return _MetricIndex(self._conn.execute(sql, wanted), datasets)

    def metric_series(
        self,
        *,
        subject: str,
        dataset: str,
        metrics: Iterable[str],
        region: str | None = "all",
        region_prefix: str | None = None,
        setting: Setting | None = None,
        gt: str | None = None,
    ) -> dict[SeriesKey, list[tuple[str, float | None]]]:
        """Per-frame values grouped by :class:`SeriesKey`: ``{key: [(frame_id, value), ...]}``,
        the keys in :class:`SeriesKey` order, the values in frame order.

        ``value`` is ``None`` where the store holds NULL (the metric was undefined on that
        frame, e.g. no valid pixel). Give ``region`` for one region, or ``region_prefix``
        (``"class:"``, ``"band:"``) with ``region=None`` for a family of regions.
        """
        names = set(metrics)
        if not names:
            return {}
        if self.metrics is not None and not names <= self.metrics:
            raise ValueError(
                f"metric_series: {sorted(names - self.metrics)} not among the metrics this "
                f"store was opened for, {sorted(self.metrics)}"
            )
        want = None if setting is None else (setting[0], float(setting[1]))
        picked: list[tuple[SeriesKey, list[tuple[str, float | None]]]] = []
        for (ds, subj, metric, reg, model, rate), series in self._metric_index.groups.items():
            if ds != dataset or subj != subject or metric not in names:
                continue
            if want is not None and (model, rate) != want:
                continue
            if region is not None and reg != region:
                continue
            if region_prefix is not None and not reg.startswith(region_prefix):
                continue
            picked.extend(item for item in series.items() if gt is None or item[0].gt == gt)
        picked.sort(key=_series_key)
        return {key: list(pts) for key, pts in picked}

    def settings(self, *, subject: str, dataset: str) -> list[Setting]:
        """Outlier settings with metric rows for ``subject``, sorted by model then rate."""
        return sorted(self._metric_index.settings.get((dataset, subject), ()))

    def methods(self, *, subject: str, dataset: str) -> list[str]:
        """Methods (label sources for students) with metric rows for ``subject``."""
        return sorted(self._metric_index.methods.get((dataset, subject), ()))

    def subjects(self) -> list[str]:
        return sorted({subject for _, subject in self._metric_index.pairs})

    # -- calibrations, students, artifacts --------------------------------------------------
    def calibrations(self, *, dataset: str | None = None) -> list[CalibrationRow]:
        cols = (
            f"c.frame_id, {self._method('calibrations', 'c')}, c.space, c.outlier_model, c.outlier_rate, "
            "c.status, c.scale, c.shift, c.true_scale, c.true_shift, c.inlier_fraction, c.error"
        )
        order = "ORDER BY 2, c.space, c.outlier_model, c.outlier_rate, c.frame_id"
        if dataset is not None and "frames" in self.tables:
            sql = (
                f"SELECT {cols} FROM calibrations c LEFT JOIN frames f ON f.frame_id = c.frame_id "
                f"WHERE COALESCE(f.dataset, 'synthetic') = ? {order}"
            )
            rows = self._rows("calibrations", sql, [dataset])
        else:
            rows = self._rows("calibrations", f"SELECT {cols} FROM calibrations c {order}")
        return [
            CalibrationRow(
                r[0], r[1], r[2], r[3], float(r[4]), r[5], r[6], r[7], r[8], r[9], r[10], r[11]
            )
            for r in rows
        ]

    def calibration_summary(self) -> dict[tuple[str, str], int]:
        """Number of calibrations per ``(method, status)``, all datasets."""
        rows = self._rows(
            "calibrations",
            "SELECT method, status, COUNT(*) FROM calibrations GROUP BY method, status ORDER BY 1, 2",
        )
        return {(r[0], r[1]): int(r[2]) for r in rows}

    def students(self, *, dataset: str | None = None) -> list[StudentRow]:
        """Rows of ``students``, of one dataset when given (``synthetic`` or ``kitti``)."""
        where, params = ("WHERE dataset = ? ", [dataset]) if dataset is not None else ("", [])
        rows = self._rows(
            "students",
            "SELECT student_id, dataset, label_source, space, preset, status, train_s, n_train, "
            f"n_params, error, run_dir FROM students {where}ORDER BY label_source, space, preset, "
            "student_id",
            params,
        )
        return [StudentRow(*(*r[:-1], self._resolve(r[-1]))) for r in rows]

    def _resolve(self, path: str | None) -> Path | None:
        """A stored path, relative ones resolved against the results directory."""
        if path is None:
            return None
        p = Path(path)
        return p if p.is_absolute() else self.root / p

    def artifacts(self, frame_id: str) -> dict[tuple[str, str, float], Path]:
        """Files recorded for one frame: ``{(kind, outlier_model, outlier_rate): path}``.

        Relative paths are resolved against the results directory.
        """
        rows = self._rows(
            "artifacts",
            "SELECT kind, outlier_model, outlier_rate, path FROM artifacts WHERE frame_id = ? "
            "ORDER BY kind, outlier_model, outlier_rate",
            [frame_id],
        )
        out: dict[tuple[str, str, float], Path] = {}
        for kind, model, rate, path in rows:
            resolved = self._resolve(path)
            assert resolved is not None  # the column is NOT NULL
            out[(kind, model, float(rate))] = resolved
        return out

    def frames_with_artifacts(self) -> list[str]:
        return [
            r[0]
            for r in self._rows(
                "artifacts", "SELECT DISTINCT frame_id FROM artifacts ORDER BY frame_id"
            )
        ]

    # -- whole tables -----------------------------------------------------------------------
    def table(self, name: str) -> tuple[list[str], list[tuple[Any, ...]]]:
        """``(column names, rows)`` of one table, columns in schema order, rows in insertion order.

        :meth:`to_pandas` and :meth:`to_arrow` give the same as a DataFrame or an Arrow table.

        Raises
        ------
        RsdInputError
            There is no table ``name`` (the message lists the tables), or the library that
            :meth:`to_pandas` / :meth:`to_arrow` needs is not installed.
        """
        check_choice(
            name, sorted(t for t in self.tables if not t.startswith("sqlite_")), name="table"
        )
        return self.columns(name), list(
            self._conn.execute(f"SELECT * FROM {name} ORDER BY {table_order(name)}")
        )

    def to_pandas(self, name: str) -> Any:
        """One table as a :class:`pandas.DataFrame` (needs pandas); see :meth:`table`."""
        pd = _optional("pandas", "to_pandas()")
        cols, rows = self.table(name)
        return pd.DataFrame.from_records(rows, columns=cols)

    def to_arrow(self, name: str) -> Any:
        """One table as a :class:`pyarrow.Table` (needs pyarrow); see :meth:`table`."""
        pa = _optional("pyarrow", "to_arrow()")
        cols, rows = self.table(name)
        return pa.table({c: [r[i] for r in rows] for i, c in enumerate(cols)})


def _optional(module: str, what: str) -> Any:
    """Import an optional dependency, or raise an error that says how to get it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise RsdInputError(
            f"Results.{what} needs {module}, which is not installed here; 'pip install {module}'"
        ) from None


def open_results(
    results: str | Path, *, cache_dir: Path | None = None, metrics: Iterable[str] | None = None
) -> Results:
    """Open the store of a results directory read-only (see :func:`find_store`); ``cache_dir``
    keeps its metric index for the next reader (:attr:`Results._metric_index`); ``metrics``:
    the only metrics :meth:`Results.metric_series` will be asked for (None: any)."""
    return Results(find_store(results), cache_dir=cache_dir, metrics=metrics)


#: Bumped when :class:`_MetricIndex` changes shape, so an old cached index is not loaded.
_INDEX_FORMAT = 3  # 2: groups keyed by the setting too; 3: series per group


def _index_cache_key(
    conn: sqlite3.Connection,
    store: Path,
    headline_fit_region: str,
    metrics: frozenset[str] | None = None,
) -> str:
    """A digest of what the metric index holds, read from the store's content rather than its
    file (every run writes its ``runs`` row, which must not invalidate the index): the metrics'
    count and the sum of their values, the frames' datasets, the schema version, the headline fit
    region (it names the methods), the metrics it holds and the store's path. One scan of the values (~60 ms for the
    quick suite's 145k rows) instead of building the index (~2 s).

    The count and the sum miss a rewrite that keeps both (two values swapped, or changes below
    the sum's rounding, as when a store is computed again by code that differs at float64
    rounding): metric rows are written only with their task's ``tasks`` row, so the digest also
    covers every task's key, run and time of writing, but the report task's
    (:data:`~rsd.results.names.REPORT_STAGE`: it writes no row and runs again on every run)."""
    count, total = conn.execute("SELECT COUNT(*), TOTAL(value) FROM metrics").fetchone()
    tasks: Any = None
    with contextlib.suppress(sqlite3.DatabaseError):
        digest = hashlib.sha256()
        for row in conn.execute(
            "SELECT key, status, run_id, finished_at FROM tasks WHERE stage != ? ORDER BY key",
            (REPORT_STAGE,),
        ):
            digest.update(repr(row).encode())
        tasks = digest.hexdigest()
    frames: Any = None
    with contextlib.suppress(sqlite3.DatabaseError):
        frames = conn.execute(
            "SELECT COUNT(*), TOTAL(LENGTH(frame_id) * 31 + LENGTH(COALESCE(dataset, ''))), "
            "GROUP_CONCAT(DISTINCT dataset) FROM frames"
        ).fetchone()
    parts = [_INDEX_FORMAT, SCHEMA_VERSION, str(store.resolve()), headline_fit_region,
             None if metrics is None else sorted(metrics), count,
             repr(total), repr(frames), tasks]  # fmt: skip
    return hashlib.sha256(json.dumps(parts).encode()).hexdigest()[:24]


def _save_index(path: Path, index: _MetricIndex) -> None:
    """Write ``index`` atomically (pickled, zlib level 1: the quick suite's 15 MB index in 2 MB,
    read back in about half a second) and drop the older cached indexes beside it; a cache that
    cannot be written (read-only folder, full disk) is skipped, never an error."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_bytes(zlib.compress(pickle.dumps(index, protocol=pickle.HIGHEST_PROTOCOL), 1))
        os.replace(tmp, path)
        for old in path.parent.glob("metric-index-*"):
            if old != path:
                old.unlink(missing_ok=True)
    except OSError:
        pass
