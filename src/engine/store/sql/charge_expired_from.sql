UPDATE jobs SET crashes = crashes + 1, expired_from = NULL,
  state = CASE WHEN crashes + 1 >= $1 AND state = 'pending' THEN 'dead' ELSE state END,
  error_kind = CASE WHEN crashes + 1 >= $1 AND state = 'pending' THEN 'crash' ELSE error_kind END,
  error_message = CASE WHEN crashes + 1 >= $1 AND state = 'pending'
    THEN 'worker died ' || (crashes + 1) || ' times running this job' ELSE error_message END,
  finished_at = CASE WHEN crashes + 1 >= $1 AND state = 'pending' THEN $2 ELSE finished_at END
WHERE expired_from = $3 AND state IN ('pending', 'running')
RETURNING id, key, state
