UPDATE jobs SET state = 'blocked', error_kind = 'blocked',
  error_message = (SELECT 'input ' || p.kind || ' ' || substr(p.key, 1, 12) || ' is ' || p.state
                     || coalesce(': ' || p.error_message, '')
                   FROM job_deps d JOIN jobs p ON p.key = d.dep_key
                   WHERE d.job_key = jobs.key AND p.state IN ('failed', 'dead', 'blocked', 'cancelled')
                   ORDER BY p.id LIMIT 1)
WHERE id BETWEEN $1 AND $2 AND state = 'pending' AND EXISTS (SELECT 1 FROM job_deps d
  JOIN jobs p ON p.key = d.dep_key
  WHERE d.job_key = jobs.key AND p.state IN ('failed', 'dead', 'blocked', 'cancelled'))
