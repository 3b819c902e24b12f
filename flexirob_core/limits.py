"""The documented bounds on every input flexirob reads (docs/limits.md lists them all).

Every loader checks its input against these numbers *before* it builds or allocates anything
derived from it: a scene file's size and TOML nesting before ``tomllib`` parses it, a zip's
member count from its central directory before ``zipfile`` lists the members, an array's shape
and dtype from its ``.npy`` header before its data is read, a learner's declared sizes before
the learner is constructed. A value outside a bound is refused with a
:class:`~flexirob_core.errors.FlexirobError` naming the file and the field, so native libraries
(FCL, pybullet) never see it.

Units: metres, radians, bytes, counts.
"""

from __future__ import annotations

import math

MiB = 1024 * 1024

# --- scene files (flexirob_core/cell/scene.py) -------------------------------------------------
#: Largest scene file (or scene text embedded in a session), bytes. The shipped ones are < 3 KiB.
SCENE_MAX_BYTES = 256 * 1024
#: Deepest nesting of TOML arrays / inline tables (counted by a scan before ``tomllib``
#: parses, as ``tomllib`` recurses and would hit Python's recursion limit).
SCENE_MAX_DEPTH = 16
#: Most obstacles in one scene (the collision monitor checks every link against each, 1 kHz).
SCENE_MAX_OBSTACLES = 64
#: Largest |coordinate| of any position (obstacle and table centres, area corners), m.
SCENE_MAX_ABS_POSITION = 10.0
#: Smallest and largest obstacle / table dimension (box extent, radius, length), m.
SCENE_MIN_SIZE = 1e-3
SCENE_MAX_SIZE = 10.0
#: Largest |angle| of an obstacle's roll, pitch, yaw, rad (two full turns).
SCENE_MAX_ABS_ANGLE = 4.0 * math.pi
#: Longest scene / obstacle / area name and description, characters.
SCENE_MAX_NAME_CHARS = 100
SCENE_MAX_DESCRIPTION_CHARS = 1000

# --- zip archives (sessions, npz arrays, datasets, model files) ----------------------------------
#: Largest file on disk that any loader opens (session, dataset, model), bytes.
FILE_MAX_BYTES = 200 * MiB
#: Most members of a session archive's central directory, read from the end-of-central-directory
#: record before ``zipfile`` parses the members (a session holds exactly 2; a few more are
#: listed, so that an unknown or duplicate member is named in the message).
SESSION_MAX_MEMBERS = 16
#: Largest central directory of a session archive, bytes (2 entries need < 200).
SESSION_MAX_CENTRAL_DIRECTORY = 64 * 1024
#: All members of a session together, uncompressed, bytes (declared sizes, then capped reads).
SESSION_MAX_TOTAL_BYTES = 200 * MiB
#: The manifest ``session.json``, uncompressed, bytes.
SESSION_MAX_MANIFEST_BYTES = 16 * MiB
#: Largest uncompressed/compressed ratio of an archive's members together, once they declare
#: more than :data:`COMPRESSION_RATIO_FLOOR` bytes (numbers compress < 50:1; zip bombs ~1000:1).
MAX_COMPRESSION_RATIO = 200
COMPRESSION_RATIO_FLOOR = 16 * MiB

# --- session contents (flexirob_core/persistence/session.py) -------------------------------------
#: Recorded areas in one session.
SESSION_MAX_AREAS = 1000
#: Samples in one area and in all areas together (each sample is 27 float64 = 216 bytes).
SESSION_MAX_SAMPLES_PER_AREA = 1_000_000
SESSION_MAX_SAMPLES = 2_000_000
#: Interaction events in one session.
SESSION_MAX_EVENTS = 100_000
#: Longest area name, characters.
SESSION_MAX_NAME_CHARS = 200

