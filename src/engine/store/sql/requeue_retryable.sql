UPDATE jobs SET state = 'pending', finished_at = NULL
WHERE state = 'failed' AND retryable = TRUE AND {filter} AND id BETWEEN $2 AND $3
