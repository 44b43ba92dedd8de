SELECT p.id
FROM jobs j
JOIN job_deps d ON d.job_key = j.key
JOIN jobs p ON p.key = d.dep_key
WHERE j.id BETWEEN $1 AND $2 AND j.state NOT IN ('succeeded', 'running')
ORDER BY p.id
FOR SHARE OF p
