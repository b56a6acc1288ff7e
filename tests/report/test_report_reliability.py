"""The report deletes only the figures it wrote; it refuses files that are not results stores;
a report that cannot be written fails with one line and leaves no temporary file."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest

from rsd._validate import RsdInputError, RsdOutputError
from rsd.cli import main
from rsd.report import build_report
from rsd.report.build import FIGURE_MANIFEST
from rsd.results.writer import ResultsStore
from tests.factories import make_results_store


@pytest.fixture(scope="module")
def figure_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A store whose report has figures (PNG and SVG) but no qualitative panels."""
    return make_results_store(
        tmp_path_factory.mktemp("small") / "r",
        artifact_frames=0,
        students=(),
        n_frames=3,
        gts=("exact",),
        outlier_rates=(0.3,),
        methods=("baseline", "masked_ransac"),
    )


def test_users_own_figures_are_kept_and_only_own_stale_ones_removed(
    figure_store: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    mine = out / "figures" / "my-plot.png"
    mine.parent.mkdir(parents=True)
    mine.write_bytes(b"the user's own figure")
    (out / "figures" / "notes.svg").write_text("<svg/>")
    build_report(figure_store, out)
    assert mine.read_bytes() == b"the user's own figure"
    assert (out / "figures" / "notes.svg").is_file()
    listed = json.loads((out / "figures" / FIGURE_MANIFEST).read_text())
    assert (
        listed
        and "my-plot.png" not in listed
        and all((out / "figures" / n).is_file() for n in listed)
    )
    # A figure an earlier report wrote (listed) and this one does not produce is removed.
    (out / "figures" / "gone.png").write_bytes(b"old")
    (out / "figures" / FIGURE_MANIFEST).write_text(
        json.dumps([*listed, "gone.png", "../escape.png"])
    )
    (tmp_path / "escape.png").write_bytes(b"outside")
    build_report(figure_store, out)
    assert not (out / "figures" / "gone.png").exists()
    assert (tmp_path / "escape.png").is_file() and mine.is_file()


def _unrelated(path: Path) -> None:
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE photos (id INTEGER)")
    conn.commit()
    conn.close()


def _schema_only(path: Path) -> None:
    ResultsStore(path.parent).close()


@pytest.mark.parametrize("make, message", [
    (lambda p: p.write_bytes(b""), "empty file"),
    (_unrelated, "not an rsd results store"),
    (_schema_only, "holds no run yet"),
])  # fmt: skip
def test_report_refuses_what_is_not_a_results_store(
    tmp_path: Path,
    make,
    message: str,  # type: ignore[no-untyped-def]
    capsys: pytest.CaptureFixture[str],
) -> None:
    root = tmp_path / "r"
    root.mkdir()
    make(root / "results.sqlite")
    with pytest.raises(RsdInputError, match=message):
        build_report(root, tmp_path / "out")
    assert main(["report", str(root), "--out", str(tmp_path / "out2")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rsd report: error:") and message in err and "Traceback" not in err
    assert not (tmp_path / "out2").exists()


def test_report_on_a_full_disk_is_one_line(
    figure_store: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import errno

    import rsd.io.atomic as atomic

    real = atomic._check_written

    def full(tmp: Path, path: Path, verify, *, nonempty: bool) -> None:  # type: ignore[no-untyped-def]
        if path.suffix == ".svg":
            raise OSError(errno.ENOSPC, "No space left on device")
        real(tmp, path, verify, nonempty=nonempty)

    monkeypatch.setattr(atomic, "_check_written", full)
    out = tmp_path / "out"
    with pytest.raises(RsdOutputError, match=r"\.svg: cannot write: disk full"):
        build_report(figure_store, out)
    assert not list(out.rglob("*.tmp"))
    assert main(["report", str(figure_store), "--out", str(tmp_path / "new")]) == 2
    assert "disk full" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
