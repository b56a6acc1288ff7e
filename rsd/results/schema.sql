-- rsd results store (SQLite, WAL mode; one file per results directory: RESULTS/results.sqlite).
-- Contract between the bench runner (rsd.results.writer) and the report builder (rsd.results.reader);
-- ids, stage order and the schema version are in rsd/results/names.py. Add columns and tables
-- freely; never rename or drop one without bumping names.SCHEMA_VERSION.
-- Metrics are stored in long form: one row per (frame, subject, method, ..., gt, region, metric).

CREATE TABLE IF NOT EXISTS meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL                  -- e.g. schema_version = '3'
);

CREATE TABLE IF NOT EXISTS runs (
    run_id      TEXT PRIMARY KEY,        -- one invocation of `rsd bench run`
    suite       TEXT NOT NULL,           -- suite name
    suite_hash  TEXT NOT NULL,           -- content hash of the resolved suite
    command     TEXT NOT NULL,           -- the command line
    config_json TEXT NOT NULL,           -- resolved suite config
    env_json    TEXT NOT NULL,           -- commit, versions, variant, device, threads, host
    started_at  TEXT NOT NULL,           -- ISO 8601 UTC
    finished_at TEXT,                    -- NULL while running or after a kill
    status      TEXT NOT NULL            -- running | done | failed | interrupted
);

CREATE TABLE IF NOT EXISTS tasks (       -- one row per completed (or failed) stage task
    key        TEXT PRIMARY KEY,         -- content hash of the task's inputs + code version
    stage      TEXT NOT NULL,            -- render | sensors | teachers | pseudo_labels | evaluation | student | report
    label      TEXT NOT NULL,            -- human-readable, e.g. 'urban/s0/f000003 masked_ransac depth uniform 0.2'
    status     TEXT NOT NULL,            -- done | failed
    error      TEXT,                     -- traceback summary when failed
    wall_s     REAL,
    worker     TEXT,
    run_id     TEXT NOT NULL,
    finished_at TEXT NOT NULL,
    cpu_s      REAL                      -- (added) CPU seconds of the task's process
);

CREATE TABLE IF NOT EXISTS frames (
    frame_id    TEXT PRIMARY KEY,        -- names.frame_id: '<recipe>/s<seed>/f<index:06d>', or the KITTI frame's name
    dataset     TEXT NOT NULL,           -- 'synthetic' | 'kitti'
    recipe      TEXT,
    seed        INTEGER,
    frame_index INTEGER NOT NULL,
    split       TEXT NOT NULL,           -- train | test
    width       INTEGER NOT NULL,
    height      INTEGER NOT NULL,
    path        TEXT                     -- drive folder
);

CREATE TABLE IF NOT EXISTS calibrations (  -- one fitted (s, t) per frame x method x space x outlier setting
    frame_id        TEXT NOT NULL,
    method          TEXT NOT NULL,       -- rsd.calib.METHODS name, or 'baseline'
    space           TEXT NOT NULL,       -- depth | disparity
    fit_region      TEXT NOT NULL,       -- all | uncapped | eval (eval uses ground truth: an oracle)
    outlier_model   TEXT NOT NULL,       -- none | uniform | patches | semantic | edges
    outlier_rate    REAL NOT NULL,       -- fraction 0..0.9
    status          TEXT NOT NULL,       -- ok | fallback | failed
    scale           REAL,
    shift           REAL,
    true_scale      REAL,                -- the relative teacher's true map, in the same space (NULL when
    true_shift      REAL,                --   the teacher's output is not affine in this space)
    scale_error     REAL,                -- scale / true_scale - 1 (NULL without a true map)
    inlier_fraction REAL,
    n_support       INTEGER,
    n_invalidated   INTEGER,             -- non-positive after inversion, set to 0
    calib_ms        REAL,
    error           TEXT,
    task_key        TEXT,                -- the tasks row that wrote it (added; for pruning)
    PRIMARY KEY (frame_id, method, space, fit_region, outlier_model, outlier_rate)
);

