-- 0005: whether each revision's submission finished; whose expired lease requeued a job
-- uncharged; the lease clock of each boot of the host.

-- A submission records its revision first, then writes its jobs in batches, then marks the
-- revision complete: time the revision's last batch committed (ms); NULL while its submission
-- is incomplete (interrupted, or still running), which `status` shows and which the next
-- submission of the same file finishes.
ALTER TABLE campaign_revisions ADD COLUMN completed_at INTEGER;

-- Revisions recorded before 0005 count as complete.
UPDATE campaign_revisions SET completed_at = submitted_at;

-- The worker whose expired lease requeued the job without charging a crash (a frozen worker
-- is not a crashed one): charged later only if that worker turns out dead (its process gone
-- on its host, or its heartbeat silent past the dead-worker horizon). NULL otherwise.
ALTER TABLE jobs ADD COLUMN expired_from TEXT;

-- Lease times on SQLite: per boot of the host (`/proc/sys/kernel/random/boot_id`), the wall
-- clock at the boot's CLOCK_BOOTTIME zero as the first process of that boot saw it (ms); a
-- lease time is base_ms + CLOCK_BOOTTIME, the same in every process of the boot and untouched
-- by steps of the wall clock.
CREATE TABLE lease_clock (
    boot_id TEXT    PRIMARY KEY,  -- the boot
    base_ms INTEGER NOT NULL      -- wall-clock ms at its CLOCK_BOOTTIME zero
) WITHOUT ROWID;
