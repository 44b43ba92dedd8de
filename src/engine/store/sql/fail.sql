UPDATE jobs SET failures = failures + 1, wall_seconds = wall_seconds + $3, error_kind = $4,
  error_message = $5, retryable = $6, lease_owner = NULL, lease_expires_at = NULL,
  state = CASE WHEN $6 AND failures + 1 < $7 THEN 'pending' ELSE 'failed' END,
  finished_at = CASE WHEN $6 AND failures + 1 < $7 THEN finished_at ELSE $8 END,
  retry_after = $8 + 1000 * CASE WHEN failures >= 6 THEN 60 ELSE (CAST(1 AS BIGINT) << CAST(failures AS INTEGER)) END
WHERE id = $1 AND lease_owner = $2 AND lease_epoch = $9 AND state = 'running'
RETURNING key, state, kind
