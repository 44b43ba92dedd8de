WITH RECURSIVE damaged(key) AS (
  SELECT CAST($1 AS TEXT)
  UNION SELECT d.job_key FROM job_deps d JOIN damaged ON d.dep_key = damaged.key)
UPDATE jobs SET state = 'pending', result_path = NULL, provenance = NULL, finished_at = NULL,
  error_kind = NULL, error_message = NULL, retryable = FALSE, failures = 0, crashes = 0
WHERE key IN (SELECT key FROM damaged) AND state IN ('succeeded', 'failed', 'dead', 'blocked')
RETURNING id
