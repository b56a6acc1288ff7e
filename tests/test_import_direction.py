"""Imports inside rsd go one way: a module may import its own package and lower layers only.

The layers, lowest first (a unit is a top-level module or a subpackage of ``rsd``)::

    0  rsd (the package's __init__: the version), _validate, data (package data: suites, recipes)
    1  _registry, _options, _lazy, _memo  (the one registry type; typed options built from
                                 mappings; package names loaded on first use; an LRU memo)
    2  _limits, _progress, io, camera, classes, crops        (foundation: no science, no I/O policy)
    3  scene            (recipes are rsd.scene.recipe: recipe -> scene is inside one package)
    4  render
    5  sensors, teachers
    6  calib
    7  metrics
    8  datasets         (KITTI, VKITTI2 and rendered-drive readers: use render and sensors)
    9  student
    10 provenance, testing   (environment facts; synthetic fixtures for tests and bench/ scripts)
    11 results          (the store contract: schema, names, writer, reader)
    12 bench, report    (producer and reader of the store: neither imports the other)
    13 commands
    14 cli
    15 __main__         (``python -m rsd``)

This is the data flow recipe → scene → render → sensors/teachers → calib → metrics → student →
bench → results → report → commands → cli, read as import rules: ``results`` sits below both
``bench`` (which writes through it) and ``report`` (which reads through it). Units of one layer
are siblings and must not import each other. Imports inside one unit (``rsd.bench.plan`` ↔
``rsd.bench.kitti``, ``rsd.teachers.registry`` ↔ its teachers) are not checked here. Every
``import`` counts, also those inside functions and under ``TYPE_CHECKING``: a lazy import is
still a dependency.

Before rsd.results existed this test failed: ``rsd.bench.runner`` imported ``rsd.commands.info``
and ``rsd.report``, ``rsd.report.build`` imported ``rsd.bench.kitti``, ``rsd.report.results``
imported ``rsd.bench.store`` and ``rsd.sensors.projection`` imported ``rsd.metrics``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "rsd"

LAYERS: tuple[tuple[str, ...], ...] = (
    ("rsd", "_validate", "data"),
    ("_registry", "_options", "_lazy", "_memo", "_alloc"),
    ("_limits", "_progress", "io", "camera", "classes", "crops"),
    ("scene",),
    ("render",),
    ("sensors", "teachers"),
    ("calib",),
    ("metrics",),
    ("datasets",),
    ("student",),
    ("provenance", "testing"),
    ("results",),
    ("bench", "report"),
    ("commands",),
    ("cli",),
    ("__main__",),
)
RANK = {unit: i for i, layer in enumerate(LAYERS) for unit in layer}


def unit_of(module: str) -> str:
    """The unit of a dotted module name: ``rsd.bench.plan`` -> ``bench``, ``rsd`` -> ``rsd``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "rsd"


def module_name(path: Path, root: Path) -> str:
    """``root/bench/plan.py`` -> ``rsd.bench.plan``; ``root/bench/__init__.py`` -> ``rsd.bench``."""
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(source: str, module: str, *, is_package: bool) -> Iterator[tuple[str, int]]:
    """``(imported module, line)`` of every import in ``source`` (relative imports resolved)."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base if is_package else base[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            yield target, node.lineno


def violations(root: Path) -> list[str]:
    """Every import against the layers, as ``'file:line: unit -> unit (why)'``."""
    found = []
    for path in sorted(root.rglob("*.py")):
        module = module_name(path, root)
        src = unit_of(module)
        if src not in RANK:
            found.append(
                f"{path.relative_to(root.parent)}: unit {src!r} is in no layer (add it to LAYERS)"
            )
            continue
        text = path.read_text(encoding="utf-8")
        for target, line in imported_modules(text, module, is_package=path.name == "__init__.py"):
            if target != root.name and not target.startswith(root.name + "."):
                continue
            dst = unit_of(target)
            if dst == src:
                continue
            where = f"{path.relative_to(root.parent)}:{line}: {module} imports {target}"
            if dst not in RANK:
                found.append(f"{where} (unit {dst!r} is in no layer)")
            elif RANK[dst] > RANK[src]:
                found.append(f"{where} (layer {RANK[dst]} {dst} is above layer {RANK[src]} {src})")
            elif RANK[dst] == RANK[src]:
                found.append(f"{where} ({src} and {dst} are siblings in layer {RANK[src]})")
    return found


def test_rsd_imports_follow_the_layers() -> None:
    bad = violations(PACKAGE)
    assert not bad, "imports against the layers (see this test's docstring):\n" + "\n".join(bad)


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "rsd"
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return root


@pytest.mark.parametrize(
    ("files", "expected"),
    [
        # upward, even lazily inside a function
        (
            {"bench/runner.py": "def f():\n    from rsd.commands.info import collect\n"},
            "layer 13 commands is above layer 12 bench",
        ),
        # siblings
        (
            {"report/build.py": "from rsd.bench.kitti import KITTI\n"},
            "report and bench are siblings",
        ),
        ({"bench/runner.py": "import rsd.report\n"}, "bench and report are siblings"),
        # relative import resolved to its unit
        (
            {"sensors/projection.py": "from ..metrics import crop_mask\n"},
            "layer 7 metrics is above layer 5 sensors",
        ),
        # a new unit must be placed
        ({"newthing.py": "import numpy\n"}, "unit 'newthing' is in no layer"),
    ],
)
def test_the_checker_flags_imports_against_the_layers(
    tmp_path: Path, files: dict[str, str], expected: str
) -> None:
    bad = violations(_package(tmp_path, files))
    assert len(bad) == 1 and expected in bad[0], bad


def test_the_checker_allows_downward_and_same_package_imports(tmp_path: Path) -> None:
    root = _package(tmp_path, {
        "bench/plan.py": "from rsd.bench.kitti import add_kitti\nfrom rsd.results.names import frame_id\n",
        "bench/kitti.py": "from rsd.bench.plan import Plan\nfrom . import plan\n",
        "report/build.py": "from rsd.results.reader import Results\nimport numpy\n",
        "cli.py": "from rsd.commands import bench\n",
    })  # fmt: skip
    assert violations(root) == []


def test_loading_and_planning_a_suite_imports_no_renderer_or_mesh_library() -> None:
    """A rerun with nothing to compute loads the suite and plans it; that must not import trimesh
    (~1.6 s), Mitsuba or torch: rsd.scene, rsd.render and rsd.datasets load their names lazily."""
    code = (
        "import sys\n"
        "from rsd.bench.suite import load_suite\n"
        "from rsd.bench.plan import build_plan\n"
        "import rsd.cli, rsd.sensors.lidar, rsd.scene, rsd.render, rsd.datasets\n"
        "plan = build_plan(load_suite('quick'))\n"
        "assert rsd.scene.list_recipes() and rsd.render.RayCaster\n"
        "print(sorted(m for m in ('trimesh', 'mitsuba', 'drjit', 'torch') if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=PACKAGE.parent
    )
    assert out.stdout.strip() == "[]", out.stderr
