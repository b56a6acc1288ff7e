"""The results store's writer: one SQLite file per results directory (``RESULTS/results.sqlite``).

The schema is ``rsd/results/schema.sql`` and the names around it (store name, schema version,
ids) are :mod:`rsd.results.names`; the report reads the store through :mod:`rsd.results.reader`.
Only the bench runner's main process writes; workers return rows. Every task's rows are written in **one transaction
together with its** ``tasks`` **row**, keyed by the tables' primary keys (``INSERT OR REPLACE``),
so a killed run (even ``kill -9``) never leaves half a task behind and a resumed run writes no
duplicate. WAL mode lets readers (``rsd bench status``, a report) read while a run writes.

The run lock that keeps two runners off one results directory is :mod:`rsd.results.lock`.

Long because: :class:`ResultsStore` is the store's one writer, and every write (tasks with their
rows in one transaction, runs, pruning, export) must go through the same connection and error
handling, so splitting the class would split the transaction contract.
"""

from __future__ import annotations

import csv
import errno
import importlib
import json
import os
import sqlite3
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from datetime import datetime, timezone
from pathlib import Path
from types import TracebackType
from typing import Any

from rsd._validate import RsdInputError, _nearly_full, check_choice, output_error
from rsd.io import json_text
from rsd.results.names import REPORT_STAGE, SCHEMA_VERSION, STORE_NAME, table_order

__all__ = [
    "RESULT_TABLES",
    "SCHEMA_PATH",
    "SCHEMA_VERSION",
    "STORE_NAME",
    "ResultsStore",
    "utc_now",
]

#: The store's tables (package data; the contract with :mod:`rsd.results.reader`).
SCHEMA_PATH = Path(__file__).with_name("schema.sql")

#: Tables a task writes rows into (each row carries the task's key in ``task_key``).
RESULT_TABLES = ("calibrations", "metrics", "students", "artifacts")
EXPORT_FORMATS = ("csv", "parquet")


