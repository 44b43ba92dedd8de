-- 0002: worker registry (dead-process reclaim), the job event log, and status indexes.

-- One row per live `jamrheo work` process.
CREATE TABLE workers (
    id            TEXT    PRIMARY KEY,       -- worker id: host-pid-start-random
    host          TEXT    NOT NULL,          -- hostname
    pid           INTEGER NOT NULL,          -- process id on `host`
    process_start INTEGER NOT NULL,          -- start time of `pid` (clock ticks since boot, /proc/pid/stat)
    threads       INTEGER NOT NULL,          -- kernel threads
    started_at    INTEGER NOT NULL,          -- registration time
    heartbeat_at  INTEGER NOT NULL           -- last heartbeat
);

-- Every state change of a job, append-only (audit: who ran what when).
CREATE TABLE job_events (
    id     INTEGER PRIMARY KEY,              -- order of events
    job_id INTEGER NOT NULL,                 -- the job
    event  TEXT    NOT NULL,                 -- claimed | succeeded | failed | released | reclaimed | lost | cancelled | requeued
    worker TEXT,                             -- worker id, where one acted
    at     INTEGER NOT NULL,                 -- time
    detail TEXT                              -- error message or reason
);
CREATE INDEX job_events_by_job ON job_events (job_id, id);

-- Counts per state and kind, and measured job times, from the index alone.
CREATE INDEX jobs_status ON jobs (state, kind, wall_seconds);
-- Throughput: recent successes.
CREATE INDEX jobs_finished ON jobs (finished_at) WHERE state = 'succeeded';
