UPDATE jobs SET state = 'pending', error_kind = NULL, error_message = NULL
WHERE id BETWEEN $1 AND $2 AND state = 'blocked' AND NOT EXISTS (SELECT 1 FROM job_deps d
  JOIN jobs p ON p.key = d.dep_key
  WHERE d.job_key = jobs.key AND p.state IN ('failed', 'dead', 'blocked', 'cancelled'))
