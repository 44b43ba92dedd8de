UPDATE jobs SET state = 'succeeded', lease_owner = NULL, lease_expires_at = NULL, finished_at = $3,
  wall_seconds = wall_seconds + $4, result_path = $5, provenance = $6, error_kind = NULL,
  error_message = NULL, retryable = FALSE, expired_from = NULL
WHERE id = $1 AND lease_epoch = $7
  AND ((lease_owner = $2 AND state = 'running')
       OR (state = 'pending' AND lease_owner IS NULL AND expired_from = $2))
RETURNING key
