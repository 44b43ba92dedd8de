SELECT key FROM jobs WHERE state IN ('pending', 'running')
UNION SELECT d.dep_key FROM job_deps d JOIN jobs u ON u.key = d.job_key
  JOIN jobs i ON i.key = d.dep_key
WHERE u.state IN ('pending', 'running') AND i.state = 'succeeded'
