"""Shared helpers of the report sections: the build context, row keys, anchors and cells."""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.util
import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

from rsd.report._format import (
    fmt,
    fmt_rate,
    method_order,
    space_order,
)
from rsd.report.document import (
    Block,
    Cell,
    Details,
    Figure,
    Note,
    Report,
    Section,
    SideBySide,
)
from rsd.report.drawer import FigureDrawer, drawer_workers
from rsd.report.paper import PAPER_METHODS
from rsd.report.tables import (
    RowKey,
)
from rsd.results.reader import Results, SeriesKey, Setting

HEADLINE_METHOD = ("masked_ransac", "disparity")
"""The paper's proposed method; the qualitative panels follow it when the store has it."""
HEADLINE_METRIC = "abs_rel"
CLEAN: Setting = ("none", 0.0)
_MAX_LISTED = 20


def _setting_label(s: Setting) -> str:
    return "no outliers" if s[0] == "none" else f"{s[0]} outliers at {fmt_rate(s[1])}"


def _anchor(*parts: object) -> str:
    text = "-".join(str(p) for p in parts).lower()
    return "".join(c if c.isalnum() else "-" for c in text).strip("-")


def _rows_of(series: Iterable[SeriesKey]) -> list[RowKey]:
    pairs = {(k.method, k.space) for k in series}
    out: list[RowKey] = []
    for m in method_order(p[0] for p in pairs):
        out += [(m, sp) for sp in space_order(s for mm, s in pairs if mm == m)]
    return out


def _row_name(row: RowKey) -> str:
    """``masked_ransac (depth)``; a row without a fit space is its method alone."""
    return row[0] if len(row) < 2 or row[1] == "-" else f"{row[0]} ({row[1]})"


def _method_rows(*, gt: str, metric: str | None = None) -> Callable[[SeriesKey], RowKey | None]:
    """Row key (method, space) of the series of one ground truth (and metric)."""

    def row(k: SeriesKey) -> RowKey | None:
        if k.gt != gt or (metric is not None and k.metric != metric):
            return None
        return (k.method, k.space)

    return row


def _baseline_of(
    rows: Sequence[RowKey], method: str = "baseline"
) -> Callable[[RowKey], RowKey | None]:
    """The baseline row of each row: the one with the same fit space, else the only one."""
    base = [r for r in rows if r[0] == method]

    def pick(row: RowKey) -> RowKey | None:
        same = [r for r in base if r[1:] == row[1:]]
        return same[0] if same else (base[0] if base else None)

    return pick


def _flatten(prefix: str, value: Any, out: dict[str, str]) -> None:
    if isinstance(value, Mapping):
        for k in sorted(value, key=str):
            _flatten(f"{prefix}.{k}" if prefix else str(k), value[k], out)
    elif isinstance(value, list) and any(isinstance(v, Mapping) for v in value):
        for i, v in enumerate(value):
            _flatten(f"{prefix}[{i}]", v, out)
    else:
        out[prefix] = value if isinstance(value, str) else json.dumps(value, sort_keys=True)


def _error_line(text: str | None) -> str:
    """The last non-empty line of a stored error (a traceback summary ends with the exception), ≤ 200 chars."""
    if not text:
        return "(no error recorded)"
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1][:200] if lines else "(no error recorded)"


def _code_digest() -> str:
    """Digest of the modules that draw the figures: a change to them invalidates the cache.

    Read from their files, not imported: matplotlib (0.7 s) is imported only when a figure is
    actually drawn, so a rebuild whose figures are all cached never loads it.
    """
    h = hashlib.sha256()
    for name in _DRAWING_MODULES:
        spec = importlib.util.find_spec(name)
        h.update(Path(spec.origin if spec and spec.origin else "").read_bytes())
    return h.hexdigest()


_DRAWING_MODULES = ("rsd.report.figures", "rsd.report.panels", "rsd.report.styles")


def drawing() -> Any:
    """:mod:`rsd.report.figures`, imported on first use (with matplotlib): for ``make`` callables
    of :meth:`_Ctx.figure_blocks`, which run only when the figure is not cached."""
    return importlib.import_module("rsd.report.figures")


_CODE = _code_digest()


