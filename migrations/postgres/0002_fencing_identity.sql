-- 0002 (PostgreSQL): lease fencing, per-job crash accounting, retry back-off and worker
-- identity across PID namespaces (as migrations/sqlite/0003; DOUBLE PRECISION already holds
-- NaN and ±Infinity).

ALTER TABLE jobs
    -- claims so far: each claim increments it; an acknowledgement must present the current one
    ADD COLUMN lease_epoch BIGINT NOT NULL DEFAULT 0,
    -- TRUE once a worker died holding this job beside others (no crash charged): next run alone
    ADD COLUMN isolate BOOLEAN NOT NULL DEFAULT FALSE,
    -- after a retryable failure: not claimed again before this time (ms)
    ADD COLUMN retry_after BIGINT;

ALTER TABLE workers
    -- the kernel's boot id of the worker's host (/proc/sys/kernel/random/boot_id)
    ADD COLUMN boot_id TEXT NOT NULL DEFAULT '',
    -- the worker's PID namespace (/proc/self/ns/pid): its pid means nothing outside it
    ADD COLUMN pid_namespace TEXT NOT NULL DEFAULT '';
