SELECT state, count(*) AS jobs
FROM jobs
WHERE state IN ('failed', 'dead', 'blocked'){scope}
GROUP BY state