class _ReadOnce:
    """The store, with :meth:`~rsd.results.reader.Results.metric_series` read once per distinct
    query (several sections ask the same one; each read is a scan of the metrics table). Every
    other attribute is the store's. Callers get a fresh outer dict, so merging into it is safe."""

    def __init__(self, res: Results) -> None:
        self._res = res
        self._memo: dict[str, dict[Any, Any]] = {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self._res, name)

    def metric_series(self, **kw: Any) -> dict[Any, Any]:
        key = repr(
            sorted((k, tuple(v) if isinstance(v, (list, tuple, set)) else v) for k, v in kw.items())
        )
        if key not in self._memo:
            self._memo[key] = self._res.metric_series(**kw)
        return dict(self._memo[key])


def read_once(res: Results) -> Results:
    """``res`` behind :class:`_ReadOnce` (typed as the store it stands for)."""
    return res if isinstance(res, _ReadOnce) else cast(Results, _ReadOnce(res))


def _no_notes(extra: Any) -> list[Block]:
    return []


def problem_notes(frame_id: str, problems: list[str] | None) -> list[Block]:
    """What a panel's drawing could not show (missing or unreadable artifacts), as a note."""
    return [Note(f"`{frame_id}`: " + "; ".join(problems) + ".")] if problems else []


@dataclass(frozen=True)
class _PendingFigure(Figure):
    """A figure still being drawn by :attr:`_Ctx.drawer` (job ``job``; cache key ``digest``);
    ``notes(extra)`` gives the blocks that follow it once drawn."""

    job: int = -1
    digest: str = ""
    notes: Callable[[Any], list[Block]] = field(default=_no_notes, compare=False)


