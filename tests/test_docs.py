"""The docs cite only files that exist and type no task counts (they are generated)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TEXTS = [
    ROOT / "README.md",
    *sorted((ROOT / "docs").glob("*.md")),
    *sorted((ROOT / "rsd").rglob("*.py")),
]


def test_no_citation_of_files_that_are_not_in_the_repository() -> None:
    cited = []
    for path in TEXTS:
        text = path.read_text(encoding="utf-8")
        for name in ("DESIGN.md", "STYLE.md", "reference/ransac-scaled-depth-paper.txt"):
            if name in text and not (ROOT / name).exists():
                cited.append(f"{path.relative_to(ROOT)}: {name}")
        for target in (
            re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text) if path.suffix == ".md" else []
        ):
            if "://" not in target and not (path.parent / target).exists():
                cited.append(f"{path.relative_to(ROOT)}: link {target}")
    assert not cited


def test_suite_table_types_no_task_counts() -> None:
    text = (ROOT / "docs" / "bench.md").read_text(encoding="utf-8")
    header = next(line for line in text.splitlines() if line.startswith("| suite | frames"))
    assert "tasks" not in header
    assert "rsd bench list --count" in text
