UPDATE jobs SET state = 'succeeded', lease_owner = NULL, lease_expires_at = NULL, error_kind = NULL,
  error_message = NULL, retryable = FALSE, result_path = $2, provenance = $3,
  wall_seconds = wall_seconds + $4, attempts = attempts + $5, finished_at = $6
WHERE key = $1 AND state NOT IN ('succeeded', 'running')
RETURNING id