@dataclass
class _Ctx:
    """What every section reads: the store, the metric columns and the figure cache.

    ``cache`` is a folder of drawn figures keyed by a content hash of their inputs (the data
    they plot, the artifact files' sizes and times, the drawing code): a rebuild of an unchanged
    store draws nothing. ``None`` draws every figure. Figures not cached are drawn in child
    processes while the sections go on when :func:`~rsd.report.drawer.drawer_workers` allows.
    """

    res: Results
    metrics: tuple[str, ...]
    cache: Path | None = None
    used: set[str] = field(default_factory=set)
    _drawer: FigureDrawer | None = field(default=None, init=False, repr=False)

    def figure_blocks(
        self,
        name: str,
        make: Callable[[], tuple[Any, Any]],
        caption: str,
        *,
        key: object,
        svg: bool = True,
        notes: Callable[[Any], list[Block]] = _no_notes,
    ) -> list[Block]:
        """The figure ``make()`` draws, or its cached copy, then the blocks ``notes(extra)`` of the
        JSON-able extra ``make()`` returns with it (e.g. a panel's missing files).

        Raster panels (``svg=False``) are JPEG: an SVG would only wrap the same pixels. A figure
        not in the cache is drawn in a child process when :meth:`drawer` has one (its bytes and
        notes are put in place by :meth:`finish`), else here.
        """
        digest, ext = self._digest(name, svg, key)
        cached = self._cached(name, caption, digest, ext, svg)
        if cached is not None:
            return [cached[0], *notes(cached[1])]
        drawer = self.drawer()
        if drawer is None:
            fig, extra = make()
            image, svg_bytes = drawing().save_figure(fig, svg=svg, jpeg=not svg)
            self._keep(digest, ext, image, svg_bytes, extra)
            return [Figure(name, caption, image, svg_bytes, caption, ext), *notes(extra)]

        def draw() -> tuple[bytes, bytes | None, Any]:
            fig, extra = make()
            return (*drawing().save_figure(fig, svg=svg, jpeg=not svg), extra)

        job = drawer.submit(draw)
        return [_PendingFigure(name, caption, b"", None, caption, ext, job, digest, notes)]

    def _digest(self, name: str, svg: bool, key: object) -> tuple[str, str]:
        """The figure's cache key (marked used by this build) and its raster extension."""
        digest = hashlib.sha256(repr((_CODE, name, svg, key)).encode("utf-8")).hexdigest()[:32]
        self.used.add(digest)
        return digest, "png" if svg else "jpg"

    def _cached(
        self, name: str, caption: str, digest: str, ext: str, svg: bool
    ) -> tuple[Figure, Any] | None:
        """The cached figure and extra under ``digest``, or None."""
        if self.cache is None:
            return None
        try:
            meta = self.cache / f"{digest}.json"
            extra = json.loads(meta.read_text(encoding="utf-8"))["extra"]
            image = (self.cache / f"{digest}.{ext}").read_bytes()
            svg_bytes = (self.cache / f"{digest}.svg").read_bytes() if svg else None
        except (OSError, ValueError, KeyError, TypeError):
            return None
        return Figure(name, caption, image, svg_bytes, caption, ext), extra

    def drawer(self) -> FigureDrawer | None:
        """The drawer of background figures (started on first use), or None to draw here."""
        if self._drawer is None:
            workers = drawer_workers()
            if workers < 1:
                return None
            drawing()  # matplotlib imported once, here, not in every child
            self._drawer = FigureDrawer(workers)
        return self._drawer

    def _keep(
        self, digest: str, ext: str, image: bytes, svg_bytes: bytes | None, extra: Any
    ) -> None:
        """Store a drawn figure in the cache (best effort: a full disk only costs a redraw)."""
        if self.cache is None:
            return
        from rsd.io import write_bytes_atomic

        with contextlib.suppress(OSError):
            write_bytes_atomic(self.cache / f"{digest}.{ext}", image)
            if svg_bytes is not None:
                write_bytes_atomic(self.cache / f"{digest}.svg", svg_bytes)
            write_bytes_atomic(self.cache / f"{digest}.json", json.dumps({"extra": extra}).encode())

    def finish(self, report: Report) -> Report:
        """``report`` with every background figure's bytes and notes in place, waiting for them
        (:meth:`close` then stops the drawer)."""
        if self._drawer is None:
            return report
        drawer = self._drawer

        def resolved(block: Block) -> list[Block]:
            if isinstance(block, _PendingFigure):
                image, svg_bytes, extra = drawer.result(block.job)
                self._keep(block.digest, block.ext, image, svg_bytes, extra)
                fig = Figure(block.name, block.caption, image, svg_bytes, block.alt, block.ext)
                return [fig, *block.notes(extra)]
            if isinstance(block, (SideBySide, Details)):
                block.blocks[:] = expand(block.blocks)
            return [block]

        def expand(blocks: list[Block]) -> list[Block]:
            return [out for b in blocks for out in resolved(b)]

        def walk(section: Section) -> None:
            section.blocks[:] = expand(section.blocks)
            for sub in section.subsections:
                walk(sub)

        report.intro[:] = expand(report.intro)
        for section in report.sections:
            walk(section)
        return report

    def close(self) -> None:
        """Stop the drawer's children (if any are left) and forget it."""
        if self._drawer is not None:
            self._drawer.close()
            self._drawer = None


def _table_rows(rows: Sequence[RowKey]) -> tuple[list[RowKey], list[RowKey]]:
    """The paper's five methods (and the `exact` label source of students), and the other
    estimators with the baseline as their reference row."""
    paper = [r for r in rows if r[0] in PAPER_METHODS or r[0] == "exact"]
    others = [r for r in rows if r not in paper]
    return paper, ([r for r in paper if r[0] == "baseline"] + others if others else [])


def _file_key(artifacts: Mapping[tuple[str, str, float], Path]) -> list[tuple[object, ...]]:
    """What a panel's pixels depend on: each artifact's path, size and modification time."""
    out: list[tuple[object, ...]] = []
    for k, path in sorted(artifacts.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2])):
        try:
            st = path.stat()
            out.append((*k, str(path), st.st_size, st.st_mtime_ns))
        except OSError:
            out.append((*k, str(path), None, None))
    return out


def headline_setting(settings: Sequence[Setting]) -> Setting | None:
    """``("none", 0)`` when stored, else the lowest rate (ties: model name); None when empty."""
    if not settings:
        return None
    if CLEAN in settings:
        return CLEAN
    return sorted(settings, key=lambda s: (s[1], s[0]))[0]


def _c(text: str) -> Cell:
    return Cell(text)


def _num(v: float | None) -> Cell:
    return Cell(fmt(v), v) if v is not None and math.isfinite(v) else Cell("–")
