SELECT d.job_key, d.dep_key AS input_key
FROM job_deps d
JOIN jobs u ON u.key = d.job_key
WHERE d.job_key IN ({wanted}) AND u.state <> 'succeeded'
ORDER BY d.job_key, d.dep_key
