UPDATE jobs SET deps_left =
  (SELECT count(*) FROM job_deps d JOIN jobs p ON p.key = d.dep_key
   WHERE d.job_key = jobs.key AND p.state <> 'succeeded')
WHERE id BETWEEN $1 AND $2 AND state NOT IN ('succeeded', 'running') AND deps_left <>
  (SELECT count(*) FROM job_deps d JOIN jobs p ON p.key = d.dep_key
   WHERE d.job_key = jobs.key AND p.state <> 'succeeded')
