"""Benchmark suites: TOML files parsed into frozen, validated :class:`Suite` objects.

A suite says *what* to run, never *where* (paths come from flags): the drives to render (recipe,
seeds, frame count, split), the resolution and samples per pixel, the LiDAR modes, the two teacher
presets, the calibration methods and fit spaces, the relative teacher's outlier models × rate
grid, what to evaluate against and how (crop, metrics, class and distance-band breakdowns, the
error-vs-distance curve), the preview artifacts for the report and the students to train. Every
key is checked on load; an unknown key or a bad value raises :class:`~rsd._validate.RsdInputError`
naming the file, the key and what is allowed. See ``docs/bench.md`` for the file format.

Suites are found by name in the package's ``rsd/data/suites/`` folder (package data, so a wheel
install has them too) or given as
a path (:func:`load_suite`).

Modules, one concept each: :mod:`.spec` (the frozen suite objects), :mod:`.parse` (TOML data →
:class:`Suite`), :mod:`.options` (the parameter tables as typed options), :mod:`._table` (reading
TOML tables with located errors), :mod:`._known` (names from the stages' registries) and
:mod:`.files` (finding and loading suite files).
"""

from rsd.bench.suite.files import SUITES_DIR, list_suites, load_suite, suite_path
from rsd.bench.suite.options import SCAN_OPTIONS
from rsd.bench.suite.parse import suite_from_dict
from rsd.bench.suite.spec import (
    EXTRA_LABEL_SOURCES,
    GT_KINDS,
    RELATIVE_OUTPUTS,
    SENSOR_MODES,
    SPLITS,
    ArtifactSpec,
    CalibrationSpec,
    DriveGroup,
    EvaluationSpec,
    FrameRef,
    KittiSpec,
    OutlierSetting,
    StudentSpec,
    Suite,
    TeacherSpec,
)

__all__ = [
    "EXTRA_LABEL_SOURCES",
    "GT_KINDS",
    "RELATIVE_OUTPUTS",
    "SCAN_OPTIONS",
    "SENSOR_MODES",
    "SPLITS",
    "SUITES_DIR",
    "ArtifactSpec",
    "CalibrationSpec",
    "DriveGroup",
    "EvaluationSpec",
    "FrameRef",
    "KittiSpec",
    "OutlierSetting",
    "StudentSpec",
    "Suite",
    "TeacherSpec",
    "list_suites",
    "load_suite",
    "suite_from_dict",
    "suite_path",
]
