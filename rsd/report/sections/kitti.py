"""Real KITTI: the same sections on the KITTI frames of a run, or how to add them."""

from __future__ import annotations

from rsd.report.document import (
    Note,
    Paragraph,
    Section,
)
from rsd.report.sections._common import _Ctx
from rsd.report.sections.paper import paper_blocks
from rsd.report.sections.quality import pseudo_label_section
from rsd.report.sections.students import student_section

_KITTI_HELP = (
    "KITTI was not provided: this run has no frame with dataset 'kitti'. To add a real-KITTI "
    "section, run a suite with a `[kitti]` table (e.g. `paper`, or add one: docs/bench.md) as "
    "`rsd bench run SUITE --kitti PATH` (or set `RSD_KITTI_ROOT=PATH`), PATH holding the KITTI raw "
    "drives, `data_depth_annotated` and the teacher predictions the table names."
)


# -- real KITTI -----------------------------------------------------------------------------------
def kitti_section(ctx: _Ctx) -> Section:
    section = Section("Real KITTI", "real-kitti")
    if "kitti" not in ctx.res.datasets():
        section.blocks.append(Note(_KITTI_HELP))
        return section
    section.blocks.append(
        Paragraph(
            "The same tables on the real KITTI frames of this run, beside the paper's "
            "published numbers."
        )
    )
    pl, _ = pseudo_label_section(
        ctx,
        dataset="kitti",
        anchor="kitti-pseudo-labels",
        title="Pseudo-label quality on real KITTI",
    )
    st = student_section(
        ctx, dataset="kitti", anchor="kitti-students", title="Student quality on real KITTI"
    )
    pp = Section("Paper reference on real KITTI", "kitti-paper")
    pp.blocks += paper_blocks(
        ctx, dataset="kitti", ours_label="ours (real KITTI)", anchor="kitti-paper"
    )
    section.subsections += [pl, st, pp]
    return section
