UPDATE jobs SET state = 'pending', failures = 0, crashes = 0, error_kind = NULL, error_message = NULL,
  retryable = FALSE, finished_at = NULL
WHERE state IN ('failed', 'dead') AND {filter} AND id BETWEEN $2 AND $3
