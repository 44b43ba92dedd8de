UPDATE jobs SET crashes = crashes + 1, lease_owner = NULL, lease_expires_at = NULL,
  state = CASE WHEN crashes + 1 >= $1 THEN 'dead' ELSE 'pending' END,
  error_kind = CASE WHEN crashes + 1 >= $1 THEN 'crash' ELSE error_kind END,
  error_message = CASE WHEN crashes + 1 >= $1 THEN 'worker died ' || (crashes + 1) || ' times running this job' ELSE error_message END,
  finished_at = CASE WHEN crashes + 1 >= $1 THEN $2 ELSE finished_at END
WHERE state = 'running' AND id = $3
RETURNING id, key, state
