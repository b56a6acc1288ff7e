"""Run facts: suite, seeds, environment, frames, LiDAR facts, timings, task counts, failures."""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Callable, Mapping
from typing import Any

from rsd.report.document import (
    Cell,
    Code,
    Details,
    Note,
    Paragraph,
    Section,
    Table,
)
from rsd.report.sections._common import _MAX_LISTED, _anchor, _c, _Ctx, _error_line, _flatten
from rsd.report.tables import (
    key_value_table,
)
from rsd.results.names import STAGES

# -- run facts ------------------------------------------------------------------------------------
_ENV_FIRST = (
    "commit",
    "rsd",
    "versions",
    "mitsuba variant",
    "variant",
    "device",
    "torch device",
    "executor",
    "workers",
    "threads_per_task",
    "torch threads",
    "threads",
    "host",
)


def _seeds(config: Mapping[str, Any]) -> str:
    flat: dict[str, str] = {}
    _flatten("", config, flat)
    seeds = {k: v for k, v in flat.items() if k.rsplit(".", 1)[-1] in ("seed", "seeds")}
    return ", ".join(f"{k} = {v}" for k, v in seeds.items()) or "not recorded"


def _lidar_facts(ctx: _Ctx) -> Table | None:
    """Density and artefact rates of the LiDAR ground truths, from the ``lidar.json`` beside the
    preview frames' LiDAR maps (rsd.bench.stages.scan_lidar); None when there are none."""
    per_mode: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for frame_id in ctx.res.frames_with_artifacts():
        for (kind, _, _), path in ctx.res.artifacts(frame_id).items():
            meta = path.parent / "lidar.json"
            if not kind.startswith("lidar_") or not meta.is_file():
                continue
            entry = json.loads(meta.read_text(encoding="utf-8")).get(kind.removeprefix("lidar_"))
            if isinstance(entry, dict) and "artefacts" in entry:
                per_mode[kind.removeprefix("lidar_")].append(entry)
    if not per_mode:
        return None

    def mean(entries: list[dict[str, Any]], get: Callable[[dict[str, Any]], float]) -> Cell:
        value = sum(get(e) for e in entries) / len(entries)
        return Cell(f"{100 * value:.1f} %", value)

    rows = [
        [
            _c(mode),
            _c(str(len(es))),
            mean(es, lambda e: e["density_garg"]),
            mean(es, lambda e: e["density_full"]),
            mean(es, lambda e: e["artefacts"]["bleeding"]),
            mean(es, lambda e: e["artefacts"]["through_glass"]),
            mean(es, lambda e: e["artefacts"]["dropouts"]),
            mean(es, lambda e: e["edge_errors"]["share"]),
        ]
        for mode, es in sorted(per_mode.items())
    ]
    return Table(
        [
            "LiDAR ground truth",
            "frames",
            "density (Garg crop)",
            "density (image)",
            "bleeding",
            "through glass",
            "dropouts",
            "off at depth jumps",
        ],
        rows,
        "What the LiDAR columns measure: the emulated HDL-64E's ground truths on the preview frames "
        "(bleeding: share of points behind the visible surface; through glass: seen through a pane; "
        "dropouts: share of firings lost; off at depth jumps: points > 1 m off within 2 px of a > 2 m "
        "jump; docs/noise.md)",
        "lidar-facts",
    )


