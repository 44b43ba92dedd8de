-- 0003: lease fencing, per-job crash accounting, retry back-off, worker identity across PID
-- namespaces, and non-finite scalar results.

-- Claims so far: each claim increments it, and an acknowledgement must present the current one.
ALTER TABLE jobs ADD COLUMN lease_epoch INTEGER NOT NULL DEFAULT 0;
-- 1 once a worker died holding this job beside others (no crash charged): it next runs alone.
ALTER TABLE jobs ADD COLUMN isolate INTEGER NOT NULL DEFAULT 0;
-- After a retryable failure: not claimed again before this time (ms).
ALTER TABLE jobs ADD COLUMN retry_after INTEGER;

-- The kernel's boot id of the worker's host (/proc/sys/kernel/random/boot_id).
ALTER TABLE workers ADD COLUMN boot_id TEXT NOT NULL DEFAULT '';
-- The worker's PID namespace (/proc/self/ns/pid): its pid means nothing outside it.
ALTER TABLE workers ADD COLUMN pid_namespace TEXT NOT NULL DEFAULT '';

-- Scalar results may be non-finite: ±∞ are stored as REAL; SQLite has no NaN (it binds NaN
-- as NULL), so `value` is nullable and NULL reads back as NaN.
CREATE TABLE results_0003 (
    job_id INTEGER NOT NULL REFERENCES jobs (id), -- the job
    name   TEXT    NOT NULL,                      -- e.g. phi_j, g_qs_first, g_0, g_inf
    value  REAL,                                  -- the number (exact f64; NULL = NaN)
    PRIMARY KEY (job_id, name)
) WITHOUT ROWID;
INSERT INTO results_0003 (job_id, name, value) SELECT job_id, name, value FROM results;
DROP TABLE results;
ALTER TABLE results_0003 RENAME TO results;