def utc_now() -> str:
    """The current time, ISO 8601 UTC with seconds."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class ResultsStore:
    """Read and write the results store of one results directory.

    Parameters
    ----------
    results_dir : Path
        The results directory; ``results.sqlite`` is created there (with the schema) if missing.
    readonly : bool
        Open an existing store read-only (``rsd bench status``, export).
    """

    def __init__(self, results_dir: str | Path, *, readonly: bool = False) -> None:
        self.root = Path(results_dir)
        self.path = self.root / STORE_NAME
        if readonly:
            if not self.path.is_file():
                raise RsdInputError(
                    f"{self.root}: expected a results directory with {STORE_NAME} "
                    "(written by 'rsd bench run'); found none"
                )
            uri = self.path.resolve().as_uri() + "?mode=ro"
            self.conn = sqlite3.connect(uri, uri=True, timeout=30.0, isolation_level=None)
            self._check_readable()
        else:
            try:
                self.root.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise output_error(
                    self.root, exc, action="cannot create the results directory"
                ) from exc
            try:
                self.conn = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
                self.conn.execute("PRAGMA journal_mode=WAL")
                # WAL + NORMAL survives a killed process (only a power cut may lose the last commits).
                self.conn.execute("PRAGMA synchronous=NORMAL")
            except sqlite3.OperationalError as exc:
                code = errno.EROFS if not os.access(self.root, os.W_OK) else errno.EACCES
                if _nearly_full(self.root):
                    code = errno.ENOSPC
                raise output_error(self.path, OSError(code, os.strerror(code))) from exc
            except sqlite3.DatabaseError as exc:
                raise RsdInputError(
                    f"{self.path}: not an rsd results store (SQLite: {exc})"
                ) from exc
            self._create_schema()
        self.conn.execute("PRAGMA busy_timeout=30000")
        self._columns: dict[str, list[str]] = {}

    # -- plumbing ---------------------------------------------------------------------------
    def _check_readable(self) -> None:
        """Refuse (read-only open) a file that is not an rsd store of this schema version."""
        try:
            names = {
                r[0]
                for r in self.conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
            }
            version = self.meta().get("schema_version") if "meta" in names else None
        except sqlite3.DatabaseError as exc:
            self.conn.close()
            raise RsdInputError(f"{self.path}: not an rsd results store (SQLite: {exc})") from exc
        if version != SCHEMA_VERSION or "runs" not in names:
            self.conn.close()
            found = "no schema version" if version is None else f"schema version {version}"
            raise RsdInputError(
                f"{self.path}: not an rsd results store of schema version {SCHEMA_VERSION} ({found})"
            )

    def _create_schema(self) -> None:
        # Every statement is CREATE ... IF NOT EXISTS: running it again is harmless. A file with
        # tables but no schema version is another program's database: refused, not extended.
        names = {
            r[0] for r in self.conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
        }
        if names and "meta" not in names:
            raise RsdInputError(
                f"{self.path}: an SQLite file that is not an rsd results store (tables: "
                f"{', '.join(sorted(names)[:5])}); use another --results directory"
            )
        try:
            self.conn.executescript(SCHEMA_PATH.read_text(encoding="utf-8"))
        except sqlite3.OperationalError as exc:
            err = self._write_error(exc)
            if err is exc:
                raise
            raise err from exc
        found = self.meta().get("schema_version")
        if found is None:
            with self.transaction():
                self.conn.execute(
                    "INSERT OR IGNORE INTO meta (key, value) VALUES ('schema_version', ?)",
                    (SCHEMA_VERSION,),
                )
        elif found != SCHEMA_VERSION:
            raise RsdInputError(
                f"{self.path}: results store schema version {found}, this rsd writes "
                f"{SCHEMA_VERSION}; use a new --out directory"
            )

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """``BEGIN IMMEDIATE`` … ``COMMIT`` (or ``ROLLBACK`` on error).

        A full disk or a read-only store raises :class:`~rsd._validate.RsdOutputError` naming
        the store and the cause; the transaction is rolled back (nothing half-written).
        """
        try:
            self.conn.execute("BEGIN IMMEDIATE")
            try:
                yield self.conn
            except BaseException:
                with suppress(sqlite3.Error):
                    self.conn.execute("ROLLBACK")
                raise
            self.conn.execute("COMMIT")
        except sqlite3.OperationalError as exc:
            err = self._write_error(exc)
            if err is exc:
                raise
            raise err from exc

    def _write_error(self, exc: sqlite3.OperationalError) -> Exception:
        """An sqlite write error as RsdOutputError when the file system is the cause."""
        with suppress(sqlite3.Error):
            if self.conn.in_transaction:
                self.conn.execute("ROLLBACK")
        name = getattr(exc, "sqlite_errorname", "")
        causes = {
            "SQLITE_FULL": errno.ENOSPC,
            "SQLITE_READONLY": errno.EROFS,
            "SQLITE_READONLY_DIRECTORY": errno.EROFS,
            "SQLITE_CANTOPEN": errno.EACCES,
        }
        code = next((c for n, c in causes.items() if name.startswith(n)), None)
        if code is None and name.startswith("SQLITE_IOERR"):
            code = errno.ENOSPC if _nearly_full(self.root) else errno.EIO
        if code is None:
            return exc
        return output_error(self.path, OSError(code, os.strerror(code)))

    def columns(self, table: str) -> list[str]:
        """Column names of ``table``, in schema order."""
        if table not in self._columns:
            rows = self.conn.execute(f"PRAGMA table_info({table})").fetchall()
            if not rows:
                raise RsdInputError(f"{self.path}: no table {table!r}")
            self._columns[table] = [r[1] for r in rows]
        return self._columns[table]

    def tables(self) -> list[str]:
        rows = self.conn.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name"
        ).fetchall()
        return [r[0] for r in rows]

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _insert(self, table: str, rows: Sequence[Mapping[str, Any]]) -> None:
        if not rows:
            return
        cols = self.columns(table)
        unknown = set().union(*(r.keys() for r in rows)) - set(cols)
        if unknown:
            raise RsdInputError(f"table {table!r}: unknown columns {sorted(unknown)}")
        sql = (
            f"INSERT OR REPLACE INTO {table} ({', '.join(cols)}) "
            f"VALUES ({', '.join('?' * len(cols))})"
        )
        # map(r.get, cols): a missing column is NULL, as r.get(c) per column, without a generator
        self.conn.executemany(sql, [tuple(map(r.get, cols)) for r in rows])

    # -- writes -----------------------------------------------------------------------------
    def write_task(
        self, task: Mapping[str, Any], rows: Mapping[str, Sequence[Mapping[str, Any]]] | None = None
    ) -> None:
        """Write one task's ``tasks`` row and its result rows, atomically.

        Rows the task wrote in an earlier attempt are replaced: its old rows (same ``task_key``)
        are deleted first, in the same transaction.
        """
        key = task["key"]
        rows = rows or {}
        for table in rows:
            check_choice(table, RESULT_TABLES, name="result table")
        with self.transaction():
            if self._wrote_rows(key):
                for table in RESULT_TABLES:
                    self.conn.execute(f"DELETE FROM {table} WHERE task_key = ?", (key,))
            for table, table_rows in rows.items():
                self._insert(table, [{**r, "task_key": key} for r in table_rows])
            self._insert("tasks", [task])

    def _wrote_rows(self, key: str) -> bool:
        """Whether rows of task ``key`` may be in the store: only a done attempt wrote any (rows
        and the tasks row go in one transaction; a failed or blocked attempt writes none, and
        the report task never does). The check spares each new task a scan of ``metrics``,
        which has no index on ``task_key`` (see schema.sql)."""
        row = self.conn.execute(
            "SELECT 1 FROM tasks WHERE key = ? AND status = 'done' AND stage != ?",
            (key, REPORT_STAGE),
        ).fetchone()
        return row is not None

    def write_blocked(self, tasks: Sequence[Mapping[str, Any]]) -> None:
        """Write ``tasks`` rows of tasks not run (upstream failure), and drop their old rows."""
        if not tasks:
            return
        with self.transaction():
            stale = [(t["key"],) for t in tasks if self._wrote_rows(t["key"])]
            for table in RESULT_TABLES:
                self.conn.executemany(f"DELETE FROM {table} WHERE task_key = ?", stale)
            self._insert("tasks", tasks)

    def sync_frames(self, frames: Sequence[Mapping[str, Any]]) -> None:
        """Make ``frames`` hold exactly these rows (the current suite's frames)."""
        with self.transaction():
            ids = [f["frame_id"] for f in frames]
            self.conn.execute("CREATE TEMP TABLE IF NOT EXISTS _keep (id TEXT PRIMARY KEY)")
            self.conn.execute("DELETE FROM _keep")
            self.conn.executemany("INSERT OR IGNORE INTO _keep VALUES (?)", [(i,) for i in ids])
            self.conn.execute("DELETE FROM frames WHERE frame_id NOT IN (SELECT id FROM _keep)")
            self._insert("frames", frames)

    def stale_tasks(self, keep_keys: Iterable[str]) -> dict[str, int]:
        """Tasks per stage whose key is not in ``keep_keys`` (what :meth:`prune` would delete)."""
        keep = set(keep_keys)
        counts: dict[str, int] = {}
        for key, stage in self.conn.execute("SELECT key, stage FROM tasks"):
            if key not in keep:
                counts[stage] = counts.get(stage, 0) + 1
        return counts

    def prune(self, keep_keys: Iterable[str]) -> int:
        """Delete tasks (and their rows) whose key is not in ``keep_keys``; returns how many.

        Used when a suite changed: results of tasks the suite no longer has would mix into the
        report otherwise.
        """
        with self.transaction():
            self.conn.execute("CREATE TEMP TABLE IF NOT EXISTS _keep_keys (k TEXT PRIMARY KEY)")
            self.conn.execute("DELETE FROM _keep_keys")
            self.conn.executemany(
                "INSERT OR IGNORE INTO _keep_keys VALUES (?)", [(k,) for k in keep_keys]
            )
            n = self.conn.execute(
                "SELECT COUNT(*) FROM tasks WHERE key NOT IN (SELECT k FROM _keep_keys)"
            ).fetchone()[0]
            for table in RESULT_TABLES:
                self.conn.execute(
                    f"DELETE FROM {table} WHERE task_key IS NOT NULL "
                    "AND task_key NOT IN (SELECT k FROM _keep_keys)"
                )
            self.conn.execute("DELETE FROM tasks WHERE key NOT IN (SELECT k FROM _keep_keys)")
        return int(n)

    def start_run(
        self,
        *,
        run_id: str,
        suite: str,
        suite_hash: str,
        command: str,
        config: Mapping[str, Any],
        env: Mapping[str, Any],
    ) -> None:
        """Record a new run (status ``running``); older runs left ``running`` become ``interrupted``."""
        with self.transaction():
            self.conn.execute("UPDATE runs SET status = 'interrupted' WHERE status = 'running'")
            self._insert(
                "runs",
                [
                    {
                        "run_id": run_id,
                        "suite": suite,
                        "suite_hash": suite_hash,
                        "command": command,
                        "config_json": json_text(config, indent=None, sort_keys=True),
                        "env_json": json_text(env, indent=None, sort_keys=True),
                        "started_at": utc_now(),
                        "finished_at": None,
                        "status": "running",
                    }
                ],
            )

    def finish_run(
        self,
        run_id: str,
        *,
        status: str,
        stage_walls: Mapping[str, tuple[int, float, float, float]],
        env: Mapping[str, Any] | None = None,
    ) -> None:
        """Close a run: status, finish time and per stage ``(n_tasks, wall_s, task_s, cpu_s)``;
        ``env``: environment facts collected while the run went on, merged into its ``env_json``."""
        with self.transaction():
            self.conn.execute(
                "UPDATE runs SET status = ?, finished_at = ? WHERE run_id = ?",
                (status, utc_now(), run_id),
            )
            if env:
                (text,) = self.conn.execute(
                    "SELECT env_json FROM runs WHERE run_id = ?", (run_id,)
                ).fetchone()
                merged = {**json.loads(text or "{}"), **env}
                self.conn.execute(
                    "UPDATE runs SET env_json = ? WHERE run_id = ?",
                    (json_text(merged, indent=None, sort_keys=True), run_id),
                )
            self._insert(
                "stage_timings",
                [
                    {
                        "run_id": run_id,
                        "stage": s,
                        "n_tasks": n,
                        "wall_s": w,
                        "task_s": ts,
                        "cpu_s": c,
                    }
                    for s, (n, w, ts, c) in stage_walls.items()
                ],
            )

    # -- queries ----------------------------------------------------------------------------
    def meta(self) -> dict[str, str]:
        return dict(self.conn.execute("SELECT key, value FROM meta").fetchall())

    def task_status(self) -> dict[str, str]:
        """``{key: status}`` of every recorded task."""
        return dict(self.conn.execute("SELECT key, status FROM tasks").fetchall())

    def task_counts(self) -> dict[tuple[str, str], int]:
        """Number of tasks per ``(stage, status)``."""
        rows = self.conn.execute("SELECT stage, status, COUNT(*) FROM tasks GROUP BY 1, 2")
        return {(r[0], r[1]): int(r[2]) for r in rows}

    def failed_tasks(self) -> list[tuple[str, str, str]]:
        """``(stage, label, error)`` of the failed tasks."""
        rows = self.conn.execute(
            "SELECT stage, label, COALESCE(error, '') FROM tasks WHERE status = 'failed' "
            "ORDER BY stage, label"
        )
        return [(r[0], r[1], r[2]) for r in rows]

    def last_run(self) -> dict[str, Any] | None:
        """The latest run as a dict (``config`` and ``env`` parsed), or None."""
        row = self.conn.execute(
            "SELECT run_id, suite, suite_hash, command, config_json, env_json, started_at, "
            "finished_at, status FROM runs ORDER BY started_at DESC, rowid DESC LIMIT 1"
        ).fetchone()
        if row is None:
            return None
        keys = (
            "run_id",
            "suite",
            "suite_hash",
            "command",
            "config",
            "env",
            "started_at",
            "finished_at",
            "status",
        )
        out = dict(zip(keys, row))
        out["config"] = json.loads(out["config"])
        out["env"] = json.loads(out["env"])
        return out

    def query(self, sql: str, params: Sequence[Any] = ()) -> list[tuple[Any, ...]]:
        """Run a read query and return its rows."""
        return self.conn.execute(sql, tuple(params)).fetchall()

    def dump(self, table: str, *, exclude: Iterable[str] = ()) -> list[tuple[Any, ...]]:
        """All rows of ``table`` without the ``exclude`` columns, sorted (for comparisons)."""
        skip = set(exclude)
        cols = [c for c in self.columns(table) if c not in skip]
        rows = self.conn.execute(f"SELECT {', '.join(cols)} FROM {table}").fetchall()
        return sorted(rows, key=lambda r: tuple((v is None, str(type(v)), v) for v in r))

    # -- export -----------------------------------------------------------------------------
    def export(
        self, out: str | Path, *, format: str = "csv", tables: Sequence[str] | None = None
    ) -> list[Path]:
        """Write tables to ``out/<table>.csv`` (or ``.parquet``); returns the files written.

        Parquet needs ``pyarrow`` (``pip install pyarrow``); without it this raises
        :class:`RsdInputError` and writes nothing.
        """
        check_choice(format, EXPORT_FORMATS, name="format")
        names = (
            list(tables) if tables else [t for t in self.tables() if not t.startswith("sqlite_")]
        )
        for t in names:
            check_choice(t, self.tables(), name="table")
        pa: Any = None
        pq: Any = None
        if format == "parquet":
            try:
                pa = importlib.import_module("pyarrow")
                pq = importlib.import_module("pyarrow.parquet")
            except ImportError:
                raise RsdInputError(
                    "parquet export needs pyarrow, which is not installed here; "
                    "'pip install pyarrow', or use --format csv"
                ) from None
        out_dir = Path(out)
        out_dir.mkdir(parents=True, exist_ok=True)
        written = []
        for table in names:
            cols = self.columns(table)
            cursor = self.conn.execute(f"SELECT * FROM {table} ORDER BY {table_order(table)}")
            path = out_dir / f"{table}.{format}"
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            if format == "csv":
                with tmp.open("w", newline="", encoding="utf-8") as fh:
                    writer = csv.writer(fh)
                    writer.writerow(cols)
                    writer.writerows(cursor)
            else:
                rows = cursor.fetchall()
                data = {c: [r[i] for r in rows] for i, c in enumerate(cols)}
                pq.write_table(pa.table(data), tmp)
            os.replace(tmp, path)
            written.append(path)
        return written