# --- arrays (.npy members of every .npz) ---------------------------------------------------------
#: Largest .npy header, bytes (numpy writes 128; format 2/3 allow up to 4 GiB).
NPY_MAX_HEADER_BYTES = 64 * 1024
#: Most dimensions of any array.
NPY_MAX_NDIM = 4
#: Array dtypes accepted: bool, signed / unsigned integers, floats (never object, string,
#: structured or complex); model files also hold one 0-d unicode metadata string.
NPY_NUMERIC_KINDS = "biuf"
#: Most array members of a session's ``arrays.npz`` (6 per area plus the model's).
NPZ_MAX_MEMBERS = 6 * SESSION_MAX_AREAS + 256
#: Largest central directory of any .npz, bytes.
NPZ_MAX_CENTRAL_DIRECTORY = 8 * MiB

# --- training datasets (flexirob_core/learning/dataset.py) ---------------------------------------
#: Rows (samples) of a dataset .npz; x (n, 3) and q (n, 7) float64 = 80 bytes a row.
DATASET_MAX_ROWS = 2_000_000
#: Members of a dataset .npz (x, q, area and a few more are tolerated).
DATASET_MAX_MEMBERS = 16

# --- model files and learner parameters (learning/model_file.py, learning/base.py) ---------------
#: Arrays of one exported model.
MODEL_MAX_ARRAYS = 256
#: All arrays of one model together, bytes (declared by their .npy headers).
MODEL_MAX_BYTES = 200 * MiB
#: The JSON metadata of a model file (its ``__model__`` entry), characters.
MODEL_MAX_META_CHARS = 1 * MiB
#: Upper bounds of the learners' size parameters, wherever they appear in a learner's exported
#: config or construction options (checked before the learner is constructed). The reservoir's
#: n × n recurrent matrix is 32 MB at 2000 units; ISSGPR's D × D factor 128 MB at 4000.
LEARNER_SIZE_BOUNDS: dict[str, int] = {
    "n_reservoir": 2000,
    "n_features": 4000,
    "pop_size": 100_000,
    "n_in": 64,
    "n_out": 64,
    "cycles": 1000,
    "max_epochs": 1_000_000,
    "solve_every": 1_000_000,
    "theta_ea": 1_000_000,
}
#: Any other integer option named ``n_*`` or ``*_size`` is bounded by this.
LEARNER_GENERIC_SIZE_MAX = 100_000
#: Deepest nesting walked in a learner config (deeper is refused).
LEARNER_MAX_CONFIG_DEPTH = 8
#: Largest wall-time budget of one fit, s (``flexirob train --budget``, a sweep's ``budget``,
#: the training worker's); a budget must be > 0. Checked before anything is trained.
FIT_MAX_BUDGET_S = 3600.0

# --- the recording journal (flexirob_core/persistence/journal.py) --------------------------------
#: Largest journal recovered, bytes (≈ 2 M samples at ~450 bytes a line).
JOURNAL_MAX_BYTES = 1024 * MiB
#: Longest journal line, bytes (a header carrying a continued session's areas can be long).
JOURNAL_MAX_LINE_BYTES = 256 * MiB
#: The live journal is rewritten from the session (compacted) once its records of dropped data
#: (discarded recordings, removed areas, superseded metadata) exceed this many bytes.
JOURNAL_COMPACT_DEAD_BYTES = 16 * MiB
#: Interaction events a live session keeps (the newest); older ones are dropped from it and its journal.
SESSION_KEEP_EVENTS = 10_000

# --- strokes (the tablet's drawn paths; enforced by the HTTP side) -------------------------------
#: Points of one drawn stroke, before and after resampling.
STROKE_MAX_POINTS = 10_000

# --- the simulated clock (robot/backend.py) ------------------------------------------------------
#: Latest simulated time a backend starts at, s (a session's clock goes on across resets; ≈ 115 days).
SIM_MAX_START_S = 1e7

# --- the LeRobot export (persistence/export_lerobot.py) ------------------------------------------
#: Episodes of one exported dataset (one per taught area and per executed path: ≤ 1000 + 10 000).
LEROBOT_MAX_EPISODES = 11_000
#: Frames of one exported dataset, counted from the episodes' row ranges before any array is
#: built (a full 2-hour stream is 360 000 rows; ≈ 190 bytes a frame, one data file ≤ 100 MB).
LEROBOT_MAX_FRAMES = 500_000
