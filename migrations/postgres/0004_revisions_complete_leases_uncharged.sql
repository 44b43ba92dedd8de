-- 0004: whether each revision's submission finished; whose expired lease requeued a job
-- uncharged.

-- A submission records its revision first, then writes its jobs in batches, then marks the
-- revision complete: time the revision's last batch committed (ms); NULL while its submission
-- is incomplete (interrupted, or still running), which `status` shows and which the next
-- submission of the same file finishes.
ALTER TABLE campaign_revisions ADD COLUMN completed_at BIGINT;

-- Revisions recorded before 0004 count as complete.
UPDATE campaign_revisions SET completed_at = submitted_at;

-- The worker whose expired lease requeued the job without charging a crash (a frozen worker
-- is not a crashed one): charged later only if that worker turns out dead (its process gone
-- on its host, or its heartbeat silent past the dead-worker horizon). NULL otherwise.
ALTER TABLE jobs ADD COLUMN expired_from TEXT;
