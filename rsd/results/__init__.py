"""The results contract: the one interface between the bench runner (producer) and the report (reader).

- ``schema.sql``: the store's tables (one SQLite file per results directory).
- :mod:`~rsd.results.names`: store name, schema version, stage order, frame and student ids, datasets.
- :mod:`~rsd.results.writer`: :class:`ResultsStore` (kill-safe writes, one transaction per task),
  CSV / Parquet export; :mod:`~rsd.results.lock`: :class:`RunLock` (one runner per directory).
- :mod:`~rsd.results.reader`: :class:`Results`, the read-only view the report uses, with
  ``to_pandas()`` / ``to_arrow()`` for notebooks.

>>> from rsd.results import open_results
>>> with open_results("runs/quick") as res:              # doctest: +SKIP
...     metrics = res.to_pandas("metrics")

rsd.bench writes through this package and rsd.report reads through it; neither imports the other.
"""

from rsd.results.lock import RunLock, RunLockedError
from rsd.results.names import DATASETS, SCHEMA_VERSION, STAGES, STORE_NAME, frame_id, student_id
from rsd.results.reader import Results, find_store, open_results
from rsd.results.writer import ResultsStore

__all__ = [
    "DATASETS",
    "SCHEMA_VERSION",
    "STAGES",
    "STORE_NAME",
    "Results",
    "ResultsStore",
    "RunLock",
    "RunLockedError",
    "find_store",
    "frame_id",
    "open_results",
    "student_id",
]
