"""Paired cold runs of suite variants: which setting of a suite runs faster, on this machine.

``SUITE`` (a name or a .toml) is written once per ``--variant NAME:KEY=VALUE[,KEY=VALUE…]``
with those keys changed (``KEY`` is ``table.field``, e.g. ``student.threads=1``; ``VALUE`` is
TOML, e.g. ``1``, ``"bf16"``, ``[0.0, 0.1]``), plus the suite as it is (``shipped``). Each round
runs every variant once, cold (empty results directory and cache, ``--no-report``, 2 workers,
``bench/perf_bench.py``'s ``run_bench``: wall time, peak RSS summed over the runner and its
workers, per-stage CPU), in an order that alternates between rounds, so a drift of the machine's
speed falls on every variant alike. The result per variant: its walls and peaks; per variant
against ``shipped``: the per-round wall differences, their mean and a 95 % Student-t interval
(``--rounds`` ≥ 2), "not resolved" when it holds 0. The costs file is left alone
(``RSD_BENCH_COSTS=0``). Results go to ``--json``.

Usage::

    python bench/paired_suites.py bench/suites/mini-standard.toml \\
        --variant t1:student.threads=1 --rounds 3 --json bench/results/paired_threads.json
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))


def parse_variant(text: str) -> tuple[str, dict[str, Any]]:
    """``NAME:table.key=VALUE,…`` as ``(NAME, {"table.key": value})`` (values parsed as TOML)."""
    import tomllib

    name, sep, body = text.partition(":")
    if not sep or not name or not body:
        raise SystemExit(f"--variant {text!r}: expected NAME:table.key=VALUE[,table.key=VALUE...]")
    changes: dict[str, Any] = {}
    for item in body.split(","):
        key, eq, value = item.partition("=")
        if not eq or key.count(".") != 1:
            raise SystemExit(f"--variant {text!r}: {item!r} is not table.key=VALUE")
        changes[key.strip()] = tomllib.loads(f"v = {value.strip()}")["v"]
    return name, changes


def write_variant(suite: str, name: str, changes: dict[str, Any], folder: Path) -> Path:
    """The suite with ``changes`` applied, validated, as a TOML file in ``folder``."""
    from perf_bench import _as_toml

    from rsd.bench.suite import load_suite, suite_from_dict

    data = load_suite(suite).to_dict()
    for key, value in changes.items():
        table, field = key.split(".")
        if table not in data or not isinstance(data[table], dict):
            raise SystemExit(f"variant {name}: the suite has no [{table}] table")
        data[table][field] = value
    data["suite"]["name"] = f"{data['suite']['name']}-{name}"
    checked = suite_from_dict(data, source=f"{suite} ({name})")  # a bad value fails here
    return _as_toml(checked.to_dict(), folder / f"{name}.toml")


def interval(diffs: list[float]) -> dict[str, Any]:
    """Mean of paired differences with a 95 % Student-t interval (None with fewer than 2)."""
    from _intervals import t_interval

    mean, half = t_interval(diffs)
    out: dict[str, Any] = {"diffs": diffs, "mean": mean}
    if len(diffs) >= 2:
        out["ci95"] = [mean - half, mean + half]
        out["resolved"] = not (out["ci95"][0] <= 0.0 <= out["ci95"][1])
    return out


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("suite", help="suite name or .toml")
    parser.add_argument("--variant", action="append", default=[], metavar="NAME:KEY=VALUE,...",
                        help="a variant of the suite (repeatable); 'shipped' is always run")  # fmt: skip
    parser.add_argument("--rounds", type=int, default=3, help="runs per variant (default 3)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args()
    if not args.variant:
        parser.error("give at least one --variant")
    from perf_bench import run_bench

    from rsd import provenance
    from rsd.io import write_json_atomic

    os.environ["RSD_BENCH_COSTS"] = "0"  # variants are not the suite: keep them out of its costs
    tmp = Path(tempfile.mkdtemp(prefix="rsd-paired-"))
    variants = dict(parse_variant(v) for v in args.variant)
    if "shipped" in variants:
        parser.error("'shipped' is the suite as it is; name the variants otherwise")
    files = {"shipped": write_variant(args.suite, "shipped", {}, tmp)}
    files |= {n: write_variant(args.suite, n, c, tmp) for n, c in variants.items()}
    names = list(files)
    env = provenance.environment()
    runs: dict[str, list[dict[str, Any]]] = {n: [] for n in names}
    try:
        for r in range(args.rounds):
            order = names if r % 2 == 0 else names[::-1]
            for n in order:
                results = tmp / f"{n}-{r}"
                started = time.strftime("%H:%M:%S", time.gmtime())
                run = run_bench(files[n], results, workers=args.workers)
                run["started_utc"] = started
                runs[n].append(run)
                shutil.rmtree(results, ignore_errors=True)
                print(f"round {r + 1} {n:>10}: {run['wall_s']:7.1f} s, "
                      f"peak RSS {run['peak_rss_mib']:6.0f} MiB ({started} UTC)", flush=True)  # fmt: skip
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    out: dict[str, Any] = {
        "suite": args.suite, "variants": {n: {} for n in names} | variants,
        "rounds": args.rounds, "environment": env, "runs": runs, "vs_shipped": {},
    }  # fmt: skip
    print(f"\n{'variant':>10}  {'wall s (each round)':<30}  {'peak RSS MiB':<22}  vs shipped")
    for n in names:
        walls = [x["wall_s"] for x in runs[n]]
        peaks = [x["peak_rss_mib"] for x in runs[n]]
        line = f"{n:>10}  {', '.join(f'{w:.1f}' for w in walls):<30}  "
        line += f"{', '.join(f'{p:.0f}' for p in peaks):<22}  "
        if n != "shipped":
            d = interval([a - b for a, b in zip(walls, (x["wall_s"] for x in runs["shipped"]),
                                                strict=True)])  # fmt: skip
            out["vs_shipped"][n] = d
            ci = d.get("ci95")
            line += f"{d['mean']:+.1f} s"
            if ci is not None:
                line += f" [{ci[0]:+.1f}, {ci[1]:+.1f}]" + (
                    "" if d["resolved"] else " not resolved"
                )
        print(line)
    out["environment"]["load_after"] = provenance.load_average()
    if args.json:
        write_json_atomic(args.json, out)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
