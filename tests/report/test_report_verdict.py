"""The "Reproducing the paper" verdict: every number equals a direct computation on the store."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest

from rsd.metrics import paired_bootstrap
from rsd.report.build import assemble_report
from rsd.report.verdict import PAPER_CLAIMS, paper_verdict, verdict_spaces
from rsd.results.reader import open_results
from tests.factories import make_results_store


def _per_frame(
    store: Path, method: str, space: str, subject: str = "pseudo_label"
) -> dict[str, float]:
    con = sqlite3.connect(store / "results.sqlite")
    rows = con.execute(
        "SELECT frame_id, value FROM metrics WHERE subject = ? AND method = ? AND (space = ? OR space = '-') "
        "AND gt = 'exact' AND region = 'all' AND metric = 'abs_rel' AND outlier_model = 'none'",
        (subject, method, space),
    ).fetchall()
    con.close()
    return {f: v for f, v in rows if v is not None}


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_results_store(
        tmp_path_factory.mktemp("verdict"), n_frames=12, outlier_rates=(0.0, 0.3)
    )


def test_every_claim_is_judged_with_direct_numbers(store: Path) -> None:
    with open_results(store) as res:
        assert verdict_spaces(res) == ["disparity", "depth"]  # the default space first
        results = {r.claim.key: r for r in paper_verdict(res, space="depth")}
    assert [c.key for c in PAPER_CLAIMS] == list(results)
    base = _per_frame(store, "baseline", "depth")
    masked = _per_frame(store, "masked_ransac", "depth")
    frames = sorted(set(base) & set(masked))
    direct = paired_bootstrap([masked[f] for f in frames], [base[f] for f in frames])
    got = results["masked_ransac_beats_baseline"].diff
    assert got is not None
    assert (got.mean, got.lo, got.hi, got.n) == (direct.mean, direct.lo, direct.hi, direct.n)
    assert results["masked_ransac_beats_baseline"].verdict == "pass"
    # the factory's baseline is 0.17 x a per-frame factor: its mean is the measured value
    assert results["baseline_abs_rel"].measured == f"{np.mean(list(base.values())):.4f}"
    change = np.mean([masked[f] for f in frames]) / np.mean([base[f] for f in frames]) - 1
    assert results["masked_change"].measured == f"{100 * change:+.1f} %"
    # ransac (0.152) vs mse (0.15) differs by ~0.002 x factor: within the 0.005 band
    assert results["ransac_equals_mse"].verdict == "pass"


def test_an_unresolved_difference_is_never_a_pass(tmp_path: Path) -> None:
    # two frames only: masked_mse vs mse is a constant ratio, so it resolves; a single frame cannot
    store = make_results_store(tmp_path / "one", n_frames=1, outlier_rates=(0.0,), students=())
    with open_results(store) as res:
        results = {r.claim.key: r for r in paper_verdict(res, space="depth")}
    assert results["student_sign"].verdict == "not measured"
    for r in results.values():
        if r.diff is not None and not r.diff.resolved:
            assert r.verdict.startswith("not resolved") or r.claim.key == "ransac_equals_mse"


def test_the_verdict_is_the_first_section(store: Path) -> None:
    with open_results(store) as res:
        report = assemble_report(res)
    assert report.sections[0].title == "Reproducing the paper"
    table = next(b for b in report.sections[0].blocks if getattr(b, "anchor", "") == "verdict")
    assert len(table.rows) == len(PAPER_CLAIMS)
    assert table.header[-2:] == ["ours, disparity-space fits", "ours, depth-space fits"]
