"""Figures drawn in forked children (rsd.report.drawer): same bytes, failures fall back, no leftovers."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from rsd.report import build_report
from rsd.report.drawer import FigureDrawer, drawer_workers

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="the drawer forks on Linux only"
)


def _files(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and ".rsd-cache" not in p.parts
    }


def test_a_report_drawn_in_children_is_the_one_drawn_in_process(
    full_store: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("RSD_REPORT_WORKERS", "1")  # 1 = no children
    inline = _files(build_report(full_store, tmp_path / "inline"))
    monkeypatch.setenv("RSD_REPORT_WORKERS", "3")
    forked = _files(build_report(full_store, tmp_path / "forked"))
    assert sorted(forked) == sorted(inline)
    assert any(name.endswith(".svg") for name in forked)
    for name, data in inline.items():
        assert forked[name] == data, name


def test_the_drawing_runs_in_a_child_and_comes_back() -> None:
    parent = os.getpid()

    def tagged(i: int) -> Callable[[], tuple[bytes, bytes | None]]:
        return lambda: (f"{os.getpid()}:{i}".encode(), None)

    with FigureDrawer(2) as drawer:
        jobs = [drawer.submit(tagged(i)) for i in range(3)]
        results = [drawer.result(j) for j in jobs]
    pids = [int(image.split(b":")[0]) for image, _ in results]
    assert [image.split(b":")[1] for image, _ in results] == [b"0", b"1", b"2"]
    assert parent not in pids and len(set(pids)) == 3


def test_a_failed_child_is_drawn_again_in_the_parent() -> None:
    parent = os.getpid()

    def only_in_parent() -> tuple[bytes, bytes | None]:
        if os.getpid() != parent:
            raise RuntimeError("the child fails")
        return b"png", b"svg"

    def killed() -> tuple[bytes, bytes | None]:
        if os.getpid() != parent:
            os._exit(9)
        return b"again", None

    with FigureDrawer(1) as drawer:
        a, b = drawer.submit(only_in_parent), drawer.submit(killed)
        assert drawer.result(a) == (b"png", b"svg")
        assert drawer.result(b) == (b"again", None)


def test_a_drawing_error_surfaces_in_the_parent() -> None:
    def broken() -> tuple[bytes, bytes | None]:
        raise ValueError("bad data for this figure")

    with FigureDrawer(1) as drawer, pytest.raises(ValueError, match="bad data"):
        drawer.result(drawer.submit(broken))


def test_close_kills_running_children_and_removes_its_files() -> None:
    def slow() -> tuple[bytes, bytes | None]:
        time.sleep(60)
        return b"", None

    drawer = FigureDrawer(2)
    drawer.result(drawer.submit(lambda: (b"x", None)))
    job = drawer.submit(slow)
    pid = drawer._running[job]
    folder = drawer._dir
    started = time.monotonic()
    drawer.close()
    assert time.monotonic() - started < 30
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # reaped
    assert folder is not None and not folder.exists()


def test_workers_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RSD_REPORT_WORKERS", "1")
    assert drawer_workers() == 0
    monkeypatch.setenv("RSD_REPORT_WORKERS", "4")
    assert drawer_workers() == 4
    monkeypatch.setenv("RSD_REPORT_WORKERS", "two")
    with pytest.raises(ValueError, match=r"RSD_REPORT_WORKERS.*whole number.*'two'"):
        drawer_workers()
    monkeypatch.delenv("RSD_REPORT_WORKERS")
    monkeypatch.delitem(sys.modules, "ray", raising=False)
    cpus = len(os.sched_getaffinity(0))
    assert drawer_workers() == (cpus if cpus > 1 else 0)
    monkeypatch.setitem(sys.modules, "ray", object())  # gRPC threads: no fork in a Ray process
    assert drawer_workers() == 0


def test_a_panel_drawn_in_a_child_still_names_its_missing_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from tests.factories import make_results_store

    store = make_results_store(
        tmp_path / "r", outlier_models=(), artifact_frames=1, students=(),
        methods=("baseline", "masked_ransac"), spaces=("depth",),
    )  # fmt: skip
    (store / "artifacts" / "f000000" / "lidar_raw.npy").unlink()
    monkeypatch.setenv("RSD_REPORT_WORKERS", "2")
    out = build_report(store, tmp_path / "out")
    text = (out / "report.md").read_text(encoding="utf-8") + (out / "details.md").read_text(
        encoding="utf-8"
    )
    assert "`urban/s7/f000000`: lidar_raw: file missing" in text
    assert (out / "figures" / "panel-0.jpg").stat().st_size > 0
