SELECT d.dep_key AS key, j.kind, j.result_path
FROM job_deps d
JOIN jobs j ON j.key = d.dep_key
WHERE d.job_key = $1
ORDER BY d.dep_key
