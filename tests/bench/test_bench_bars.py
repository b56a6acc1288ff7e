"""The runner's progress: plain lines when not on a terminal (rate-limited), stages in pipeline order."""

from __future__ import annotations

import io

from rsd.bench._bars import Bars


def test_lines_are_rate_limited_per_stage_and_in_pipeline_order() -> None:
    now = [0.0]
    out = io.StringIO()
    bars = Bars(lines=True, stream=out, clock=lambda: now[0], interval=5.0)
    bars.open({"evaluation": (3, 0), "render": (100, 0)})
    for _ in range(50):  # 50 tasks within one second: one line, not fifty
        now[0] += 0.02
        bars.advance("render")
    assert out.getvalue().count("progress render") == 1
    now[0] += 5.0
    bars.advance("render")
    assert out.getvalue().count("progress render") == 2
    for _ in range(3):
        bars.advance("evaluation")
    lines = out.getvalue().splitlines()
    assert lines[-1].startswith("progress evaluation: 3/3 tasks")  # a finished stage always says so
    assert "all stages 54/103" in lines[-1]
    bars.close()


def test_bars_open_in_pipeline_order(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("RSD_PROGRESS", "0")  # bars created but hidden
    bars = Bars(lines=False)
    bars.open({"student": (1, 0), "report": (1, 0), "render": (2, 0), "pseudo_labels": (4, 0)})
    assert list(bars._stages) == ["render", "pseudo_labels", "student", "report"]
    bars.close()


def test_eta_comes_from_each_stages_task_times_in_this_run() -> None:
    now = [0.0]
    out = io.StringIO()
    bars = Bars(lines=True, stream=out, clock=lambda: now[0], interval=0.0)
    bars.open({"render": (4, 0), "evaluation": (10, 0)}, workers=2)
    bars.advance("render", 3.0)
    # render: 3 left x 3 s; evaluation has no history yet: a lower bound
    assert bars.eta() == (4.5, False)
    assert "eta ≥ 4 s" in out.getvalue().splitlines()[-1]
    for _ in range(3):
        bars.advance("render", 1.0)  # mean 1.5 s, none left
    bars.advance("evaluation", 0.2)
    bars.advance("evaluation", 0.0)  # a cached task: no time, no history
    seconds, complete = bars.eta()
    assert complete and seconds == 8 * 0.2 / 2
    assert out.getvalue().splitlines()[-1].endswith("eta ~1 s")
    bars.report("start")
    bars.report("end", 2.5)
    assert out.getvalue().splitlines()[-2:] == [
        "progress report: building the report",
        "progress report: report done in 2.5 s",
    ]
    bars.close()