CREATE TABLE IF NOT EXISTS metrics (
    frame_id      TEXT NOT NULL,
    subject       TEXT NOT NULL,         -- pseudo_label | student | teacher_metric | teacher_relative
    method        TEXT NOT NULL,         -- calibration method; for students: the label source
    space         TEXT NOT NULL,         -- depth | disparity | '-' when not applicable
    fit_region    TEXT NOT NULL,         -- the calibration's fit region; '-' when not applicable
    outlier_model TEXT NOT NULL,
    outlier_rate  REAL NOT NULL,
    gt            TEXT NOT NULL,         -- exact | lidar_raw | lidar_annotated
    region        TEXT NOT NULL,         -- all | clean (not a relative-teacher outlier) | class:<name> | band:<lo>-<hi> | bin:<lo>-<hi> (abs_rel)
    metric        TEXT NOT NULL,         -- d1 d2 d3 abs_rel sq_rel rmse rmse_log log10 silog n_valid
    value         REAL,                  -- NULL when undefined (no valid pixels)
    task_key      TEXT,                  -- the tasks row that wrote it (added; for pruning)
    PRIMARY KEY (frame_id, subject, method, space, fit_region, outlier_model, outlier_rate, gt, region, metric)
) WITHOUT ROWID;                         -- the key is the table (no second copy of it in an index)

CREATE TABLE IF NOT EXISTS students (
    student_id   TEXT PRIMARY KEY,       -- '<label source>/<space>/<preset>' (names.student_id)
    dataset      TEXT NOT NULL,          -- 'synthetic' | 'kitti': the frames it trained and was tested on
    label_source TEXT NOT NULL,          -- 'baseline', 'masked_ransac', 'exact', ...
    space        TEXT NOT NULL,
    preset       TEXT NOT NULL,
    status       TEXT NOT NULL,          -- done | failed
    train_s      REAL,
    n_train      INTEGER,
    n_params     INTEGER,
    run_dir      TEXT,
    error        TEXT,
    task_key     TEXT                    -- the tasks row that wrote it (added; for pruning)
);

CREATE TABLE IF NOT EXISTS stage_timings (
    run_id  TEXT NOT NULL,
    stage   TEXT NOT NULL,
    n_tasks INTEGER NOT NULL,
    wall_s  REAL NOT NULL,                -- first task start to last task end, this run
    task_s  REAL,                         -- (added) sum of the stage's task wall times
    cpu_s   REAL,                         -- (added) sum of the stage's task CPU seconds
    PRIMARY KEY (run_id, stage)
);

CREATE TABLE IF NOT EXISTS artifacts (   -- files the report may show (qualitative panels)
    frame_id TEXT NOT NULL,
    kind     TEXT NOT NULL,              -- rgb | depth | lidar_raw | teacher_metric | teacher_relative | pseudo_label:<method>:<space> | student:<label source>:<space> | scatter:<method>:<space> (npz: fit-space points, support/inlier flags, fitted and true s,t) | semantics
    outlier_model TEXT NOT NULL DEFAULT 'none',
    outlier_rate  REAL NOT NULL DEFAULT 0,
    path     TEXT NOT NULL,              -- relative to the results directory or absolute
    task_key TEXT,                       -- the tasks row that wrote it (added; for pruning)
    PRIMARY KEY (frame_id, kind, outlier_model, outlier_rate)
);

-- Added by the runner (additive): lookups by task, for resume and pruning.
CREATE INDEX IF NOT EXISTS tasks_stage ON tasks (stage, status);
CREATE INDEX IF NOT EXISTS calibrations_task ON calibrations (task_key);
-- No index on metrics (task_key): in a WITHOUT ROWID table it copies the whole primary key, half
-- the store (22 of 44 MB on quick). Only a rerun of a done task deletes metrics by task_key
-- (the writer checks the tasks row first), and pruning, both rare; they scan instead.
DROP INDEX IF EXISTS metrics_task;
CREATE INDEX IF NOT EXISTS students_task ON students (task_key);
CREATE INDEX IF NOT EXISTS artifacts_task ON artifacts (task_key);
