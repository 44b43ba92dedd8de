SELECT kind, state, count(*) AS jobs, coalesce(sum(wall_seconds), 0.0) AS wall_seconds
FROM jobs
WHERE {filter}
GROUP BY kind, state
