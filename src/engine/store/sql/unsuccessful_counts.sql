SELECT state, count(*)
FROM jobs
WHERE state IN ('failed', 'dead', 'blocked'){scope}
GROUP BY state
