-- 0001: campaigns, the job graph and scalar results. Never edit once applied; add a new
-- numbered migration instead. Times are integer milliseconds since the Unix epoch (UTC).

-- One row per campaign name; resubmitting a file with the same name updates it.
CREATE TABLE campaigns (
    id           INTEGER PRIMARY KEY,          -- surrogate id
    name         TEXT    NOT NULL UNIQUE,      -- the campaign file's `name`
    file         TEXT    NOT NULL,             -- path the campaign was last submitted from
    definition   TEXT    NOT NULL,             -- the TOML text of the last submission
    cancelled    INTEGER NOT NULL DEFAULT 0,   -- 1 after `jamrheo cancel --campaign`
    submitted_at INTEGER NOT NULL              -- time of the last submission
);

-- One row per unique unit of work.
CREATE TABLE jobs (
    id               INTEGER PRIMARY KEY,      -- surrogate id; claim order (inputs first)
    key              TEXT    NOT NULL UNIQUE,  -- hex SHA-256 of kind, kernel, parameters, inputs
    kind             TEXT    NOT NULL,         -- prepare | packing | aqs | oscillatory | step | modes
    seed             INTEGER NOT NULL,         -- sample seed
    dphi             REAL,                     -- δφ = φ − φJ (NULL for prepare)
    gamma            REAL,                     -- strain / strain amplitude (step, oscillatory, modes)
    omega            REAL,                     -- frequency (oscillatory)
    parameters       TEXT    NOT NULL,         -- canonical JSON of the typed parameters
    state            TEXT    NOT NULL DEFAULT 'pending'
        CHECK (state IN ('pending', 'running', 'succeeded', 'failed', 'dead', 'blocked', 'cancelled')),
    deps_left        INTEGER NOT NULL DEFAULT 0, -- inputs not yet succeeded; claimable at 0
    attempts         INTEGER NOT NULL DEFAULT 0, -- times claimed
    failures         INTEGER NOT NULL DEFAULT 0, -- attempts that ended in an error
    crashes          INTEGER NOT NULL DEFAULT 0, -- attempts lost to a dead worker or expired lease
    retryable        INTEGER NOT NULL DEFAULT 0, -- 1 when the last error may succeed on retry
    error_kind       TEXT,                     -- kernel | invalid_parameter | io | input | panic | crash | blocked | cancelled
    error_message    TEXT,                     -- one line; for blocked jobs the failed input
    lease_owner      TEXT,                     -- worker id holding the lease (running only)
    lease_expires_at INTEGER,                  -- lease end; renewed by heartbeats
    created_at       INTEGER NOT NULL,         -- time of first submission
    started_at       INTEGER,                  -- time of the last claim
    finished_at      INTEGER,                  -- time of success or final failure
    wall_seconds     REAL    NOT NULL DEFAULT 0, -- compute wall time summed over attempts
    result_path      TEXT,                     -- HDF5 result file, relative to the data directory
    provenance       TEXT                      -- JSON: crate version, git commit, host, attempts, …
);

-- Inputs of a job, by key (so a graph inserts without id look-ups).
CREATE TABLE job_deps (
    job_key TEXT NOT NULL,                     -- the dependant
    dep_key TEXT NOT NULL,                     -- its input
    PRIMARY KEY (job_key, dep_key)
) WITHOUT ROWID;
CREATE INDEX job_deps_by_dep ON job_deps (dep_key, job_key);

-- Campaign ↔ job, many-to-many: overlapping campaigns share jobs.
CREATE TABLE campaign_jobs (
    campaign_id INTEGER NOT NULL REFERENCES campaigns (id), -- the campaign
    job_key     TEXT    NOT NULL,                           -- one of its jobs
    PRIMARY KEY (campaign_id, job_key)
) WITHOUT ROWID;
CREATE INDEX campaign_jobs_by_job ON campaign_jobs (job_key);

-- Scalar results of succeeded jobs (curves and configurations live in the HDF5 files).
CREATE TABLE results (
    job_id INTEGER NOT NULL REFERENCES jobs (id), -- the job
    name   TEXT    NOT NULL,                      -- e.g. phi_j, g_qs_first, g_0, g_inf
    value  REAL    NOT NULL,                      -- the number (exact f64)
    PRIMARY KEY (job_id, name)
) WITHOUT ROWID;

-- Ready jobs: what a claim scans.
CREATE INDEX jobs_ready ON jobs (id) WHERE state = 'pending' AND deps_left = 0;
-- Leases: what reclaim scans.
CREATE INDEX jobs_running ON jobs (lease_owner, lease_expires_at) WHERE state = 'running';