def run_facts_section(ctx: _Ctx) -> Section:
    section = Section("Run facts", "run-facts")
    runs = ctx.res.runs()
    meta = ctx.res.meta()
    if not runs:
        section.blocks.append(
            Note("The store has no `runs` row: suite, seeds and environment are unknown.")
        )
    for run in runs:
        env: dict[str, str] = {}
        _flatten("", run.env, env)
        ordered = sorted(
            env,
            key=lambda k: (
                next(
                    (i for i, p in enumerate(_ENV_FIRST) if k == p or k.startswith(p + ".")),
                    len(_ENV_FIRST),
                ),
                k,
            ),
        )
        pairs = [
            ("run", run.run_id),
            ("suite", f"{run.suite} (hash {run.suite_hash})"),
            ("status", run.status),
            ("started", run.started_at),
            ("finished", run.finished_at or "not finished"),
            ("command", run.command),
            ("seeds", _seeds(run.config)),
        ]
        pairs += [(f"env: {k}", env[k]) for k in ordered]
        section.blocks.append(
            key_value_table(pairs, caption=f"Run {run.run_id}", anchor=_anchor("run", run.run_id))
        )
        if run.status == "running":
            section.blocks.append(
                Paragraph(
                    f"Run `{run.run_id}` is still open (status 'running'): the report is its "
                    "last stage, or the run was killed and no run has started since."
                )
            )
        elif run.status != "done":
            section.blocks.append(
                Note(
                    f"Run `{run.run_id}` has status '{run.status}': its results may be incomplete."
                )
            )
        if run.config:
            section.blocks.append(
                Details(
                    f"Resolved suite configuration of run {run.run_id}",
                    [Code(json.dumps(run.config, sort_keys=True, indent=2), "json")],
                )
            )
    if meta:
        section.blocks.append(key_value_table(sorted(meta.items()), caption="Store metadata"))
    frames = ctx.res.frame_counts()
    if frames:
        section.blocks.append(
            Table(
                ["dataset", "split", "frames"],
                [[_c(d), _c(s), _c(str(n))] for (d, s), n in frames.items()],
                "Frames",
                "frames",
            )
        )
    lidar = _lidar_facts(ctx)
    if lidar is not None:
        section.blocks.append(lidar)
    timings = ctx.res.stage_timings()
    stage_rank = {s: i for i, s in enumerate(STAGES)}
    if timings:
        rows = [
            [
                _c(r),
                _c(s),
                _c(str(n)),
                Cell(f"{w:.1f}", w),
                Cell("–") if t is None else Cell(f"{t:.1f}", t),
                Cell("–") if cpu is None else Cell(f"{cpu:.1f}", cpu),
                _c(f"{n / w:.2f}" if w > 0 else "–"),
            ]
            for r, s, n, w, t, cpu in sorted(
                timings, key=lambda t: (t[0], stage_rank.get(t[1], 99), t[1])
            )
        ]
        section.blocks.append(
            Table(
                [
                    "run",
                    "stage",
                    "tasks",
                    "wall time (s)",
                    "summed task time (s)",
                    "CPU time (s)",
                    "tasks/s",
                ],
                rows,
                "Wall time per stage (wall: first task start to last task end)",
                "stage-timings",
            )
        )
    untimed = [r.run_id for r in runs if r.run_id not in {t[0] for t in timings}]
    task_times = [t for t in ctx.res.task_times() if t[0] in untimed]
    if task_times:
        # A run closes (and records stage wall times) after its report stage: show task times.
        rows = [
            [_c(r), _c(s), _c(str(n)), Cell(f"{t:.1f}", t)]
            for r, s, n, t in sorted(
                task_times, key=lambda t: (t[0], stage_rank.get(t[1], 99), t[1])
            )
        ]
        section.blocks.append(
            Table(
                ["run", "stage", "tasks", "summed task time (s)"],
                rows,
                "Task time per stage (from the tasks table; stage wall times are recorded when "
                "the run closes)",
                "task-times",
            )
        )
    elif not timings:
        section.blocks.append(Note("No stage timings recorded."))
    counts = ctx.res.task_counts()
    if counts:
        stages = sorted({s for s, _ in counts}, key=lambda s: (stage_rank.get(s, 99), s))
        rows = [
            [_c(s), _c(str(counts.get((s, "done"), 0))), _c(str(counts.get((s, "failed"), 0)))]
            for s in stages
        ]
        section.blocks.append(Table(["stage", "done", "failed"], rows, "Tasks", "task-counts"))
    failed = ctx.res.failed_tasks()
    if failed:
        section.blocks.append(
            Note(
                f"{len(failed)} task(s) failed; their frames or methods are missing from the tables above."
            )
        )
        rows = [[_c(s), _c(lab), _c(_error_line(e))] for s, lab, e in failed[:_MAX_LISTED]]
        caption = "Failed tasks" + (
            f" (first {_MAX_LISTED} of {len(failed)})" if len(failed) > _MAX_LISTED else ""
        )
        section.blocks.append(
            Table(["stage", "task", "error (last line)"], rows, caption, "failed-tasks")
        )
    return section
